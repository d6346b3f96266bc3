#include "gameplan/fit/sensitivity.hpp"

#include <Eigen/SparseCore>
#include <Eigen/SparseLU>

#include <chrono>
#include <optional>
#include <cmath>
#include <stdexcept>

#include "gameplan/game/potential.hpp"
#include "gameplan/verify/stationarity.hpp"
#include "sparse_ldl.hpp"
#include "stagewise_kkt.hpp"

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

/// Where the unknowns sit: stage by stage, lambda_k (the multiplier of x_0 = x0 or of
/// x_k = f(x_{k-1}, u_{k-1})), x_k, u_k (k < T), then the rows held at step k. In this order the
/// KKT matrix is banded (stage k couples only to k - 1 and k + 1), so its factor has no fill
/// beyond the band: 5x faster than the primal-then-dual order on the crossing.
struct Layout {
  int T = 0, nx = 0, nu = 0;
  std::vector<int> stage;  // T + 2 entries: where stage k starts (the last: the size)
  std::vector<int> rows;   // held row r's position
  Layout() = default;
  Layout(int T_, int nx_, int nu_, const std::vector<HeldRow>& held) : T(T_), nx(nx_), nu(nu_) {
    std::vector<int> per_step(static_cast<size_t>(T + 1), 0);
    for (const HeldRow& h : held) ++per_step[static_cast<size_t>(h.step)];
    stage.push_back(0);
    for (int k = 0; k <= T; ++k)
      stage.push_back(stage.back() + 2 * nx + (k < T ? nu : 0) + per_step[static_cast<size_t>(k)]);
    std::vector<int> next(static_cast<size_t>(T + 1));
    for (int k = 0; k <= T; ++k) next[static_cast<size_t>(k)] = stage[static_cast<size_t>(k)] + 2 * nx + (k < T ? nu : 0);
    for (const HeldRow& h : held) rows.push_back(next[static_cast<size_t>(h.step)]++);
  }
  int lambda(int k) const { return stage[static_cast<size_t>(k)]; }
  int x(int k) const { return stage[static_cast<size_t>(k)] + nx; }
  int u(int k) const { return stage[static_cast<size_t>(k)] + 2 * nx; }
  int row(int r) const { return rows[static_cast<size_t>(r)]; }
  int size() const { return stage.back(); }
  /// The largest |F| over the stationarity rows (first) and over the equalities (second).
  std::pair<double, double> residuals(const Vec& F) const {
    double stationary = 0.0, feasible = 0.0;
    for (int k = 0; k <= T; ++k) {
      stationary = std::max(stationary, F.segment(x(k), nx + (k < T ? nu : 0)).lpNorm<Eigen::Infinity>());
      feasible = std::max(feasible, F.segment(lambda(k), nx).lpNorm<Eigen::Infinity>());
    }
    for (int r : rows) feasible = std::max(feasible, std::abs(F(r)));
    return {stationary, feasible};
  }
};

/// The Lagrangian L = P + sum_k lambda_k' e_k + sum nu' c, e_0 = x0 - x_0,
/// e_{k+1} = f(x_k, u_k) - x_{k+1}: its gradient in z and the equalities, at fixed (z, y), in
/// the layout's order. Zero at a KKT point; its derivative in theta is dF/dtheta. Without
/// `with_dynamics` the dynamics' terms (A' lambda_{k+1} - lambda_k, B' lambda_{k+1} and the
/// defects) are left out: for differences in a theta the dynamics do not depend on, where
/// they cancel (they were most of the evaluation's time).
void kkt_residual(const Ocp& ocp, const Trajectory& t, const Mat& lambda,
                  const std::vector<Mat>& nu, const std::vector<HeldRow>& held, const Layout& L,
                  Vec& F, bool with_dynamics = true) {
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
    F.segment(L.x(k), nx) = d.lx;
    if (k < T) F.segment(L.u(k), nu_dim) = d.lu;
    if (with_dynamics) {
      F.segment(L.x(k), nx) -= lambda.col(k);
    }
    if (k < T && with_dynamics) {
      ocp.linearize(k, x, u, A, B);
      F.segment(L.x(k), nx) += A.transpose() * lambda.col(k + 1);
      F.segment(L.u(k), nu_dim) += B.transpose() * lambda.col(k + 1);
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
  F.segment(L.lambda(0), nx) = ocp.initial_state() - t.X.col(0);  // x0 is a parameter: always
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

/// The KKT matrix [H J'; J 0] at (z*, y*) by stages: the Lagrangian's exact Hessian (cost,
/// dynamics curvature weighted by the costates, the held rows' curvature), the dynamics'
/// Jacobians and the held rows.
detail::KktStages kkt_stages(const Ocp& ocp, const Trajectory& eq, const Mat& lambda, const ActiveSet& active) {
  const int T = ocp.horizon(), nx = ocp.state_dim(), nu = ocp.control_dim();
  detail::KktStages S;
  S.T = T, S.nx = nx, S.nu = nu;
  StageDerivatives d;
  d.resize(nx, nu);
  Mat A(nx, nx), B(nx, nu), cx, cu;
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
    S.Hxx.push_back(std::move(Hxx));
    if (k < T) {
      ocp.linearize(k, x, u, A, B);
      S.Huu.push_back(std::move(Huu));
      S.Hux.push_back(std::move(Hux));
      S.A.push_back(A);
      S.B.push_back(B);
    }
  }
  for (const HeldRow& h : active.held) {
    const auto& con = ocp.constraints()[static_cast<size_t>(h.term)];
    cx.resize(con->dim(), nx);
    cu.resize(con->dim(), nu);
    con->jacobian(eq.X.col(h.step), control_at(ocp, eq, h.step), cx, cu);
    S.rows.push_back({h.step, cx.row(h.row).transpose(), h.step < T ? Vec(cu.row(h.row).transpose()) : Vec()});
  }
  return S;
}

Eigen::SparseMatrix<double> sparse_matrix(const detail::KktStages& S, const Layout& L) {
  std::vector<Eigen::Triplet<double>> trip;
  const Mat minus_identity = -Mat::Identity(S.nx, S.nx);
  for (int k = 0; k <= S.T; ++k) {
    const size_t i = static_cast<size_t>(k);
    add_dense(trip, L.x(k), L.x(k), S.Hxx[i], false);
    if (k < S.T) {
      add_dense(trip, L.u(k), L.u(k), S.Huu[i], false);
      add_dense(trip, L.u(k), L.x(k), S.Hux[i], true);
      add_dense(trip, L.lambda(k + 1), L.x(k), S.A[i], true);
      add_dense(trip, L.lambda(k + 1), L.u(k), S.B[i], true);
      add_dense(trip, L.lambda(k + 1), L.x(k + 1), minus_identity, true);
    }
  }
  add_dense(trip, L.lambda(0), L.x(0), minus_identity, true);
  for (size_t r = 0; r < S.rows.size(); ++r) {
    const auto& row = S.rows[r];
    add_dense(trip, L.row(static_cast<int>(r)), L.x(row.step), row.ex.transpose(), true);
    if (row.step < S.T) add_dense(trip, L.row(static_cast<int>(r)), L.u(row.step), row.eu.transpose(), true);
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
  // K solved stage by stage (Riccati and the held rows' Schur complement), refined once
  // against the sparse K; a sparse LU where the recursion cannot (a singular stage).
  detail::KktStages stages;
  mutable std::unique_ptr<detail::StagewiseKkt> riccati;
  // Where the recursion's dense joint state costs more (a crowd): a sparse LDL' of K, its
  // solves refined against K; the recursion again where the refinement stalls.
  mutable std::unique_ptr<detail::SparseLdl> ldl;
  Eigen::SparseMatrix<double> K;
  // Made at the first solve the recursion gets wrong (mutable: solves are const for callers).
  mutable Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  mutable bool use_lu = false;
  /// K^-1 b by the recursion, refined once against K when its residual is not at round-off,
  /// and by the sparse LU when even then it is not.
  Vec solve(const Vec& b) const;
  /// Factors K: by stages where every stage is regular; else by a sparse LU.
  void factor();
  void factor_riccati() const;
  void factor_lu() const;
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

void EquilibriumSensitivity::Impl::factor() {
  K = sparse_matrix(stages, layout);
  const double T = stages.T, nx = stages.nx, nu = stages.nu, m = static_cast<double>(stages.rows.size());
  // The recursion's flops: each stage's products and Q_uu's LU, one sweep per held row.
  const double recursion = T * (2 * nx * nx * nx + 4 * nx * nx * nu + nu * nu * nu) + m * T * 6 * nx * nx;
  if (nx >= 32) {  // below, the recursion's dense products win whatever the sparsity
    std::vector<char> primal(static_cast<size_t>(layout.size()), 0);
    for (int k = 0; k <= stages.T; ++k) {
      const int o = layout.stage[static_cast<size_t>(k)];
      for (int i = 0; i < stages.nx + (k < stages.T ? stages.nu : 0); ++i) primal[static_cast<size_t>(o + stages.nx + i)] = 1;
    }
    auto sparse = std::make_unique<detail::SparseLdl>(K, primal);
    // CHOLMOD's simplicial factor runs at about a quarter of the dense products' rate.
    if (4.0 * sparse->flops() < recursion && sparse->factor()) {
      ldl = std::move(sparse);
      return;
    }
  }
  factor_riccati();
}

void EquilibriumSensitivity::Impl::factor_riccati() const {
  ldl.reset();
  riccati = std::make_unique<detail::StagewiseKkt>(stages);
  if (!riccati->ok()) factor_lu();
}

void EquilibriumSensitivity::Impl::factor_lu() const {
  use_lu = true;
  lu.analyzePattern(K);
  lu.factorize(K);
  if (lu.info() != Eigen::Success)
    throw std::invalid_argument("sensitivity: the KKT matrix is singular at the solution (a degenerate equilibrium: "
                                "dependent active constraints or a flat direction of the potential), so the "
                                "equilibrium has no derivative there");
}

Vec EquilibriumSensitivity::Impl::solve(const Vec& b) const {
  const double tol = 1e-12 * std::max(b.lpNorm<Eigen::Infinity>(), std::numeric_limits<double>::min());
  if (ldl) {
    // The shifts are 1e-10 of K's largest entry: each refinement gains about that much.
    Vec x = ldl->solve(b);
    for (int it = 0; it < 6 && x.allFinite(); ++it) {
      const Vec r = b - K * x;
      if (r.lpNorm<Eigen::Infinity>() <= tol * (1.0 + x.lpNorm<Eigen::Infinity>())) return x;
      x += ldl->solve(r);
    }
    factor_riccati();  // the refinement stalled: an ill-conditioned K
  }
  if (!use_lu) {
    // Round-off of the recursion: n eps times the terms' size. A larger residual is refined
    // once; one that stays (an ill-conditioned stage the pivots did not catch) takes the LU.
    Vec x = riccati->solve(b, layout.stage, layout.rows);
    Vec r = b - K * x;
    if (r.allFinite() && r.lpNorm<Eigen::Infinity>() <= tol * (1.0 + x.lpNorm<Eigen::Infinity>())) return x;
    x += riccati->solve(r, layout.stage, layout.rows);
    r = b - K * x;
    if (r.allFinite() && r.lpNorm<Eigen::Infinity>() <= 1e3 * tol * (1.0 + x.lpNorm<Eigen::Infinity>())) return x;
    factor_lu();
  }
  return lu.solve(b);
}

void EquilibriumSensitivity::Impl::parameter_derivatives(const ParameterizedGame& family, const Ocp& ocp,
                                                         const Trajectory& eq, const Mat& lambda,
                                                         const ActiveSet& active, double relative_step) {
  const int P = static_cast<int>(family.values.size());
  const auto& build = family.unchecked_game ? family.unchecked_game : family.game;
  dF.resize(layout.size(), P);
  Vec F0_cost;  // F0 without the dynamics' terms, for one-sided differences (made when needed)
  for (int p = 0; p < P; ++p) {
    const std::string& name = family.names[static_cast<size_t>(p)];
    const double v = family.values(p);
    const double h = relative_step * std::max(std::abs(v), 1e-2);
    const bool dynamics = name == "dt" || name == "horizon" || name.find(".dynamics.") != std::string::npos;
    const auto residual_at = [&](double value, Vec& F) {
      Vec theta = family.values;
      theta(p) = value;
      std::optional<Ocp> built;
      try {
        built.emplace(potential_of(build(theta)));
      } catch (const std::exception&) {
        return false;  // a theta the game refuses (a weight below 0): one-sided instead
      }
      const Ocp& o = *built;
      if (o.state_dim() != ocp.state_dim() || o.control_dim() != ocp.control_dim() || o.horizon() != ocp.horizon() ||
          o.constraints().size() != ocp.constraints().size())
        throw std::invalid_argument("sensitivity: changing '" + name +
                                    "' changes the game's structure (its terms or sizes), so it has no derivative here");
      kkt_residual(o, eq, lambda, active.multipliers, active.held, layout, F, dynamics);
      return true;
    };
    Vec Fp, Fm;
    const bool up = residual_at(v + h, Fp), down = residual_at(v - h, Fm);
    if (up != down && !dynamics && F0_cost.size() == 0)
      kkt_residual(ocp, eq, lambda, active.multipliers, active.held, layout, F0_cost, false);
    const Vec& F0 = dynamics ? this->F0 : F0_cost;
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
  const Ocp ocp = potential_of(family.unchecked_game ? family.unchecked_game(family.values) : family.game(family.values));
  const int T = ocp.horizon(), nx = ocp.state_dim(), nu = ocp.control_dim();
  if (eq.X.rows() != nx || eq.X.cols() != T + 1 || eq.U.rows() != nu || eq.U.cols() != T)
    throw std::invalid_argument("sensitivity: the trajectory's sizes do not match the game's");
  if (!eq.X.allFinite() || !eq.U.allFinite())
    throw std::invalid_argument("sensitivity: the trajectory is not finite");

  ActiveSet active = active_set(ocp, eq, options);
  I.layout = Layout(T, nx, nu, active.held);
  const Mat lambda = costates(ocp, eq, active.multipliers);
  kkt_residual(ocp, eq, lambda, active.multipliers, active.held, I.layout, I.F0);
  const auto [stationary, feasible] = I.layout.residuals(I.F0);
  I.stats.kkt_residual = stationary / active.scale;
  I.stats.feasibility = feasible;
  I.parameter_derivatives(family, ocp, eq, lambda, active, options.relative_step);
  I.stats.build_ms = ms_since(t_build);

  const auto t_factor = Clock::now();
  I.stages = kkt_stages(ocp, eq, lambda, active);
  I.factor();
  I.stats.factor_ms = ms_since(t_factor);
  I.stats.unknowns = I.layout.size();
  I.stats.linear_solve = I.use_lu ? "sparse-lu" : I.ldl ? "sparse-ldl" : "riccati";
  I.stats.active_rows = static_cast<int>(active.held.size());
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
  return impl_->unpack(-Vec(impl_->solve(impl_->dF.col(p))));
}

std::vector<TrajectoryDerivative> EquilibriumSensitivity::jacobian() const {
  std::vector<TrajectoryDerivative> out;
  for (int p = 0; p < num_parameters(); ++p) out.push_back(derivative(p));
  return out;
}

TrajectoryDerivative EquilibriumSensitivity::newton_step() const { return impl_->unpack(-Vec(impl_->solve(impl_->F0))); }

Trajectory refine_equilibrium(const Game& game, const Trajectory& equilibrium, int iterations) {
  ParameterizedGame fixed;
  fixed.values.resize(0);
  fixed.game = [&game](const Vec&) { return game; };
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
