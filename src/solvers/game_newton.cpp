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

bool GameNewton::player_convex(int p) {
  const size_t pi = static_cast<size_t>(p);
  const int uo = q_.uoff[pi], mp = q_.m[pi], xo = q_.xoff[pi], np = q_.n[pi], T = q_.T;
  auto& llt = llt_[pi];
  Mat& Suu = Suu_[pi];
  auto VB = VB_.leftCols(mp);
  auto Sux = Sux_.topRows(mp);
  auto Z = Z_.topRows(mp);
  V_ = q_.stages[static_cast<size_t>(T)].Qxx[pi];
  for (int k = T - 1; k >= 0; --k) {
    const auto& st = q_.stages[static_cast<size_t>(k)];
    const StageProducts prod{q_, st};
    const auto Bp = st.B.block(xo, uo, np, mp);  // the rest of B's columns p are zero
    VB.noalias() = V_.middleCols(xo, np) * Bp;
    Suu = st.Quu.block(uo, uo, mp, mp);
    Suu.noalias() += Bp.transpose() * VB.middleRows(xo, np);
    llt.compute(Suu);
    if (llt.info() != Eigen::Success || !std::isfinite(Suu.sum())) return false;
    if (k == 0) break;
    prod.right_A(V_, VA_);
    Sux = st.Qux.middleRows(uo, mp);
    prod.add_left_Bpt(pi, VA_, Sux);
    V_ = st.Qxx[pi];
    prod.add_left_At(VA_, V_);
    Z = llt.solve(Sux);
    V_.noalias() -= Sux.transpose() * Z;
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
