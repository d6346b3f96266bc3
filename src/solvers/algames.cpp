#include "gameplan/solvers/algames.hpp"

#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

#include "augmented_lagrangian.hpp"
#include "game_kkt.hpp"
#include "game_newton.hpp"

namespace gameplan {

AlgamesOptions AlgamesOptions::at_tolerance(double tol) {
  AlgamesOptions o;
  o.optimality_tolerance = o.dynamics_tolerance = o.constraint_tolerance = tol;
  o.max_outer_iterations = 20;
  o.max_inner_iterations = 50;
  o.penalty_max = 1e9;
  o.inner_tolerance_initial = 0.1;  // measured on 30 random crossings: 85 -> 52 ms, the same certified
  return o;
}

void AlgamesOptions::validate() const {
  auto bad = [](const std::string& w) { throw std::invalid_argument("algames options: " + w); };
  if (max_outer_iterations < 1 || max_inner_iterations < 1) bad("iteration limits must be >= 1");
  if (!(penalty_initial > 0) || !(penalty_scaling > 1) || !(penalty_max >= penalty_initial))
    bad("need penalty_initial > 0, penalty_scaling > 1, penalty_max >= penalty_initial");
  if (!(regularization >= 0)) bad("regularization must be >= 0");
  if (max_line_search < 1) bad("max_line_search must be >= 1");
  if (!(inner_tolerance_initial >= 0)) bad("inner_tolerance_initial must be >= 0");
  if (!(sufficient_decrease > 0 && sufficient_decrease < 1)) bad("sufficient_decrease must be in (0, 1)");
  if (!(optimality_tolerance > 0 && dynamics_tolerance > 0 && constraint_tolerance > 0))
    bad("tolerances must be > 0");
}

struct AlgamesSolver::Workspace {
  explicit Workspace(const Game& g) : kkt(g), newton(kkt) {}
  detail::GameKkt kkt;                        // the players' first-order conditions
  detail::GameNewton newton;                  // their Newton step
  std::vector<std::vector<Mat>> lambda, mu;   // each player's own copy of its constraints'
  std::vector<std::vector<Mat>> estimate;     // (multiplier_estimates())
  Vec z, dz, z_trial, G, G_trial;
  Trajectory traj;
};

AlgamesSolver::AlgamesSolver(const Game& g, AlgamesOptions options)
    : options_(options), w_(std::make_unique<Workspace>(g)) {
  options_.validate();
  Workspace& w = *w_;
  detail::GameKkt& q = w.kkt;
  // Each player's stage objective: its cost plus the augmented terms of its constraints.
  for (int p = 0; p < q.N; ++p) {
    std::vector<Mat> lam, mu;
    for (const auto& c : q.player[static_cast<size_t>(p)]->constraints()) {
      lam.push_back(Mat::Zero(c->dim(), q.T + 1));
      mu.push_back(Mat::Constant(c->dim(), q.T + 1, options_.penalty_initial));
    }
    w.estimate.push_back(lam);
    w.lambda.push_back(std::move(lam));
    w.mu.push_back(std::move(mu));
  }
  for (int p = 0; p < q.N; ++p)
    q.objective.push_back(std::make_unique<detail::AugmentedObjective>(
        *q.player[static_cast<size_t>(p)], w.lambda[static_cast<size_t>(p)],
        w.mu[static_cast<size_t>(p)], HessianMode::Exact));
  const int n = q.stage_unknowns();
  w.z = w.dz = w.z_trial = w.G = w.G_trial = Vec::Zero(n);
}

AlgamesSolver::~AlgamesSolver() = default;

void AlgamesSolver::residual(const Vec& z, Vec& G) { w_->kkt.residual(z, G); }

bool AlgamesSolver::newton_step(AlgamesResult& res, bool correct, bool& shifted) {
  Workspace& w = *w_;
  w.kkt.linearize(w.z, options_.regularization);
  w.newton.set_inertia_correction(correct);
  detail::GameNewtonStats stats;
  const bool ok = w.newton.step(w.G, w.dz, stats);
  shifted = stats.shifted_players > 0;
  res.shifted_steps += shifted;
  res.sparse_fallbacks += stats.sparse_fallback;
  return ok;
}

bool AlgamesSolver::line_search() {
  Workspace& w = *w_;
  const double g0 = w.G.norm();
  double alpha = 1.0;
  for (int ls = 0; ls < options_.max_line_search; ++ls, alpha *= 0.5) {
    w.z_trial = w.z + alpha * w.dz;
    residual(w.z_trial, w.G_trial);
    const double g1 = w.G_trial.norm();
    if (std::isfinite(g1) && g1 <= (1.0 - options_.sufficient_decrease * alpha) * g0) {
      w.z.swap(w.z_trial);
      w.G.swap(w.G_trial);
      return true;
    }
  }
  return false;
}

const std::vector<std::vector<Mat>>& AlgamesSolver::multiplier_estimates() {
  Workspace& w = *w_;
  w.kkt.to_trajectory(w.z, w.traj);
  for (size_t p = 0; p < w.kkt.player.size(); ++p)
    detail::multiplier_estimates(*w.kkt.player[p], w.traj, w.lambda[p], w.mu[p], w.estimate[p], w.kkt.scratch);
  return w.estimate;
}

double AlgamesSolver::violation(const Vec& z) {
  Workspace& w = *w_;
  w.kkt.to_trajectory(z, w.traj);
  return w.kkt.joint.max_violation(w.traj, w.kkt.scratch);
}

double AlgamesSolver::complementarity() {
  Workspace& w = *w_;
  const detail::GameKkt& q = w.kkt;
  double worst = 0.0;
  for (int p = 0; p < q.N; ++p) {
    const Ocp& ocp = *q.player[static_cast<size_t>(p)];
    const auto& cons = ocp.constraints();
    for (size_t i = 0; i < cons.size(); ++i) {
      if (cons[i]->kind() != ConstraintKind::Inequality) continue;
      auto c = w_->kkt.scratch.head(cons[i]->dim());
      for (int k = 0; k <= q.T; ++k) {
        if (!cons[i]->active_at(k, q.T)) continue;
        cons[i]->evaluate(w.traj.X.col(k), k < q.T ? CVecRef(w.traj.U.col(k)) : CVecRef(q.zero_u), c);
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

void AlgamesSolver::dual_ascent() {
  Workspace& w = *w_;
  detail::GameKkt& q = w.kkt;
  for (int p = 0; p < q.N; ++p)
    detail::update_multipliers(*q.player[static_cast<size_t>(p)], w.traj, w.lambda[static_cast<size_t>(p)],
                               w.mu[static_cast<size_t>(p)], options_.penalty_scaling,
                               options_.penalty_max, q.scratch);
}

AlgamesResult AlgamesSolver::solve(Trajectory& joint) {
  const auto t0 = std::chrono::steady_clock::now();
  Workspace& w = *w_;
  detail::GameKkt& q = w.kkt;
  AlgamesResult res;
  if (joint.U.rows() != q.nu || joint.U.cols() != q.T)
    throw std::invalid_argument("algames: initial controls must be " + std::to_string(q.nu) + " x " +
                                std::to_string(q.T));
  q.from_controls(joint.U, w.z);
  for (int p = 0; p < q.N; ++p) {
    for (auto& l : w.lambda[static_cast<size_t>(p)]) l.setZero();
    for (auto& m : w.mu[static_cast<size_t>(p)]) m.setConstant(options_.penalty_initial);
  }
  SolveStatus status = SolveStatus::MaxIterations;
  bool inner_converged = false;
  for (int outer = 0; outer < options_.max_outer_iterations; ++outer) {
    res.outer_iterations = outer + 1;
    residual(w.z, w.G);
    inner_converged = false;
    // Early outer iterations' multipliers are rough: their inner solves stop sooner.
    const double loose = options_.inner_tolerance_initial * std::pow(0.1, outer);
    const double optimality_target = std::max(options_.optimality_tolerance, loose);
    const double dynamics_target = std::max(options_.dynamics_tolerance, loose);
    for (int it = 0; it < options_.max_inner_iterations; ++it) {
      q.measure(w.G, res.optimality, res.dynamics_residual);
      if (!std::isfinite(res.optimality) || !std::isfinite(res.dynamics_residual)) {
        status = SolveStatus::NonFinite;
        break;
      }
      if (res.optimality <= optimality_target && res.dynamics_residual <= dynamics_target) {
        inner_converged = res.optimality <= options_.optimality_tolerance &&
                          res.dynamics_residual <= options_.dynamics_tolerance;
        break;
      }
      bool shifted = false;
      if (!newton_step(res, options_.inertia_correction, shifted)) {
        status = SolveStatus::RegularizationLimit;
        break;
      }
      ++res.inner_iterations;
      bool accepted = line_search();
      // A shifted step need not lower |G| (it is not the Newton step of G): then the plain one,
      // which does wherever the Jacobian is regular.
      if (!accepted && shifted && newton_step(res, false, shifted)) accepted = line_search();
      if (!accepted) break;  // no decrease along the Newton direction: to the dual update
    }
    if (status == SolveStatus::NonFinite || status == SolveStatus::RegularizationLimit) break;
    res.max_violation = violation(w.z);
    // Converged when feasible and complementary: no player prices a constraint that is not
    // active (its multiplier estimate max(0, lambda + mu c) times the slack -c is ~0).
    if (inner_converged && res.max_violation <= options_.constraint_tolerance &&
        complementarity() <= options_.constraint_tolerance) {
      status = SolveStatus::Converged;
      break;
    }
    dual_ascent();
  }
  for (int k = 0; k < q.T; ++k) joint.U.col(k) = w.z.segment(q.u(k), q.nu);
  q.joint.rollout(joint.U, joint.X);
  res.max_violation = q.joint.max_violation(joint, q.scratch);
  if (!joint.X.allFinite() || !joint.U.allFinite()) status = SolveStatus::NonFinite;
  else if (status == SolveStatus::Converged && res.max_violation > options_.constraint_tolerance)
    status = SolveStatus::ConstraintsNotSatisfied;
  res.status = status;
  res.solve_time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace gameplan
