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

/// The control at step k, or the problem's zero control at the terminal step.
CVecRef control_at(const Ocp& ocp, const Trajectory& t, int k) {
  return k < ocp.horizon() ? CVecRef(t.U.col(k)) : CVecRef(ocp.no_control());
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
    const CVecRef u = control_at(ocp, t, k);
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
    con->evaluate(t.X.col(k), control_at(ocp, t, k), c);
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

/// The active set at a solution: the rows held as equalities, the weakly active ones, and the
/// multipliers (least squares on the rows with slack below the tolerance, non-negative for
/// inequalities; zero on the rows not held).
struct ActiveSet {
  std::vector<HeldRow> held;
  std::vector<WeakRow> weak;
  std::vector<Mat> multipliers;
  double scale = 0.0;  // of the stationarity conditions' terms
};

ActiveSet active_set(const Ocp& ocp, const Trajectory& eq, const SensitivityOptions& options) {
  const int T = ocp.horizon();
  const Stationarity st = stationarity(ocp, eq, options.slack_tolerance);
  ActiveSet a;
  a.multipliers = st.multipliers;
  a.scale = std::max(st.scale, std::numeric_limits<double>::min());
  Vec c;
  for (size_t term = 0; term < ocp.constraints().size(); ++term) {
    const auto& con = ocp.constraints()[term];
    const int t = static_cast<int>(term);
    for (int k = 0; k <= T; ++k) {
      if (!con->active_at(k, T)) continue;
      c.resize(con->dim());
      con->evaluate(eq.X.col(k), control_at(ocp, eq, k), c);
      for (int r = 0; r < con->dim(); ++r) {
        const double m = st.multipliers[term](r, k), slack = -c(r);
        if (con->kind() == ConstraintKind::Equality || (slack <= options.slack_tolerance &&
                                                        m > options.multiplier_tolerance * a.scale)) {
          a.held.push_back({t, k, r});
        } else if (slack <= options.slack_tolerance) {
          a.weak.push_back({con->describe(), t, k, r, slack, m});
          a.multipliers[term](r, k) = 0.0;
        }
      }
    }
  }
  return a;
}

/// The costates by the backward recursion lambda_k = l_x + A_k' lambda_{k+1} + C_x' nu_k, which
/// makes the state conditions exact.
Mat costates(const Ocp& ocp, const Trajectory& eq, const std::vector<Mat>& nu) {
  const int T = ocp.horizon(), nx = ocp.state_dim(), nu_dim = ocp.control_dim();
  Mat lambda(nx, T + 1);
  StageDerivatives d;
  d.resize(nx, nu_dim);
  Mat A(nx, nx), B(nx, nu_dim), cx, cu;
  for (int k = T; k >= 0; --k) {
    const CVecRef u = control_at(ocp, eq, k);
    ocp.cost_derivatives(k, eq.X.col(k), u, HessianMode::GaussNewton, d);
    lambda.col(k) = d.lx;
    if (k < T) {
      ocp.linearize(k, eq.X.col(k), u, A, B);
      lambda.col(k) += A.transpose() * lambda.col(k + 1);
    }
    for (size_t term = 0; term < ocp.constraints().size(); ++term) {
      const auto& con = ocp.constraints()[term];
      if (!con->active_at(k, T) || nu[term].col(k).isZero(0.0)) continue;
      cx.resize(con->dim(), nx);
      cu.resize(con->dim(), nu_dim);
      con->jacobian(eq.X.col(k), u, cx, cu);
      lambda.col(k) += cx.transpose() * nu[term].col(k);
    }
  }
  return lambda;
}

/// The KKT matrix [H J'; J 0] at (z*, y*): the Lagrangian's exact Hessian (cost, dynamics
/// curvature weighted by the costates, the held rows' curvature) and the equalities' Jacobian.
Eigen::SparseMatrix<double> kkt_matrix(const Ocp& ocp, const Trajectory& eq, const Mat& lambda,
                                       const ActiveSet& active, const Layout& L) {
  const int T = L.T, nx = L.nx, nu = L.nu;
  std::vector<Eigen::Triplet<double>> trip;
  StageDerivatives d;
  d.resize(nx, nu);
  Mat A(nx, nx), B(nx, nu), cx, cu;
  const Mat minus_identity = -Mat::Identity(nx, nx);
  for (int k = 0; k <= T; ++k) {
    const CVecRef x = eq.X.col(k);
    const CVecRef u = control_at(ocp, eq, k);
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
      const auto w = active.multipliers[term].col(k);
      if (!con->active_at(k, T) || w.isZero(0.0)) continue;
      con->add_curvature(x, w, Hxx);
      if (k < T) con->add_control_curvature(u, w, Huu);
    }
    add_dense(trip, L.x(k), L.x(k), Hxx, false);
    if (k < T) {
      add_dense(trip, L.u(k), L.u(k), Huu, false);
      add_dense(trip, L.u(k), L.x(k), Hux, true);
      ocp.linearize(k, x, u, A, B);
      add_dense(trip, L.lambda(k + 1), L.x(k), A, true);
      add_dense(trip, L.lambda(k + 1), L.u(k), B, true);
      add_dense(trip, L.lambda(k + 1), L.x(k + 1), minus_identity, true);
    }
  }
  add_dense(trip, L.lambda(0), L.x(0), minus_identity, true);
  for (size_t r = 0; r < active.held.size(); ++r) {
    const HeldRow& h = active.held[r];
    const auto& con = ocp.constraints()[static_cast<size_t>(h.term)];
    cx.resize(con->dim(), nx);
    cu.resize(con->dim(), nu);
    con->jacobian(eq.X.col(h.step), control_at(ocp, eq, h.step), cx, cu);
    add_dense(trip, L.row(static_cast<int>(r)), L.x(h.step), cx.row(h.row), true);
    if (h.step < T) add_dense(trip, L.row(static_cast<int>(r)), L.u(h.step), cu.row(h.row), true);
  }
  Eigen::SparseMatrix<double> K(L.size(), L.size());
  K.setFromTriplets(trip.begin(), trip.end());
  K.makeCompressed();
  return K;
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

  TrajectoryDerivative unpack(const Vec& dz) const {
    const Layout& L = layout;
    TrajectoryDerivative out{Mat(L.nx, L.T + 1), Mat(L.nu, L.T)};
    for (int k = 0; k <= L.T; ++k) {
      out.dX.col(k) = dz.segment(L.x(k), L.nx);
      if (k < L.T) out.dU.col(k) = dz.segment(L.u(k), L.nu);
    }
    return out;
  }
  /// dF/dtheta by central differences of the residual at the fixed solution (one-sided where
  /// the game refuses theta - h or theta + h: a weight at its bound 0).
  void parameter_derivatives(const ParameterizedGame& family, const Ocp& ocp, const Trajectory& eq,
                             const Mat& lambda, const ActiveSet& active, double relative_step);
};

void EquilibriumSensitivity::Impl::parameter_derivatives(const ParameterizedGame& family, const Ocp& ocp,
                                                         const Trajectory& eq, const Mat& lambda,
                                                         const ActiveSet& active, double relative_step) {
  const int P = static_cast<int>(family.values.size());
  dF.resize(layout.size(), P);
  for (int p = 0; p < P; ++p) {
    const std::string& name = family.names[static_cast<size_t>(p)];
    const double v = family.values(p);
    const double h = relative_step * std::max(std::abs(v), 1e-2);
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
      if (o.state_dim() != ocp.state_dim() || o.control_dim() != ocp.control_dim() || o.horizon() != ocp.horizon() ||
          o.constraints().size() != ocp.constraints().size())
        throw std::invalid_argument("sensitivity: changing '" + name +
                                    "' changes the game's structure (its terms or sizes), so it has no derivative here");
      kkt_residual(o, eq, lambda, active.multipliers, active.held, layout, F);
      return true;
    };
    Vec Fp, Fm;
    const bool up = residual_at(v + h, Fp), down = residual_at(v - h, Fm);
    if (up && down)
      dF.col(p) = (Fp - Fm) / (2 * h);
    else if (up)
      dF.col(p) = (Fp - F0) / h;
    else if (down)
      dF.col(p) = (F0 - Fm) / h;
    else
      throw std::invalid_argument("sensitivity: the game refuses '" + name + "' on both sides of its value");
  }
}

EquilibriumSensitivity::EquilibriumSensitivity(const ParameterizedGame& family, const Trajectory& eq,
                                               const SensitivityOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& I = *impl_;
  I.names = family.names;
  if (family.names.size() != static_cast<size_t>(family.values.size()))
    throw std::invalid_argument("sensitivity: as many parameter names as values are needed");
  const auto t_build = Clock::now();
  const Ocp ocp = potential_of(family.game(family.values));
  const int T = ocp.horizon(), nx = ocp.state_dim(), nu = ocp.control_dim();
  if (eq.X.rows() != nx || eq.X.cols() != T + 1 || eq.U.rows() != nu || eq.U.cols() != T)
    throw std::invalid_argument("sensitivity: the trajectory's sizes do not match the game's");
  if (!eq.X.allFinite() || !eq.U.allFinite())
    throw std::invalid_argument("sensitivity: the trajectory is not finite");

  ActiveSet active = active_set(ocp, eq, options);
  I.layout = {T, nx, nu, static_cast<int>(active.held.size())};
  const Mat lambda = costates(ocp, eq, active.multipliers);
  kkt_residual(ocp, eq, lambda, active.multipliers, active.held, I.layout, I.F0);
  I.stats.kkt_residual = I.F0.head(I.layout.primal()).lpNorm<Eigen::Infinity>() / active.scale;
  I.stats.feasibility = I.F0.tail(I.layout.size() - I.layout.primal()).lpNorm<Eigen::Infinity>();
  I.parameter_derivatives(family, ocp, eq, lambda, active, options.relative_step);
  I.stats.build_ms = ms_since(t_build);

  const auto t_factor = Clock::now();
  const Eigen::SparseMatrix<double> K = kkt_matrix(ocp, eq, lambda, active, I.layout);
  I.lu.analyzePattern(K);
  I.lu.factorize(K);
  if (I.lu.info() != Eigen::Success)
    throw std::invalid_argument("sensitivity: the KKT matrix is singular at the solution (a degenerate equilibrium: "
                                "dependent active constraints or a flat direction of the potential), so the "
                                "equilibrium has no derivative there");
  I.stats.factor_ms = ms_since(t_factor);
  I.stats.unknowns = I.layout.size();
  I.stats.active_rows = I.layout.rows;
  I.weak = std::move(active.weak);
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
  return impl_->unpack(-Vec(impl_->lu.solve(impl_->dF.col(p))));
}

std::vector<TrajectoryDerivative> EquilibriumSensitivity::jacobian() const {
  std::vector<TrajectoryDerivative> out;
  for (int p = 0; p < num_parameters(); ++p) out.push_back(derivative(p));
  return out;
}

TrajectoryDerivative EquilibriumSensitivity::newton_step() const { return impl_->unpack(-Vec(impl_->lu.solve(impl_->F0))); }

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
  const Vec a = impl_->lu.solve(g);
  return -(impl_->dF.transpose() * a);
}

}  // namespace gameplan
