#include "gameplan/verify/stationarity.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>

namespace gameplan {

namespace {

// One stage of the KKT conditions restricted to the free blocks' states S:
//   control rows   r_k = l_u(k) + B_k' lambda_{k+1} + C_u(k)' nu_k        (k < T)
//   costates       lambda_k = l_x(k) + A_k' lambda_{k+1} + C_x(k)' nu_k   (lambda_T: no A term)
struct Stage {
  Mat A, B;              // A_SS, B_S
  Vec lx, lu;
  Mat Cx, Cu;            // the active rows at this step (a dropped row is zeroed)
  std::vector<char> inequality;
  std::vector<std::pair<int, int>> source;  // per active row: (constraint term, its row)
  Mat K;                 // nu_k = K lambda_{k+1} + kappa (the least-squares fit)
  Vec kappa;
  double rho = 0.0;      // Tikhonov term on nu, relative to the stage's scale
};

// The least-squares multipliers minimise sum_k |r_k|^2 + rho |nu_k|^2. Given lambda_{k+1}, the
// earlier terms depend on it through a quadratic W_k(lambda) = lambda' P lambda + 2 p' lambda:
// a Riccati recursion forward in k (the costates run backward), then back-substitution.
void fit_multipliers(std::vector<Stage>& st, int T) {
  const int ns = static_cast<int>(st[static_cast<size_t>(T)].lx.size());
  Mat P = Mat::Zero(ns, ns);
  Vec p = Vec::Zero(ns);
  for (int k = 0; k < T; ++k) {
    Stage& s = st[static_cast<size_t>(k)];
    const int rows = static_cast<int>(s.Cx.rows());
    Mat Ry = s.B.transpose(), Ly = s.A.transpose();
    Vec r0 = s.lu, l0 = s.lx;
    if (rows > 0) {
      const Mat CxP = s.Cx * P;
      Mat H = s.Cu * s.Cu.transpose() + CxP * s.Cx.transpose();
      s.rho = 1e-13 * std::max(H.diagonal().maxCoeff(), std::numeric_limits<double>::min());
      H.diagonal().array() += s.rho;
      const Mat G = s.Cu * s.B.transpose() + CxP * s.A.transpose();
      const Vec g0 = s.Cu * s.lu + s.Cx * (P * s.lx + p);
      const Eigen::LDLT<Mat> ldlt(H);
      s.K = -ldlt.solve(G);
      s.kappa = -ldlt.solve(g0);
      Ry += s.Cu.transpose() * s.K;
      Ly += s.Cx.transpose() * s.K;
      r0 += s.Cu.transpose() * s.kappa;
      l0 += s.Cx.transpose() * s.kappa;
    }
    const Mat PLy = P * Ly;
    Mat Pn = Ry.transpose() * Ry + Ly.transpose() * PLy;
    Vec pn = Ry.transpose() * r0 + Ly.transpose() * (P * l0 + p);
    if (rows > 0) {
      Pn += s.rho * s.K.transpose() * s.K;
      pn += s.rho * s.K.transpose() * s.kappa;
    }
    P = 0.5 * (Pn + Pn.transpose());
    p = pn;
  }
  Stage& f = st[static_cast<size_t>(T)];
  if (f.Cx.rows() > 0) {
    Mat H = f.Cx * P * f.Cx.transpose();
    f.rho = 1e-13 * std::max(H.diagonal().maxCoeff(), std::numeric_limits<double>::min());
    H.diagonal().array() += f.rho;
    f.K = Mat::Zero(f.Cx.rows(), ns);
    f.kappa = -H.ldlt().solve(f.Cx * (P * f.lx + p));
  }
}

// One backward sweep of the control conditions: the multipliers are the fit's (nu_k = K_k
// lambda_{k+1} + kappa_k, with `clamp` the negative inequality ones set to 0 and their rows
// listed in `negative`) or, without `fit`, the given ones (nus sized for every stage with
// rows). Fills nus and, if asked, the control residuals R[k]; `finite` false on a non-finite
// value.
struct SweepResult {
  double residual = 0.0, scale = 0.0;
  bool finite = true;
};

SweepResult sweep(std::vector<Stage>& st, int T, bool fit, bool clamp, std::vector<Vec>& nus,
                  std::vector<Vec>* R, std::vector<std::pair<int, int>>* negative) {
  SweepResult out;
  auto fix = [&](const Stage& s, Vec& v, int k) {
    if (!clamp) return;
    for (int r = 0; r < v.size(); ++r)
      if (s.inequality[static_cast<size_t>(r)] && v(r) < 0) {
        if (negative && s.Cx.row(r).squaredNorm() + s.Cu.row(r).squaredNorm() > 0) negative->emplace_back(k, r);
        v(r) = 0.0;
      }
  };
  Stage& f = st[static_cast<size_t>(T)];
  Vec lambda = f.lx, next, Btl, rk, Ctn;  // sized once, reused at every step
  if (f.Cx.rows() > 0) {
    if (fit) nus[static_cast<size_t>(T)] = f.kappa;
    fix(f, nus[static_cast<size_t>(T)], T);
    lambda += f.Cx.transpose() * nus[static_cast<size_t>(T)];
  }
  for (int k = T - 1; k >= 0; --k) {
    Stage& s = st[static_cast<size_t>(k)];
    Btl.noalias() = s.B.transpose() * lambda;
    rk = s.lu + Btl;
    next = s.lx;
    next.noalias() += s.A.transpose() * lambda;
    double cterm = 0.0;
    if (s.Cx.rows() > 0) {
      Vec& v = nus[static_cast<size_t>(k)];
      if (fit) v = s.K * lambda + s.kappa;
      fix(s, v, k);
      Ctn.noalias() = s.Cu.transpose() * v;
      rk += Ctn;
      cterm = Ctn.cwiseAbs().maxCoeff();
      next.noalias() += s.Cx.transpose() * v;
    }
    out.finite = out.finite && rk.allFinite() && Btl.allFinite() && std::isfinite(cterm);
    if (!out.finite) return out;
    out.residual = std::max(out.residual, rk.cwiseAbs().maxCoeff());
    out.scale = std::max({out.scale, s.lu.cwiseAbs().maxCoeff(), Btl.cwiseAbs().maxCoeff(), cterm});
    if (R) (*R)[static_cast<size_t>(k)] = rk;
    lambda.swap(next);
  }
  return out;
}

// Lawson and Hanson's active-set method for the same least squares with the inequalities'
// multipliers >= 0 (the equalities' free): rows enter one at a time by the gradient of
// 1/2 sum_k |r_k|^2, and a fit that makes an entered multiplier negative is cut back to the
// boundary, so it finds the non-negative fit where dropping every negative row of the plain
// fit loses a row that is needed (several neighbours pressing on an agent at the same steps:
// their rows are dependent and the plain fit's minimum-norm multipliers come out of sign).
// Cx0, Cu0: the stages' rows; nus gets the multipliers (>= 0 on inequalities).
constexpr int kMaxEntered = 400, kMaxCutBacks = 50;  // bounds on the method's work

SweepResult nonnegative_fit(std::vector<Stage>& st, int T, const std::vector<Mat>& Cx0,
                            const std::vector<Mat>& Cu0, std::vector<Vec>& nus) {
  const int ns = static_cast<int>(st[static_cast<size_t>(T)].lx.size());
  std::vector<std::vector<char>> in(static_cast<size_t>(T + 1));
  int candidates = 0;
  for (int k = 0; k <= T; ++k) {
    Stage& s = st[static_cast<size_t>(k)];
    const int rows = static_cast<int>(Cx0[static_cast<size_t>(k)].rows());
    in[static_cast<size_t>(k)].assign(static_cast<size_t>(rows), 0);
    for (int r = 0; r < rows; ++r) {
      in[static_cast<size_t>(k)][static_cast<size_t>(r)] = s.inequality[static_cast<size_t>(r)] ? 0 : 1;
      candidates += s.inequality[static_cast<size_t>(r)] ? 1 : 0;
    }
    nus[static_cast<size_t>(k)] = Vec::Zero(rows);
  }
  auto apply_set = [&]() {
    for (int k = 0; k <= T; ++k) {
      Stage& s = st[static_cast<size_t>(k)];
      s.Cx = Cx0[static_cast<size_t>(k)];
      s.Cu = Cu0[static_cast<size_t>(k)];
      for (int r = 0; r < s.Cx.rows(); ++r)
        if (!in[static_cast<size_t>(k)][static_cast<size_t>(r)]) {
          s.Cx.row(r).setZero();
          s.Cu.row(r).setZero();
        }
    }
  };
  std::vector<Vec> R(static_cast<size_t>(T)), z(static_cast<size_t>(T + 1));
  SweepResult at;
  // The equalities first (always in the set), then one inequality per outer iteration.
  apply_set();
  fit_multipliers(st, T);
  at = sweep(st, T, true, false, nus, &R, nullptr);
  double first_gain = -1.0;
  const int max_outer = std::min(3 * candidates + 10, kMaxEntered);
  for (int outer = 0; outer <= max_outer && at.finite; ++outer) {
    // w = -d/dnu (1/2 sum |r_k|^2) per row: -(Cu r_k + Cx dx_k), dx the linearised rollout of R.
    Vec dx = Vec::Zero(ns);
    int bk = -1, br = -1;
    double best = 0.0;
    for (int k = 0; k <= T; ++k) {
      const Mat& Cx = Cx0[static_cast<size_t>(k)];
      for (int r = 0; r < Cx.rows(); ++r) {
        if (in[static_cast<size_t>(k)][static_cast<size_t>(r)]) continue;
        double w = -Cx.row(r).dot(dx);
        if (k < T) w -= Cu0[static_cast<size_t>(k)].row(r).dot(R[static_cast<size_t>(k)]);
        if (w > best) {
          best = w;
          bk = k;
          br = r;
        }
      }
      if (k < T) {
        const Stage& s = st[static_cast<size_t>(k)];
        dx = s.A * dx + s.B * R[static_cast<size_t>(k)];
      }
    }
    if (first_gain < 0) first_gain = best;
    if (bk < 0 || !(best > 1e-14 * first_gain)) break;
    in[static_cast<size_t>(bk)][static_cast<size_t>(br)] = 1;
    for (int inner = 0; inner < kMaxCutBacks; ++inner) {
      apply_set();
      fit_multipliers(st, T);
      if (!sweep(st, T, true, false, z, nullptr, nullptr).finite) return SweepResult{0, 0, false};
      // The largest step from nus towards the fit z that keeps every entered multiplier >= 0.
      double alpha = 1.0;
      for (int k = 0; k <= T; ++k)
        for (int r = 0; r < z[static_cast<size_t>(k)].size(); ++r) {
          const Stage& s = st[static_cast<size_t>(k)];
          if (!s.inequality[static_cast<size_t>(r)] || !in[static_cast<size_t>(k)][static_cast<size_t>(r)]) continue;
          const double zn = z[static_cast<size_t>(k)](r), cur = nus[static_cast<size_t>(k)](r);
          if (zn <= 0) alpha = std::min(alpha, cur / (cur - zn));
        }
      for (int k = 0; k <= T; ++k) nus[static_cast<size_t>(k)] += alpha * (z[static_cast<size_t>(k)] - nus[static_cast<size_t>(k)]);
      if (alpha >= 1.0) break;
      for (int k = 0; k <= T; ++k)
        for (int r = 0; r < nus[static_cast<size_t>(k)].size(); ++r)
          if (st[static_cast<size_t>(k)].inequality[static_cast<size_t>(r)] && nus[static_cast<size_t>(k)](r) <= 0) {
            nus[static_cast<size_t>(k)](r) = 0.0;
            in[static_cast<size_t>(k)][static_cast<size_t>(r)] = 0;
          }
    }
    apply_set();
    at = sweep(st, T, false, true, nus, &R, nullptr);
  }
  return at;
}

}  // namespace

Stationarity stationarity(const Ocp& ocp, const Trajectory& t, double active_tolerance, Mat* control_residuals) {
  const int T = ocp.horizon(), nx = ocp.state_dim(), nu = ocp.control_dim();
  std::vector<int> S;
  for (const auto& b : ocp.blocks())
    if (b.control_offset >= 0)
      for (int r = 0; r < b.dynamics->state_dim(); ++r) S.push_back(b.state_offset + r);
  const int ns = static_cast<int>(S.size());
  auto restrict_rows = [&](const Mat& M) {  // M(S, :)
    Mat out(ns, M.cols());
    for (int r = 0; r < ns; ++r) out.row(r) = M.row(S[static_cast<size_t>(r)]);
    return out;
  };
  auto restrict_cols = [&](const Mat& M) {  // M(:, S)
    Mat out(M.rows(), ns);
    for (int c = 0; c < ns; ++c) out.col(c) = M.col(S[static_cast<size_t>(c)]);
    return out;
  };

  std::vector<Stage> st(static_cast<size_t>(T + 1));
  StageDerivatives d;
  d.resize(nx, nu);
  Mat A(nx, nx), B(nx, nu), cx, cu;
  Vec c;
  Stationarity out;
  for (int k = 0; k <= T; ++k) {
    Stage& s = st[static_cast<size_t>(k)];
    const CVecRef u = k < T ? CVecRef(t.U.col(k)) : CVecRef(ocp.no_control());
    ocp.cost_derivatives(k, t.X.col(k), u, HessianMode::GaussNewton, d);
    Vec lx_S(ns);
    for (int r = 0; r < ns; ++r) lx_S(r) = d.lx(S[static_cast<size_t>(r)]);
    s.lx = lx_S;
    s.lu = k < T ? Vec(d.lu) : Vec::Zero(nu);
    if (k < T && nu > 0) out.curvature = std::max(out.curvature, d.luu.diagonal().maxCoeff());
    if (k < T) {
      ocp.linearize(k, t.X.col(k), t.U.col(k), A, B);
      s.A = restrict_cols(restrict_rows(A));
      s.B = restrict_rows(B);
    }
    std::vector<Vec> rx, ru;
    for (size_t term = 0; term < ocp.constraints().size(); ++term) {
      const auto& con = ocp.constraints()[term];
      if (!con->active_at(k, T)) continue;
      const int dim = con->dim();
      c.resize(dim);
      cx.resize(dim, nx);
      cu.resize(dim, nu);
      con->evaluate(t.X.col(k), u, c);
      bool any = false;
      for (int r = 0; r < dim; ++r)
        any = any || con->kind() == ConstraintKind::Equality || !(c(r) < -active_tolerance);
      if (!any) continue;
      con->jacobian(t.X.col(k), u, cx, cu);
      for (int r = 0; r < dim; ++r) {
        const bool ineq = con->kind() == ConstraintKind::Inequality;
        if (ineq && c(r) < -active_tolerance) continue;
        Vec row_x(ns);
        for (int q = 0; q < ns; ++q) row_x(q) = cx(r, S[static_cast<size_t>(q)]);
        rx.push_back(row_x);
        ru.push_back(k < T ? Vec(cu.row(r).transpose()) : Vec::Zero(nu));
        s.inequality.push_back(ineq);
        s.source.emplace_back(static_cast<int>(term), r);
      }
    }
    const int rows = static_cast<int>(rx.size());
    s.Cx.resize(rows, ns);
    s.Cu.resize(rows, nu);
    for (int r = 0; r < rows; ++r) {
      s.Cx.row(r) = rx[static_cast<size_t>(r)].transpose();
      s.Cu.row(r) = ru[static_cast<size_t>(r)].transpose();
    }
    out.active_rows += rows;
  }

  // Least squares, then drop the inequalities whose multiplier came out negative (they cannot
  // be active in a KKT point) and fit again. The last pass clamps instead, which can only
  // overstate the residual.
  constexpr int kPasses = 12;
  std::vector<Mat> Cx0, Cu0;  // the active rows, kept before the first is dropped
  std::vector<Vec> nus(static_cast<size_t>(T + 1));
  SweepResult fit;
  for (int pass = 0; pass < kPasses; ++pass) {
    fit_multipliers(st, T);
    std::vector<std::pair<int, int>> negative;
    fit = sweep(st, T, true, true, nus, nullptr, &negative);
    if (!fit.finite || negative.empty() || pass + 1 == kPasses) break;
    if (Cx0.empty())
      for (const Stage& s : st) {
        Cx0.push_back(s.Cx);
        Cu0.push_back(s.Cu);
      }
    for (const auto& [k, r] : negative) {
      st[static_cast<size_t>(k)].Cx.row(r).setZero();
      st[static_cast<size_t>(k)].Cu.row(r).setZero();
    }
  }
  if (!fit.finite) {
    out.residual = out.scale = out.relative = std::numeric_limits<double>::quiet_NaN();
    if (control_residuals) control_residuals->setConstant(nu, T, out.residual);
    return out;
  }
  // Not an exact fit and an inequality dropped: the non-negative least squares proper, kept
  // where it fits better (both residuals are honest: multipliers >= 0).
  const double plain = fit.residual == 0.0 ? 0.0 : fit.residual / fit.scale;
  if (plain > 1e-9 && !Cx0.empty()) {
    std::vector<Vec> nn(static_cast<size_t>(T + 1));
    const SweepResult lh = nonnegative_fit(st, T, Cx0, Cu0, nn);
    if (lh.finite && lh.residual / lh.scale < plain) {
      fit = lh;
      nus = nn;
    }
  }
  for (const auto& con : ocp.constraints()) out.multipliers.push_back(Mat::Zero(con->dim(), T + 1));
  for (int k = 0; k <= T; ++k) {
    const Stage& s = st[static_cast<size_t>(k)];
    for (int r = 0; r < nus[static_cast<size_t>(k)].size(); ++r) {
      const auto [term, row] = s.source[static_cast<size_t>(r)];
      out.multipliers[static_cast<size_t>(term)](row, k) = nus[static_cast<size_t>(k)](r);
    }
  }
  if (control_residuals) {  // the rows with the multipliers as fitted (and clamped)
    std::vector<Vec> R(static_cast<size_t>(T));
    sweep(st, T, false, false, nus, &R, nullptr);
    control_residuals->resize(nu, T);
    for (int k = 0; k < T; ++k) control_residuals->col(k) = R[static_cast<size_t>(k)];
  }
  out.residual = fit.residual;
  out.scale = fit.scale;
  out.relative = out.residual == 0.0 ? 0.0 : out.residual / out.scale;
  return out;
}

}  // namespace gameplan
