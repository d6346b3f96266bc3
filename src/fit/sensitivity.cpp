#include "gameplan/fit/sensitivity.hpp"

#include <Eigen/SparseCore>
#include <Eigen/SparseLU>

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "gameplan/game/potential.hpp"
#include "gameplan/verify/stationarity.hpp"

namespace gameplan {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// A constraint row held as an equality of the KKT system.
struct HeldRow {
  int term, step, row;
};

/// Where the unknowns sit: per stage k, x_k then u_k (k < T); then the costates lambda_0..T
/// (the multipliers of x_0 = x0 and of x_{k+1} = f(x_k, u_k)); then the held rows.
struct Layout {
  int T = 0, nx = 0, nu = 0, rows = 0;
  int x(int k) const { return k * (nx + nu); }
  int u(int k) const { return k * (nx + nu) + nx; }
  int primal() const { return T * (nx + nu) + nx; }
  int lambda(int k) const { return primal() + k * nx; }
  int row(int r) const { return primal() + (T + 1) * nx + r; }
  int size() const { return primal() + (T + 1) * nx + rows; }
};

/// The Lagrangian L = P + sum_k lambda_k' e_k + sum nu' c, e_0 = x0 - x_0,
/// e_{k+1} = f(x_k, u_k) - x_{k+1}: its gradient in z and the equalities, at fixed (z, y), in
/// the layout's order. Zero at a KKT point; its derivative in theta is dF/dtheta.
void kkt_residual(const Ocp& ocp, const Trajectory& t, const Mat& lambda,
                  const std::vector<Mat>& nu, const std::vector<HeldRow>& held, const Layout& L,
                  Vec& F) {
  const int T = L.T, nx = L.nx, nu_dim = L.nu;
  F.setZero(L.size());
  StageDerivatives d;
  d.resize(nx, nu_dim);
  Mat A(nx, nx), B(nx, nu_dim), cx, cu;
  Vec c, next(nx);
  for (int k = 0; k <= T; ++k) {
    const CVecRef x = t.X.col(k);
    const CVecRef u = k < T ? CVecRef(t.U.col(k)) : CVecRef(ocp.no_control());
    ocp.cost_derivatives(k, x, u, HessianMode::GaussNewton, d);
    F.segment(L.x(k), nx) = d.lx - lambda.col(k);
    if (k < T) {
      ocp.linearize(k, x, u, A, B);
      F.segment(L.x(k), nx) += A.transpose() * lambda.col(k + 1);
      F.segment(L.u(k), nu_dim) = d.lu + B.transpose() * lambda.col(k + 1);
      ocp.step(k, x, u, next);
      F.segment(L.lambda(k + 1), nx) = next - t.X.col(k + 1);
    }
    for (size_t term = 0; term < ocp.constraints().size(); ++term) {
      const auto& con = ocp.constraints()[term];
      if (!con->active_at(k, T)) continue;
      const Vec w = nu[term].col(k);
      if (w.isZero(0.0)) continue;
      cx.resize(con->dim(), nx);
      cu.resize(con->dim(), nu_dim);
      con->jacobian(x, u, cx, cu);
      F.segment(L.x(k), nx) += cx.transpose() * w;
      if (k < T) F.segment(L.u(k), nu_dim) += cu.transpose() * w;
    }
  }
  F.segment(L.lambda(0), nx) = ocp.initial_state() - t.X.col(0);
  for (size_t r = 0; r < held.size(); ++r) {
    const auto& con = ocp.constraints()[static_cast<size_t>(held[r].term)];
    const int k = held[r].step;
    c.resize(con->dim());
    con->evaluate(t.X.col(k), k < T ? CVecRef(t.U.col(k)) : CVecRef(ocp.no_control()), c);
    F(L.row(static_cast<int>(r))) = c(held[r].row);
  }
}

Ocp potential_of(const Game& game) {
  const PotentialAnalysis analysis = analyze_potential(game);
  if (!analysis.is_potential)
    throw std::invalid_argument("sensitivities are taken on the potential's KKT conditions, and this game is "
                                "not a WCPDG: " + analysis.diagnosis);
  return make_potential_ocp(game, analysis);
}

void add_dense(std::vector<Eigen::Triplet<double>>& out, int r0, int c0, const Mat& M, bool mirror) {
  for (int c = 0; c < M.cols(); ++c)
    for (int r = 0; r < M.rows(); ++r)
      if (M(r, c) != 0.0) {
        out.emplace_back(r0 + r, c0 + c, M(r, c));
        if (mirror) out.emplace_back(c0 + c, r0 + r, M(r, c));
      }
}

}  // namespace

struct EquilibriumSensitivity::Impl {
  std::vector<std::string> names;
  Layout layout;
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  Mat dF;  // size x parameters: dF/dtheta
  Vec F0;  // the residual at the solution
  std::vector<WeakRow> weak;
  SensitivityStats stats;

  Vec solve(const Vec& rhs) const {
    Vec s = lu.solve(rhs);
    return s;
  }
  TrajectoryDerivative unpack(const Vec& dz) const {
    const Layout& L = layout;
    TrajectoryDerivative out{Mat(L.nx, L.T + 1), Mat(L.nu, L.T)};
    for (int k = 0; k <= L.T; ++k) {
      out.dX.col(k) = dz.segment(L.x(k), L.nx);
      if (k < L.T) out.dU.col(k) = dz.segment(L.u(k), L.nu);
    }
    return out;
  }
};

EquilibriumSensitivity::EquilibriumSensitivity(const ParameterizedGame& family, const Trajectory& eq,
                                               const SensitivityOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& I = *impl_;
  I.names = family.names;
  const int P = static_cast<int>(family.values.size());
  if (static_cast<int>(family.names.size()) != P)
    throw std::invalid_argument("sensitivity: as many parameter names as values are needed");
  const auto t_build = Clock::now();
  const Game game = family.game(family.values);
  const Ocp ocp = potential_of(game);
  const int T = ocp.horizon(), nx = ocp.state_dim(), nu = ocp.control_dim();
  if (eq.X.rows() != nx || eq.X.cols() != T + 1 || eq.U.rows() != nu || eq.U.cols() != T)
    throw std::invalid_argument("sensitivity: the trajectory's sizes do not match the game's");
  if (!eq.X.allFinite() || !eq.U.allFinite())
    throw std::invalid_argument("sensitivity: the trajectory is not finite");

  // The multipliers: least squares on the rows with slack below the tolerance (non-negative
  // for inequalities), then the costates by the backward recursion
  // lambda_k = l_x + A_k' lambda_{k+1} + C_x' nu_k, which makes the state conditions exact.
  const Stationarity st = stationarity(ocp, eq, options.slack_tolerance);
  std::vector<Mat> nu_held = st.multipliers;
  const double scale = std::max(st.scale, std::numeric_limits<double>::min());
  std::vector<HeldRow> held;
  Vec c;
  for (size_t term = 0; term < ocp.constraints().size(); ++term) {
    const auto& con = ocp.constraints()[term];
    for (int k = 0; k <= T; ++k) {
      if (!con->active_at(k, T)) continue;
      c.resize(con->dim());
      con->evaluate(eq.X.col(k), k < T ? CVecRef(eq.U.col(k)) : CVecRef(ocp.no_control()), c);
      for (int r = 0; r < con->dim(); ++r) {
        const double m = st.multipliers[term](r, k);
        if (con->kind() == ConstraintKind::Equality) {
          held.push_back({static_cast<int>(term), k, r});
          continue;
        }
        const double slack = -c(r);
        if (slack > options.slack_tolerance) continue;
        if (m > options.multiplier_tolerance * scale) {
          held.push_back({static_cast<int>(term), k, r});
        } else {
          I.weak.push_back({con->describe(), static_cast<int>(term), k, r, slack, m});
          nu_held[term](r, k) = 0.0;
        }
      }
    }
  }
  Layout& L = I.layout;
  L = {T, nx, nu, static_cast<int>(held.size())};
  Mat lambda(nx, T + 1);
  {
    StageDerivatives d;
    d.resize(nx, nu);
    Mat A(nx, nx), B(nx, nu), cx, cu;
    for (int k = T; k >= 0; --k) {
      const CVecRef u = k < T ? CVecRef(eq.U.col(k)) : CVecRef(ocp.no_control());
      ocp.cost_derivatives(k, eq.X.col(k), u, HessianMode::GaussNewton, d);
      lambda.col(k) = d.lx;
      if (k < T) {
        ocp.linearize(k, eq.X.col(k), u, A, B);
        lambda.col(k) += A.transpose() * lambda.col(k + 1);
      }
      for (size_t term = 0; term < ocp.constraints().size(); ++term) {
        const auto& con = ocp.constraints()[term];
        if (!con->active_at(k, T) || nu_held[term].col(k).isZero(0.0)) continue;
        cx.resize(con->dim(), nx);
        cu.resize(con->dim(), nu);
        con->jacobian(eq.X.col(k), u, cx, cu);
        lambda.col(k) += cx.transpose() * nu_held[term].col(k);
      }
    }
  }

  // dF/dtheta by central differences of the residual at the fixed solution (one-sided where
  // the game refuses theta - h or theta + h: a weight at its bound 0).
  Vec& F0 = I.F0;
  kkt_residual(ocp, eq, lambda, nu_held, held, L, F0);
  I.stats.kkt_residual = F0.head(L.primal()).lpNorm<Eigen::Infinity>() / scale;
  I.stats.feasibility = F0.tail(L.size() - L.primal()).lpNorm<Eigen::Infinity>();
  I.dF.resize(L.size(), P);
  for (int p = 0; p < P; ++p) {
    const double v = family.values(p);
    const double h = options.relative_step * std::max(std::abs(v), 1e-2);
    const auto residual_at = [&](double value, Vec& F) {
      Vec theta = family.values;
      theta(p) = value;
      Game g;
      try {
        g = family.game(theta);
      } catch (const std::exception&) {
        return false;
      }
      const Ocp o = potential_of(g);
      if (o.state_dim() != nx || o.control_dim() != nu || o.horizon() != T ||
          o.constraints().size() != ocp.constraints().size())
        throw std::invalid_argument("sensitivity: changing '" + family.names[static_cast<size_t>(p)] +
                                    "' changes the game's structure (its terms or sizes), so it has no derivative here");
      kkt_residual(o, eq, lambda, nu_held, held, L, F);
      return true;
    };
    Vec Fp, Fm;
    const bool up = residual_at(v + h, Fp), down = residual_at(v - h, Fm);
    if (up && down)
      I.dF.col(p) = (Fp - Fm) / (2 * h);
    else if (up)
      I.dF.col(p) = (Fp - F0) / h;
    else if (down)
      I.dF.col(p) = (F0 - Fm) / h;
    else
      throw std::invalid_argument("sensitivity: the game refuses '" + family.names[static_cast<size_t>(p)] +
                                  "' on both sides of its value");
  }
  I.stats.build_ms = ms_since(t_build);

  // The KKT matrix [H J'; J 0] at (z*, y*): the Lagrangian's exact Hessian (cost, dynamics
  // curvature weighted by the costates, the held rows' curvature) and the equalities' Jacobian.
  const auto t_factor = Clock::now();
  std::vector<Eigen::Triplet<double>> trip;
  {
    StageDerivatives d;
    d.resize(nx, nu);
    Mat A(nx, nx), B(nx, nu), cx, cu, Hc;
    for (int k = 0; k <= T; ++k) {
      const CVecRef x = eq.X.col(k);
      const CVecRef u = k < T ? CVecRef(eq.U.col(k)) : CVecRef(ocp.no_control());
      ocp.cost_derivatives(k, x, u, HessianMode::Exact, d);
      Mat Hxx = d.lxx;
      Mat Huu = k < T ? d.luu : Mat(0, 0);
      Mat Hux = k < T ? d.lux : Mat(0, nx);
      if (k < T) {
        for (const auto& b : ocp.blocks()) {
          const int n = b.dynamics->state_dim(), m = b.dynamics->control_dim();
          Mat Hb(n + m, n + m);
          b.dynamics->second_order(x.segment(b.state_offset, n), u.segment(b.control_offset, m),
                                   lambda.col(k + 1).segment(b.state_offset, n), Hb);
          Hxx.block(b.state_offset, b.state_offset, n, n) += Hb.topLeftCorner(n, n);
          Huu.block(b.control_offset, b.control_offset, m, m) += Hb.bottomRightCorner(m, m);
          Hux.block(b.control_offset, b.state_offset, m, n) += Hb.bottomLeftCorner(m, n);
        }
      }
      for (size_t term = 0; term < ocp.constraints().size(); ++term) {
        const auto& con = ocp.constraints()[term];
        if (!con->active_at(k, T) || nu_held[term].col(k).isZero(0.0)) continue;
        con->add_curvature(x, nu_held[term].col(k), Hxx);
        if (k < T) con->add_control_curvature(u, nu_held[term].col(k), Huu);
      }
      add_dense(trip, L.x(k), L.x(k), Hxx, false);
      if (k < T) {
        add_dense(trip, L.u(k), L.u(k), Huu, false);
        add_dense(trip, L.u(k), L.x(k), Hux, true);
        ocp.linearize(k, x, u, A, B);
        add_dense(trip, L.lambda(k + 1), L.x(k), A, true);
        add_dense(trip, L.lambda(k + 1), L.u(k), B, true);
        add_dense(trip, L.lambda(k + 1), L.x(k + 1), -Mat::Identity(nx, nx), true);
      }
    }
    add_dense(trip, L.lambda(0), L.x(0), -Mat::Identity(nx, nx), true);
    for (size_t r = 0; r < held.size(); ++r) {
      const auto& con = ocp.constraints()[static_cast<size_t>(held[r].term)];
      const int k = held[r].step;
      cx.resize(con->dim(), nx);
      cu.resize(con->dim(), nu);
      con->jacobian(eq.X.col(k), k < T ? CVecRef(eq.U.col(k)) : CVecRef(ocp.no_control()), cx, cu);
      add_dense(trip, L.row(static_cast<int>(r)), L.x(k), cx.row(held[r].row), true);
      if (k < T) add_dense(trip, L.row(static_cast<int>(r)), L.u(k), cu.row(held[r].row), true);
    }
  }
  Eigen::SparseMatrix<double> K(L.size(), L.size());
  K.setFromTriplets(trip.begin(), trip.end());
  K.makeCompressed();
  I.lu.analyzePattern(K);
  I.lu.factorize(K);
  if (I.lu.info() != Eigen::Success)
    throw std::invalid_argument("sensitivity: the KKT matrix is singular at the solution (a degenerate equilibrium: "
                                "dependent active constraints or a flat direction of the potential), so the "
                                "equilibrium has no derivative there");
  I.stats.factor_ms = ms_since(t_factor);
  I.stats.unknowns = L.size();
  I.stats.active_rows = L.rows;
}

EquilibriumSensitivity::~EquilibriumSensitivity() = default;
EquilibriumSensitivity::EquilibriumSensitivity(EquilibriumSensitivity&&) noexcept = default;
EquilibriumSensitivity& EquilibriumSensitivity::operator=(EquilibriumSensitivity&&) noexcept = default;

int EquilibriumSensitivity::num_parameters() const { return static_cast<int>(impl_->dF.cols()); }
const std::vector<std::string>& EquilibriumSensitivity::names() const { return impl_->names; }
const std::vector<WeakRow>& EquilibriumSensitivity::weakly_active() const { return impl_->weak; }
const SensitivityStats& EquilibriumSensitivity::stats() const { return impl_->stats; }

TrajectoryDerivative EquilibriumSensitivity::derivative(int p) const {
  if (p < 0 || p >= num_parameters()) throw std::out_of_range("sensitivity: no parameter " + std::to_string(p));
  return impl_->unpack(-impl_->solve(impl_->dF.col(p)));
}

std::vector<TrajectoryDerivative> EquilibriumSensitivity::jacobian() const {
  std::vector<TrajectoryDerivative> out;
  for (int p = 0; p < num_parameters(); ++p) out.push_back(derivative(p));
  return out;
}

TrajectoryDerivative EquilibriumSensitivity::newton_step() const { return impl_->unpack(-impl_->solve(impl_->F0)); }

Trajectory refine_equilibrium(const Game& game, const Trajectory& equilibrium, int iterations) {
  ParameterizedGame fixed{{}, Vec(0), [&game](const Vec&) { return game; }};
  const Ocp ocp = potential_of(game);
  Trajectory t = equilibrium;
  for (int it = 0; it < iterations; ++it) {
    const TrajectoryDerivative step = EquilibriumSensitivity(fixed, t).newton_step();
    t.U += step.dU;
    ocp.rollout(t.U, t.X);
  }
  return t;
}

Vec EquilibriumSensitivity::vjp(const Mat& dX, const Mat& dU) const {
  const Layout& L = impl_->layout;
  Vec g = Vec::Zero(L.size());
  const bool has_x = dX.size() > 0, has_u = dU.size() > 0;
  if ((has_x && (dX.rows() != L.nx || dX.cols() != L.T + 1)) || (has_u && (dU.rows() != L.nu || dU.cols() != L.T)))
    throw std::invalid_argument("vjp: the cotangent's sizes do not match the trajectory's");
  for (int k = 0; k <= L.T; ++k) {
    if (has_x) g.segment(L.x(k), L.nx) = dX.col(k);
    if (has_u && k < L.T) g.segment(L.u(k), L.nu) = dU.col(k);
  }
  // K is symmetric: the adjoint is a solve with K itself.
  const Vec a = impl_->solve(g);
  return -(impl_->dF.transpose() * a);
}

}  // namespace gameplan
