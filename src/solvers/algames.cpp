#include "gameplan/solvers/algames.hpp"

#include <Eigen/SparseCore>
#include <Eigen/SparseLU>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

#include "../game/game_terms.hpp"
#include "augmented_lagrangian.hpp"

namespace gameplan {

AlgamesOptions AlgamesOptions::at_tolerance(double tol) {
  AlgamesOptions o;
  o.optimality_tolerance = o.dynamics_tolerance = o.constraint_tolerance = tol;
  o.max_outer_iterations = 20;
  o.max_inner_iterations = 50;
  o.penalty_max = 1e9;
  return o;
}

void AlgamesOptions::validate() const {
  auto bad = [](const std::string& w) { throw std::invalid_argument("algames options: " + w); };
  if (max_outer_iterations < 1 || max_inner_iterations < 1) bad("iteration limits must be >= 1");
  if (!(penalty_initial > 0) || !(penalty_scaling > 1) || !(penalty_max >= penalty_initial))
    bad("need penalty_initial > 0, penalty_scaling > 1, penalty_max >= penalty_initial");
  if (!(regularization >= 0)) bad("regularization must be >= 0");
  if (max_line_search < 1) bad("max_line_search must be >= 1");
  if (!(sufficient_decrease > 0 && sufficient_decrease < 1)) bad("sufficient_decrease must be in (0, 1)");
  if (!(optimality_tolerance > 0 && dynamics_tolerance > 0 && constraint_tolerance > 0))
    bad("tolerances must be > 0");
}

// The unknowns, stage by stage: z = [u_0, x_1, mu^1_0 .. mu^N_0, u_1, x_2, mu^._1, ...]; the
// residual rows follow the same layout: [player rows of u_k, dynamics k, players' rows of
// x_{k+1}], so row and column blocks pair up and the Jacobian is block banded.
struct AlgamesSolver::Workspace {
  explicit Workspace(const Game& g) : joint(g.horizon, g.dt) {}
  Ocp joint;                                  // the dynamics and every shared constraint
  std::vector<std::unique_ptr<Ocp>> player;   // J^nu and the constraints nu is part of
  std::vector<std::vector<Mat>> lambda, mu;   // each player's own copy
  std::vector<std::unique_ptr<detail::AugmentedObjective>> objective;
  std::vector<int> uoff, m;
  int N = 0, T = 0, nx = 0, nu = 0, stride = 0, n = 0;
  int u(int k) const { return k * stride; }
  int x(int k) const { return (k - 1) * stride + nu; }  // k >= 1
  int mu_(int p, int k) const { return k * stride + nu + nx + p * nx; }
  int row_u(int k) const { return k * stride; }
  int row_dyn(int k) const { return k * stride + nu; }
  int row_x(int p, int k) const { return (k - 1) * stride + nu + nx + p * nx; }  // k >= 1

  StageDerivatives d;
  Mat A, B, Hxx, Hux, Huu, Hb;
  Vec f, x0, zero_u, scratch;
  Vec z, dz, z_trial, G, G_trial;
  std::vector<Eigen::Triplet<double>> pattern;
  std::vector<int> slot;  // entry t of the fixed visiting order -> its index in J's values
  Eigen::SparseMatrix<double> J;
  Eigen::SparseLU<Eigen::SparseMatrix<double>, Eigen::COLAMDOrdering<int>> lu;
  Mat X;  // states of z, nx x (T+1), for the violation
  Trajectory traj;

  CVecRef state(const Vec& zz, int k) const {
    return k == 0 ? CVecRef(x0) : CVecRef(zz.segment(x(k), nx));
  }
  CVecRef control(const Vec& zz, int k) const {
    return k == T ? CVecRef(zero_u) : CVecRef(zz.segment(u(k), nu));
  }

  // mu^p_k contracted with the second derivatives of the joint dynamics at stage k.
  void dynamics_curvature(const Vec& zz, int p, int k) {
    Hxx.setZero();
    Hux.setZero();
    Huu.setZero();
    const auto xk = state(zz, k);
    const auto uk = control(zz, k);
    const auto mk = zz.segment(mu_(p, k), nx);
    for (const auto& b : joint.blocks()) {
      const int bn = b.dynamics->state_dim(), bm = b.dynamics->control_dim();
      auto H = Hb.topLeftCorner(bn + bm, bn + bm);
      b.dynamics->second_order(xk.segment(b.state_offset, bn), uk.segment(b.control_offset, bm),
                               mk.segment(b.state_offset, bn), H);
      Hxx.block(b.state_offset, b.state_offset, bn, bn) = H.topLeftCorner(bn, bn);
      Hux.block(b.control_offset, b.state_offset, bm, bn) = H.bottomLeftCorner(bm, bn);
      Huu.block(b.control_offset, b.control_offset, bm, bm) = H.bottomRightCorner(bm, bm);
    }
  }
};

namespace {

// Visits every structural entry of the Jacobian in one fixed order, emit(row, col, value).
template <class W, class Emit>
void visit_jacobian(W& w, const Vec& z, double reg, Emit&& emit) {
  auto block = [&](int r0, int c0, const auto& M) {
    for (int j = 0; j < M.cols(); ++j)
      for (int i = 0; i < M.rows(); ++i) emit(r0 + i, c0 + j, M(i, j));
  };
  auto minus_identity = [&](int r0, int c0, int size) {
    for (int i = 0; i < size; ++i) emit(r0 + i, c0 + i, -1.0);
  };
  const int T = w.T, nx = w.nx;
  for (int k = 0; k <= T; ++k) {
    const auto xk = w.state(z, k);
    const auto uk = w.control(z, k);
    if (k < T) {
      w.joint.linearize(k, xk, uk, w.A, w.B);
      // dynamics rows: f(x_k, u_k) - x_{k+1}
      if (k >= 1) block(w.row_dyn(k), w.x(k), w.A);
      block(w.row_dyn(k), w.u(k), w.B);
      minus_identity(w.row_dyn(k), w.x(k + 1), nx);
    }
    for (int p = 0; p < w.N; ++p) {
      w.objective[static_cast<size_t>(p)]->derivatives(k, xk, uk, w.d);
      if (k < T) w.dynamics_curvature(z, p, k);
      const int uo = w.uoff[static_cast<size_t>(p)], mp = w.m[static_cast<size_t>(p)];
      // (lazy expressions: no temporaries; the regularisation is a second visit of the
      // diagonal, so pattern and values see the same entries)
      if (k < T) {
        // rows of player p's controls at k
        block(w.row_u(k) + uo, w.u(k), w.d.luu.middleRows(uo, mp) + w.Huu.middleRows(uo, mp));
        for (int i = 0; i < mp; ++i) emit(w.row_u(k) + uo + i, w.u(k) + uo + i, reg);
        if (k >= 1) block(w.row_u(k) + uo, w.x(k), w.d.lux.middleRows(uo, mp) + w.Hux.middleRows(uo, mp));
        block(w.row_u(k) + uo, w.mu_(p, k), w.B.middleCols(uo, mp).transpose());
      }
      if (k >= 1) {
        // rows of player p's states at k
        if (k < T) block(w.row_x(p, k), w.x(k), w.d.lxx + w.Hxx);
        else block(w.row_x(p, k), w.x(k), w.d.lxx);
        for (int i = 0; i < nx; ++i) emit(w.row_x(p, k) + i, w.x(k) + i, reg);
        if (k < T) {
          block(w.row_x(p, k), w.u(k), (w.d.lux + w.Hux).transpose());
          block(w.row_x(p, k), w.mu_(p, k), w.A.transpose());
        }
        minus_identity(w.row_x(p, k), w.mu_(p, k - 1), nx);
      }
    }
  }
}

}  // namespace

AlgamesSolver::AlgamesSolver(const Game& g, AlgamesOptions options)
    : game_(g), options_(options), w_(std::make_unique<Workspace>(g)) {
  options_.validate();
  g.validate();
  Workspace& w = *w_;
  w.N = g.num_agents();
  w.T = g.horizon;
  for (const auto& a : g.agents) w.joint.add_free_block(a.dynamics);
  w.joint.set_initial_state(g.joint_initial_state());
  const AgentLayout layout = detail::all_free_layout(g);
  add_shared_constraints(g, layout, -1, w.joint);
  w.nx = w.joint.state_dim();
  w.nu = w.joint.control_dim();
  w.stride = w.nu + w.nx + w.N * w.nx;
  w.n = w.T * w.stride;
  w.uoff = g.control_offsets();
  for (int p = 0; p < w.N; ++p) {
    auto ocp = std::make_unique<Ocp>(g.horizon, g.dt);
    for (const auto& a : g.agents) ocp->add_free_block(a.dynamics);
    ocp->set_initial_state(g.joint_initial_state());
    detail::add_agent_cost(g, layout, p, *ocp);
    add_shared_constraints(g, layout, p, *ocp);
    std::vector<Mat> lam, mu;
    for (const auto& c : ocp->constraints()) {
      lam.push_back(Mat::Zero(c->dim(), w.T + 1));
      mu.push_back(Mat::Constant(c->dim(), w.T + 1, options_.penalty_initial));
    }
    w.lambda.push_back(std::move(lam));
    w.mu.push_back(std::move(mu));
    w.m.push_back(g.agents[static_cast<size_t>(p)].dynamics->control_dim());
    w.player.push_back(std::move(ocp));
  }
  for (int p = 0; p < w.N; ++p)
    w.objective.push_back(std::make_unique<detail::AugmentedObjective>(
        *w.player[static_cast<size_t>(p)], w.lambda[static_cast<size_t>(p)],
        w.mu[static_cast<size_t>(p)], HessianMode::Exact));
  w.d.resize(w.nx, w.nu);
  w.A = Mat::Zero(w.nx, w.nx);
  w.B = Mat::Zero(w.nx, w.nu);
  w.Hxx = Mat::Zero(w.nx, w.nx);
  w.Hux = Mat::Zero(w.nu, w.nx);
  w.Huu = Mat::Zero(w.nu, w.nu);
  int largest = 1, max_dim = 1;
  for (const auto& a : g.agents)
    largest = std::max(largest, a.dynamics->state_dim() + a.dynamics->control_dim());
  for (const auto& c : w.joint.constraints()) max_dim = std::max(max_dim, c->dim());
  w.Hb = Mat::Zero(largest, largest);
  w.f = Vec::Zero(w.nx);
  w.x0 = g.joint_initial_state();
  w.zero_u = Vec::Zero(w.nu);
  w.scratch = Vec::Zero(max_dim);
  w.z = w.dz = w.z_trial = w.G = w.G_trial = Vec::Zero(w.n);
  w.X = Mat::Zero(w.nx, w.T + 1);
  // The sparsity pattern, once: every structural entry (zeros included), then each entry's
  // slot in the compressed values so that assembly writes in place.
  visit_jacobian(w, w.z, 0.0, [&](int r, int c, double) { w.pattern.emplace_back(r, c, 0.0); });
  w.J.resize(w.n, w.n);
  w.J.setFromTriplets(w.pattern.begin(), w.pattern.end());
  w.J.makeCompressed();
  w.slot.reserve(w.pattern.size());
  for (const auto& t : w.pattern) {
    const int* begin = w.J.innerIndexPtr() + w.J.outerIndexPtr()[t.col()];
    const int* end = w.J.innerIndexPtr() + w.J.outerIndexPtr()[t.col() + 1];
    const int* at = std::lower_bound(begin, end, t.row());
    w.slot.push_back(static_cast<int>(at - w.J.innerIndexPtr()));
  }
  w.lu.analyzePattern(w.J);
}

AlgamesSolver::~AlgamesSolver() = default;

void AlgamesSolver::residual(const Vec& z, Vec& G) {
  Workspace& w = *w_;
  G.setZero();
  for (int k = 0; k <= w.T; ++k) {
    const auto xk = w.state(z, k);
    const auto uk = w.control(z, k);
    if (k < w.T) {
      w.joint.step(k, xk, uk, w.f);
      G.segment(w.row_dyn(k), w.nx) = w.f - z.segment(w.x(k + 1), w.nx);
      w.joint.linearize(k, xk, uk, w.A, w.B);
    }
    for (int p = 0; p < w.N; ++p) {
      w.objective[static_cast<size_t>(p)]->derivatives(k, xk, uk, w.d);
      const int uo = w.uoff[static_cast<size_t>(p)], mp = w.m[static_cast<size_t>(p)];
      if (k < w.T) {
        const auto mk = z.segment(w.mu_(p, k), w.nx);
        G.segment(w.row_u(k) + uo, mp) = w.d.lu.segment(uo, mp);
        G.segment(w.row_u(k) + uo, mp).noalias() += w.B.middleCols(uo, mp).transpose() * mk;
        if (k >= 1) {
          G.segment(w.row_x(p, k), w.nx) += w.d.lx;
          G.segment(w.row_x(p, k), w.nx).noalias() += w.A.transpose() * mk;
        }
      } else {
        G.segment(w.row_x(p, k), w.nx) += w.d.lx;
      }
      if (k >= 1) G.segment(w.row_x(p, k), w.nx) -= z.segment(w.mu_(p, k - 1), w.nx);
    }
  }
}

void AlgamesSolver::assemble_jacobian(const Vec& z) {
  Workspace& w = *w_;
  double* values = w.J.valuePtr();
  std::fill(values, values + w.J.nonZeros(), 0.0);
  size_t t = 0;
  visit_jacobian(w, z, options_.regularization,
                 [&](int, int, double v) { values[w.slot[t++]] += v; });
}

double AlgamesSolver::violation(const Vec& z) {
  Workspace& w = *w_;
  w.X.col(0) = w.x0;
  for (int k = 1; k <= w.T; ++k) w.X.col(k) = z.segment(w.x(k), w.nx);
  w.traj.X = w.X;
  w.traj.U.resize(w.nu, w.T);
  for (int k = 0; k < w.T; ++k) w.traj.U.col(k) = z.segment(w.u(k), w.nu);
  return w.joint.max_violation(w.traj, w.scratch);
}

double AlgamesSolver::complementarity(const Vec& z) {
  Workspace& w = *w_;
  violation(z);  // fills w.traj from z
  double worst = 0.0;
  for (int p = 0; p < w.N; ++p) {
    const Ocp& ocp = *w.player[static_cast<size_t>(p)];
    const auto& cons = ocp.constraints();
    for (size_t i = 0; i < cons.size(); ++i) {
      if (cons[i]->kind() != ConstraintKind::Inequality) continue;
      auto c = w.scratch.head(cons[i]->dim());
      for (int k = 0; k <= w.T; ++k) {
        if (!cons[i]->active_at(k, w.T)) continue;
        cons[i]->evaluate(w.traj.X.col(k), k < w.T ? CVecRef(w.traj.U.col(k)) : CVecRef(w.zero_u), c);
        for (int r = 0; r < c.size(); ++r) {
          const double estimate = detail::updated_multiplier(
              ConstraintKind::Inequality, c(r), w.lambda[static_cast<size_t>(p)][i](r, k),
              w.mu[static_cast<size_t>(p)][i](r, k));
          worst = max_keep_nan(worst, std::min(estimate, std::max(0.0, -c(r))));
        }
      }
    }
  }
  return worst;
}

void AlgamesSolver::dual_ascent(const Vec& z) {
  Workspace& w = *w_;
  violation(z);  // fills w.traj from z
  for (int p = 0; p < w.N; ++p)
    detail::update_multipliers(*w.player[static_cast<size_t>(p)], w.traj, w.lambda[static_cast<size_t>(p)],
                               w.mu[static_cast<size_t>(p)], options_.penalty_scaling,
                               options_.penalty_max, w.scratch);
}

AlgamesResult AlgamesSolver::solve(Trajectory& joint) {
  const auto t0 = std::chrono::steady_clock::now();
  Workspace& w = *w_;
  AlgamesResult res;
  if (joint.U.rows() != w.nu || joint.U.cols() != w.T)
    throw std::invalid_argument("algames: initial controls must be " + std::to_string(w.nu) + " x " +
                                std::to_string(w.T));
  w.joint.rollout(joint.U, joint.X);
  w.z.setZero();
  for (int k = 0; k < w.T; ++k) {
    w.z.segment(w.u(k), w.nu) = joint.U.col(k);
    w.z.segment(w.x(k + 1), w.nx) = joint.X.col(k + 1);
  }
  for (int p = 0; p < w.N; ++p) {
    for (auto& l : w.lambda[static_cast<size_t>(p)]) l.setZero();
    for (auto& m : w.mu[static_cast<size_t>(p)]) m.setConstant(options_.penalty_initial);
  }
  // Split the residual into its stationarity and dynamics parts (inf-norms).
  auto measure = [&](const Vec& G, double& optimality, double& dynamics) {
    optimality = dynamics = 0.0;
    for (int k = 0; k < w.T; ++k) {
      dynamics = max_keep_nan(dynamics, G.segment(w.row_dyn(k), w.nx).cwiseAbs().maxCoeff());
      optimality = max_keep_nan(optimality, G.segment(w.row_u(k), w.nu).cwiseAbs().maxCoeff());
      optimality = max_keep_nan(optimality, G.segment(w.row_x(0, k + 1), w.N * w.nx).cwiseAbs().maxCoeff());
    }
  };
  SolveStatus status = SolveStatus::MaxIterations;
  bool inner_converged = false;
  for (int outer = 0; outer < options_.max_outer_iterations; ++outer) {
    res.outer_iterations = outer + 1;
    residual(w.z, w.G);
    inner_converged = false;
    for (int it = 0; it < options_.max_inner_iterations; ++it) {
      measure(w.G, res.optimality, res.dynamics_residual);
      if (!std::isfinite(res.optimality) || !std::isfinite(res.dynamics_residual)) {
        status = SolveStatus::NonFinite;
        break;
      }
      if (res.optimality <= options_.optimality_tolerance &&
          res.dynamics_residual <= options_.dynamics_tolerance) {
        inner_converged = true;
        break;
      }
      assemble_jacobian(w.z);
      w.lu.factorize(w.J);
      if (w.lu.info() != Eigen::Success) {
        status = SolveStatus::RegularizationLimit;
        break;
      }
      w.dz = w.lu.solve(-w.G);
      ++res.inner_iterations;
      const double g0 = w.G.norm();
      bool accepted = false;
      double alpha = 1.0;
      for (int ls = 0; ls < options_.max_line_search; ++ls, alpha *= 0.5) {
        w.z_trial = w.z + alpha * w.dz;
        residual(w.z_trial, w.G_trial);
        const double g1 = w.G_trial.norm();
        if (std::isfinite(g1) && g1 <= (1.0 - options_.sufficient_decrease * alpha) * g0) {
          w.z.swap(w.z_trial);
          w.G.swap(w.G_trial);
          accepted = true;
          break;
        }
      }
      if (!accepted) break;  // no decrease along the Newton direction: to the dual update
    }
    if (status == SolveStatus::NonFinite || status == SolveStatus::RegularizationLimit) break;
    res.max_violation = violation(w.z);
    // Converged when feasible and complementary: no player prices a constraint that is not
    // active (its multiplier estimate max(0, lambda + mu c) times the slack -c is ~0).
    if (inner_converged && res.max_violation <= options_.constraint_tolerance &&
        complementarity(w.z) <= options_.constraint_tolerance) {
      status = SolveStatus::Converged;
      break;
    }
    dual_ascent(w.z);
  }
  if (status == SolveStatus::MaxIterations && !inner_converged) status = SolveStatus::MaxIterations;
  for (int k = 0; k < w.T; ++k) joint.U.col(k) = w.z.segment(w.u(k), w.nu);
  w.joint.rollout(joint.U, joint.X);
  res.max_violation = w.joint.max_violation(joint, w.scratch);
  if (!joint.X.allFinite() || !joint.U.allFinite()) status = SolveStatus::NonFinite;
  else if (status == SolveStatus::Converged && res.max_violation > options_.constraint_tolerance)
    status = SolveStatus::ConstraintsNotSatisfied;
  res.status = status;
  res.solve_time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace gameplan
