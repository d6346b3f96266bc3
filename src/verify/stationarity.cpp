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

}  // namespace

Stationarity stationarity(const Ocp& ocp, const Trajectory& t, double active_tolerance) {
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
  Vec lambda(ns), nu_k, rk(nu), Btl(nu), Ctn(nu), next(ns);
  for (const auto& con : ocp.constraints()) out.multipliers.push_back(Mat::Zero(con->dim(), T + 1));
  auto record = [&](const Stage& s, const Vec& nu_v, int k) {
    for (int r = 0; r < nu_v.size(); ++r) {
      const auto [term, row] = s.source[static_cast<size_t>(r)];
      out.multipliers[static_cast<size_t>(term)](row, k) = nu_v(r);
    }
  };
  for (int pass = 0; pass < kPasses; ++pass) {
    const bool last = pass + 1 == kPasses;
    fit_multipliers(st, T);
    out.residual = out.scale = 0.0;
    bool finite = true, dropped = false;
    auto fix_signs = [&](Stage& s, Vec& nu_v) {
      for (int r = 0; r < nu_v.size(); ++r) {
        if (!s.inequality[static_cast<size_t>(r)] || !(nu_v(r) < 0)) continue;
        if (last) {
          nu_v(r) = 0.0;
        } else if (s.Cx.row(r).squaredNorm() + s.Cu.row(r).squaredNorm() > 0) {
          s.Cx.row(r).setZero();
          s.Cu.row(r).setZero();
          dropped = true;
        }
      }
    };
    Stage& f = st[static_cast<size_t>(T)];
    lambda = f.lx;
    if (f.Cx.rows() > 0) {
      nu_k = f.kappa;
      fix_signs(f, nu_k);
      record(f, nu_k, T);
      lambda += f.Cx.transpose() * nu_k;
    }
    for (int k = T - 1; k >= 0; --k) {
      Stage& s = st[static_cast<size_t>(k)];
      Btl.noalias() = s.B.transpose() * lambda;
      rk = s.lu + Btl;
      next = s.lx;
      next.noalias() += s.A.transpose() * lambda;
      double cterm = 0.0;
      if (s.Cx.rows() > 0) {
        nu_k = s.K * lambda + s.kappa;
        fix_signs(s, nu_k);
        record(s, nu_k, k);
        Ctn.noalias() = s.Cu.transpose() * nu_k;
        rk += Ctn;
        cterm = Ctn.cwiseAbs().maxCoeff();
        next.noalias() += s.Cx.transpose() * nu_k;
      }
      finite = finite && rk.allFinite() && Btl.allFinite() && std::isfinite(cterm);
      if (!finite) break;
      out.residual = std::max(out.residual, rk.cwiseAbs().maxCoeff());
      out.scale = std::max({out.scale, s.lu.cwiseAbs().maxCoeff(), Btl.cwiseAbs().maxCoeff(), cterm});
      lambda.swap(next);
    }
    if (!finite) {
      out.residual = out.scale = out.relative = std::numeric_limits<double>::quiet_NaN();
      return out;
    }
    if (!dropped) break;
  }
  out.relative = out.residual == 0.0 ? 0.0 : out.residual / out.scale;
  return out;
}

}  // namespace gameplan
