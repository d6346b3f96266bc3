#include "stagewise_kkt.hpp"

#include <algorithm>
#include <cmath>

namespace gameplan::detail {

namespace {
// A pivot below this times the largest entry of its Q_uu (or S) counts as singular.
constexpr double kSingular = 1e-12;

bool regular(const Eigen::PartialPivLU<Mat>& lu, const Mat& M) {
  if (M.size() == 0) return true;
  const double scale = M.cwiseAbs().maxCoeff();
  const auto d = lu.matrixLU().diagonal().cwiseAbs();
  return std::isfinite(scale) && scale > 0 && d.minCoeff() > kSingular * scale;
}
}  // namespace

StagewiseKkt::StagewiseKkt(const KktStages& s) : s_(s) {
  const int T = s.T;
  P_.resize(static_cast<size_t>(T + 1));
  Quu_.resize(static_cast<size_t>(T));
  K_.resize(static_cast<size_t>(T));
  P_[static_cast<size_t>(T)] = s.Hxx[static_cast<size_t>(T)];
  Mat PA, PB, Quu, Qux, Pk;  // reused at every stage
  for (int k = T - 1; k >= 0 && ok_; --k) {
    const size_t i = static_cast<size_t>(k);
    const Mat& P = P_[i + 1];
    PA.noalias() = P * s.A[i];
    PB.noalias() = P * s.B[i];
    Quu = s.Huu[i];
    Quu.noalias() += s.B[i].transpose() * PB;
    Qux = s.Hux[i];
    Qux.noalias() += s.B[i].transpose() * PA;
    Quu_[i].compute(Quu);
    if (!regular(Quu_[i], Quu)) {
      ok_ = false;
      break;
    }
    K_[i] = -Quu_[i].solve(Qux);
    Pk = s.Hxx[i];
    Pk.noalias() += s.A[i].transpose() * PA;
    Pk.noalias() += Qux.transpose() * K_[i];
    P_[i] = 0.5 * (Pk + Pk.transpose());
  }
  if (!ok_ || s.rows.empty()) return;
  // The Schur complement of the held rows.
  const int m = static_cast<int>(s.rows.size());
  Zx_.resize(s.nx * (T + 1), m);
  Zu_.resize(s.nu * T, m);
  Zl_.resize(s.nx * (T + 1), m);
  Mat bx(s.nx, T + 1), bu(s.nu, T), bl(s.nx, T + 1), x, u, lambda;
  for (int r = 0; r < m; ++r) {
    const auto& row = s.rows[static_cast<size_t>(r)];
    bx.setZero();
    bu.setZero();
    bl.setZero();
    bx.col(row.step) = row.ex;
    if (row.step < T) bu.col(row.step) = row.eu;
    sweep(bx, bu, bl, x, u, lambda, row.step);
    Zx_.col(r) = Eigen::Map<const Vec>(x.data(), x.size());
    Zu_.col(r) = Eigen::Map<const Vec>(u.data(), u.size());
    Zl_.col(r) = Eigen::Map<const Vec>(lambda.data(), lambda.size());
  }
  Mat S(m, m);
  for (int i = 0; i < m; ++i) {
    const auto& row = s.rows[static_cast<size_t>(i)];
    for (int j = 0; j < m; ++j) {
      double v = row.ex.dot(Zx_.block(s.nx * row.step, j, s.nx, 1).col(0));
      if (row.step < T) v += row.eu.dot(Zu_.block(s.nu * row.step, j, s.nu, 1).col(0));
      S(i, j) = v;
    }
  }
  S_.compute(S);
  ok_ = regular(S_, S);
}

void StagewiseKkt::sweep(const Mat& bx, const Mat& bu, const Mat& bl, Mat& x, Mat& u, Mat& lambda,
                         int last) const {
  const KktStages& s = s_;
  const int T = s.T;
  // Backward: the value's linear term p_k and the feed-forward terms (zero after `last` when
  // bl is too; with bl non-zero there the caller passes T). Vectors from the workspace: the
  // Schur complement takes one sweep per held row.
  Workspace& w = work_;
  w.kff.setZero(s.nu, T);
  if (last == T)
    w.p = -bx.col(T);
  else
    w.p.setZero(s.nx);
  for (int k = std::min(last, T - 1); k >= 0; --k) {
    const size_t i = static_cast<size_t>(k);
    w.g.noalias() = P_[i + 1] * bl.col(k + 1);
    w.g = w.p - w.g;
    w.qx = -bx.col(k);
    w.qx.noalias() += s.A[i].transpose() * w.g;
    w.qu = -bu.col(k);
    w.qu.noalias() += s.B[i].transpose() * w.g;
    w.kff.col(k) = -Quu_[i].solve(w.qu);
    w.p = w.qx;
    w.p.noalias() += K_[i].transpose() * w.qu;
  }
  // Forward: states and controls; then the costates.
  x.resize(s.nx, T + 1);
  u.resize(s.nu, T);
  lambda.resize(s.nx, T + 1);
  x.col(0) = -bl.col(0);
  for (int k = 0; k < T; ++k) {
    const size_t i = static_cast<size_t>(k);
    u.col(k) = w.kff.col(k);
    u.col(k).noalias() += K_[i] * x.col(k);
    x.col(k + 1) = -bl.col(k + 1);
    x.col(k + 1).noalias() += s.A[i] * x.col(k);
    x.col(k + 1).noalias() += s.B[i] * u.col(k);
  }
  lambda.col(T) = -bx.col(T);
  lambda.col(T).noalias() += s.Hxx[static_cast<size_t>(T)] * x.col(T);
  for (int k = T - 1; k >= 0; --k) {
    const size_t i = static_cast<size_t>(k);
    lambda.col(k) = -bx.col(k);
    lambda.col(k).noalias() += s.Hxx[i] * x.col(k);
    lambda.col(k).noalias() += s.Hux[i].transpose() * u.col(k);
    lambda.col(k).noalias() += s.A[i].transpose() * lambda.col(k + 1);
  }
}

Vec StagewiseKkt::solve(const Vec& b, const std::vector<int>& stage, const std::vector<int>& row_at) const {
  const KktStages& s = s_;
  const int T = s.T, nx = s.nx, nu = s.nu;
  Mat bx(nx, T + 1), bu(nu, T), bl(nx, T + 1), x, u, lambda;
  for (int k = 0; k <= T; ++k) {
    const int o = stage[static_cast<size_t>(k)];
    bl.col(k) = b.segment(o, nx);
    bx.col(k) = b.segment(o + nx, nx);
    if (k < T) bu.col(k) = b.segment(o + 2 * nx, nu);
  }
  sweep(bx, bu, bl, x, u, lambda, T);
  Vec nu_rows;
  const int m = static_cast<int>(s.rows.size());
  if (m > 0) {
    // nu = S^-1 (E w0 - b_e), then w = w0 - Z nu (the costates alike).
    Vec rhs(m);
    for (int r = 0; r < m; ++r) {
      const auto& row = s.rows[static_cast<size_t>(r)];
      double v = row.ex.dot(x.col(row.step));
      if (row.step < T) v += row.eu.dot(u.col(row.step));
      rhs(r) = v - b(row_at[static_cast<size_t>(r)]);
    }
    nu_rows = S_.solve(rhs);
    Eigen::Map<Vec>(x.data(), x.size()) -= Zx_ * nu_rows;
    Eigen::Map<Vec>(u.data(), u.size()) -= Zu_ * nu_rows;
    Eigen::Map<Vec>(lambda.data(), lambda.size()) -= Zl_ * nu_rows;
  }
  Vec out(b.size());
  for (int k = 0; k <= T; ++k) {
    const int o = stage[static_cast<size_t>(k)];
    out.segment(o, nx) = lambda.col(k);
    out.segment(o + nx, nx) = x.col(k);
    if (k < T) out.segment(o + 2 * nx, nu) = u.col(k);
  }
  for (int r = 0; r < m; ++r) out(row_at[static_cast<size_t>(r)]) = nu_rows(r);
  return out;
}

}  // namespace gameplan::detail
