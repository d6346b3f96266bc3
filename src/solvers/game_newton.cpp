#include "game_newton.hpp"

#include <algorithm>
#include <cmath>

namespace gameplan::detail {

namespace {
constexpr double kFirstShift = 1e-4, kMinShift = 1e-20, kMaxShift = 1e20;
constexpr double kFirstGrowth = 100.0, kGrowth = 8.0;
}  // namespace

GameNewton::GameNewton(GameKkt& q) : q_(q), riccati_(q) {
  last_shift_.assign(static_cast<size_t>(q.N), 0.0);
  // (reserved: Eigen's LLT(size) leaves its info unset, so it must not be moved by a regrowth)
  llt_.reserve(static_cast<size_t>(q.N));
  for (int p = 0; p < q.N; ++p) {
    const int mp = q.m[static_cast<size_t>(p)];
    llt_.emplace_back(mp);
    Suu_.push_back(Mat::Zero(mp, mp));
  }
  V_ = VA_ = Mat::Zero(q.nx, q.nx);
  VB_ = Mat::Zero(q.nx, q.nu);
  Sux_ = Z_ = Mat::Zero(q.nu, q.nx);
}

// With the others' controls held, only p's own states move (x_0 is given and A, B are block
// diagonal), so the recursion runs on p's state block alone: V^p = Qxx^p_pp + A_pp' V^p A_pp -
// Sux' Suu^-1 Sux, Suu = Quu^pp + B_p' V^p B_p, Sux = Qux_{p,p} + B_p' V^p A_pp; exactly the
// full recursion's check, at O(n_p^3) per stage instead of O(nx^3).
bool GameNewton::player_convex(int p) {
  const size_t pi = static_cast<size_t>(p);
  const int uo = q_.uoff[pi], mp = q_.m[pi], xo = q_.xoff[pi], np = q_.n[pi], T = q_.T;
  auto& llt = llt_[pi];
  Mat& Suu = Suu_[pi];
  auto V = V_.topLeftCorner(np, np);
  auto VA = VA_.topLeftCorner(np, np);
  auto VB = VB_.topLeftCorner(np, mp);
  auto Sux = Sux_.topLeftCorner(mp, np);
  auto Z = Z_.topLeftCorner(mp, np);
  V = q_.stages[static_cast<size_t>(T)].Qxx[pi].block(xo, xo, np, np);
  for (int k = T - 1; k >= 0; --k) {
    const auto& st = q_.stages[static_cast<size_t>(k)];
    const auto App = st.A.block(xo, xo, np, np);
    const auto Bp = st.B.block(xo, uo, np, mp);
    VB.noalias() = V * Bp;
    Suu = st.Quu.block(uo, uo, mp, mp);
    Suu.noalias() += Bp.transpose() * VB;
    llt.compute(Suu);
    if (llt.info() != Eigen::Success || !std::isfinite(Suu.sum())) return false;
    if (k == 0) break;
    VA.noalias() = V * App;
    Sux = st.Qux.block(uo, xo, mp, np);
    Sux.noalias() += Bp.transpose() * VA;
    V = st.Qxx[pi].block(xo, xo, np, np);
    V.noalias() += App.transpose() * VA;
    Z = llt.solve(Sux);
    V.noalias() -= Sux.transpose() * Z;
  }
  return true;
}

bool GameNewton::step(const Vec& G, Vec& dz, GameNewtonStats& stats) {
  stats = GameNewtonStats{};
  if (correct_) {
    for (int p = 0; p < q_.N; ++p) {
      if (player_convex(p)) continue;
      double& last = last_shift_[static_cast<size_t>(p)];
      double delta = last == 0.0 ? kFirstShift : std::max(kMinShift, last / 3.0), applied = 0.0;
      const double growth = last == 0.0 ? kFirstGrowth : kGrowth;
      for (;;) {
        q_.shift_primal(p, delta - applied);
        applied = delta;
        if (player_convex(p)) break;
        delta *= growth;
        if (delta > kMaxShift) return false;
      }
      last = delta;
      ++stats.shifted_players;
      stats.largest_shift = std::max(stats.largest_shift, delta);
    }
  }
  if (riccati_.factorize(q_)) {
    riccati_.solve(q_, G, dz);
    return dz.head(q_.stage_unknowns()).allFinite();
  }
  stats.sparse_fallback = true;
  if (!analyzed_) {
    std::vector<Eigen::Triplet<double>> pattern;
    q_.emit_jacobian([&](int r, int c, double) { pattern.emplace_back(r, c, 0.0); });
    J_.build(q_.stage_unknowns(), pattern);
    lu_.analyzePattern(J_.matrix());
    analyzed_ = true;
  }
  J_.zero();
  size_t t = 0;
  q_.emit_jacobian([&](int, int, double v) { J_.add(t++, v); });
  lu_.factorize(J_.matrix());
  if (lu_.info() != Eigen::Success) return false;
  dz.head(q_.stage_unknowns()) = lu_.solve(-G.head(q_.stage_unknowns()));
  return dz.head(q_.stage_unknowns()).allFinite();
}

}  // namespace gameplan::detail
