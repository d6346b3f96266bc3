#include "game_riccati.hpp"

#include <cmath>

namespace gameplan::detail {

GameRiccati::GameRiccati(const GameKkt& q) {
  const int nx = q.nx, nu = q.nu, T = q.T;
  const size_t stages = static_cast<size_t>(T + 1), players = static_cast<size_t>(q.N);
  lu_.assign(static_cast<size_t>(T), Eigen::PartialPivLU<Mat>(nu));
  K_.assign(stages, Mat::Zero(nu, nx));
  M_.assign(stages, std::vector<Mat>(players, Mat::Zero(nx, nx)));
  mvec_.assign(stages, std::vector<Vec>(players, Vec::Zero(nx)));
  kff_.assign(stages, Vec::Zero(nu));
  W_.assign(players, Mat::Zero(nx, nu));
  MA_.assign(players, Mat::Zero(nx, nx));
  S_ = Mat::Zero(nu, nu);
  P_ = Mat::Zero(nu, nx);
  X_ = Mat::Zero(nx, nx);
  s_ = Vec::Zero(nu);
  w_ = v_ = dx_ = Vec::Zero(nx);
}

bool GameRiccati::factorize(const GameKkt& q, double min_pivot_ratio) {
  const int T = q.T;
  const size_t players = static_cast<size_t>(q.N);
  failed_ = -1;
  for (size_t p = 0; p < players; ++p) M_[static_cast<size_t>(T)][p] = q.stages[static_cast<size_t>(T)].Qxx[p];
  for (int k = T - 1; k >= 0; --k) {
    const auto& st = q.stages[static_cast<size_t>(k)];
    const StageProducts prod{q, st};
    const auto& next = M_[static_cast<size_t>(k + 1)];
    for (size_t p = 0; p < players; ++p) {
      const int uo = q.uoff[p], mp = q.m[p];
      prod.right_B(next[p], W_[p]);
      S_.middleRows(uo, mp) = st.Quu.middleRows(uo, mp);
      prod.add_left_Bpt(p, W_[p], S_.middleRows(uo, mp));
      if (k >= 1) {
        prod.right_A(next[p], MA_[p]);
        P_.middleRows(uo, mp) = st.Qux.middleRows(uo, mp);
        prod.add_left_Bpt(p, MA_[p], P_.middleRows(uo, mp));
      }
    }
    auto& lu = lu_[static_cast<size_t>(k)];
    lu.compute(S_);
    // Singular (or not finite): the smallest pivot against the largest (Eigen's rcond()
    // estimate would allocate).
    const auto pivots = lu.matrixLU().diagonal().cwiseAbs();
    if (!(pivots.minCoeff() >= min_pivot_ratio * pivots.maxCoeff())) {  // (also NaN)
      failed_ = k;
      return false;
    }
    if (k == 0) break;
    Mat& K = K_[static_cast<size_t>(k)];
    K.noalias() = lu.solve(P_);
    K = -K;
    // M^p_k = Qxx^p + A' M^p (A + B K) + Qxu^p K, with M^p (A + B K) = M^p A + (M^p B) K.
    auto& here = M_[static_cast<size_t>(k)];
    for (size_t p = 0; p < players; ++p) {
      X_ = MA_[p];
      X_.noalias() += W_[p] * K;
      here[p] = st.Qxx[p];
      prod.add_left_At(X_, here[p]);
      here[p].noalias() += st.Qxu[p] * K;
    }
  }
  return true;
}

void GameRiccati::solve(const GameKkt& q, const Vec& G, Vec& dz) {
  const int T = q.T, nx = q.nx, nu = q.nu;
  for (int p = 0; p < q.N; ++p) mvec_[static_cast<size_t>(T)][static_cast<size_t>(p)] = G.segment(q.row_x(p, T), nx);
  for (int k = T - 1; k >= 0; --k) {
    const auto& st = q.stages[static_cast<size_t>(k)];
    const auto& Mn = M_[static_cast<size_t>(k + 1)];
    const auto& mn = mvec_[static_cast<size_t>(k + 1)];
    const auto rdyn = G.segment(q.row_dyn(k), nx);
    for (int p = 0; p < q.N; ++p) {
      const size_t pi = static_cast<size_t>(p);
      const int uo = q.uoff[pi], mp = q.m[pi];
      w_ = mn[pi];
      w_.noalias() += Mn[pi] * rdyn;
      s_.segment(uo, mp) = G.segment(q.row_u(k) + uo, mp);
      s_.segment(uo, mp).noalias() += st.B.middleCols(uo, mp).transpose() * w_;
    }
    Vec& kff = kff_[static_cast<size_t>(k)];
    kff.noalias() = lu_[static_cast<size_t>(k)].solve(s_);
    kff = -kff;
    if (k == 0) break;
    v_ = rdyn;
    v_.noalias() += st.B * kff;
    auto& here = mvec_[static_cast<size_t>(k)];
    for (int p = 0; p < q.N; ++p) {
      const size_t pi = static_cast<size_t>(p);
      w_ = mn[pi];
      w_.noalias() += Mn[pi] * v_;
      here[pi] = G.segment(q.row_x(p, k), nx);
      here[pi].noalias() += st.A.transpose() * w_;
      here[pi].noalias() += st.Qxu[pi] * kff;
    }
  }
  dx_.setZero();
  for (int k = 0; k < T; ++k) {
    const auto& st = q.stages[static_cast<size_t>(k)];
    auto du = dz.segment(q.u(k), nu);
    du = kff_[static_cast<size_t>(k)];
    if (k >= 1) du.noalias() += K_[static_cast<size_t>(k)] * dx_;
    auto dxn = dz.segment(q.x(k + 1), nx);
    dxn = G.segment(q.row_dyn(k), nx);
    dxn.noalias() += st.A * dx_;
    dxn.noalias() += st.B * du;
    for (int p = 0; p < q.N; ++p) {
      const size_t pi = static_cast<size_t>(p);
      auto dmu = dz.segment(q.mu(p, k), nx);
      dmu = mvec_[static_cast<size_t>(k + 1)][pi];
      dmu.noalias() += M_[static_cast<size_t>(k + 1)][pi] * dxn;
    }
    dx_ = dxn;
  }
}

}  // namespace gameplan::detail
