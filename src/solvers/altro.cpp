#include "gameplan/solvers/altro.hpp"

#include <Eigen/Cholesky>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "augmented_lagrangian.hpp"

namespace gameplan {

void AltroOptions::validate() const {
  auto bad = [](const std::string& w) { throw std::invalid_argument("altro options: " + w); };
  inner.validate();
  if (max_outer_iterations < 1) bad("max_outer_iterations must be >= 1");
  if (!(time_budget_ms >= 0)) bad("time_budget_ms must be >= 0");
  if (!(constraint_tolerance > 0)) bad("constraint_tolerance must be > 0");
  if (!(outer_violation_target > 0)) bad("outer_violation_target must be > 0");
  if (!(penalty_initial > 0)) bad("penalty_initial must be > 0");
  if (!(penalty_scaling > 1)) bad("penalty_scaling must be > 1");
  if (!(penalty_max >= penalty_initial)) bad("penalty_max must be >= penalty_initial");
  if (!(inner_tolerance_initial >= inner.gradient_tolerance))
    bad("inner_tolerance_initial must be >= inner.gradient_tolerance");
  if (max_projection_iterations < 0) bad("max_projection_iterations must be >= 0");
  if (newton_on_linear_rate < 0) bad("newton_on_linear_rate must be >= 0");
  if (!(projection_tolerance > 0)) bad("projection_tolerance must be > 0");
  if (!(active_tolerance >= 0)) bad("active_tolerance must be >= 0");
}

struct AltroSolver::Projection {
  std::vector<FreeBlock> blocks;  // the blocks whose controls are variables
  std::vector<int> compact;       // full state index -> index among the free states, or -1
  int nf = 0;
  std::vector<Eigen::Triplet<double>> triplets;
  std::vector<std::pair<int, int>> pattern;  // of the last factorisation (reused when equal)
  std::vector<double> rhs;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
  bool analysed = false;
  Mat dU;
  Trajectory trial;
  Trajectory before;  // the trajectory before the projection (kept when the polish hurts)
};

AltroSolver::AltroSolver(const Ocp& ocp, AltroOptions options)
    : ocp_(ocp), options_(options), ilqr_(ocp, options.inner), nx_(ocp.state_dim()),
      nu_(ocp.control_dim()), T_(ocp.horizon()), max_dim_(1) {
  options_.validate();
  for (const auto& c : ocp.constraints()) {
    max_dim_ = std::max(max_dim_, c->dim());
    lambda_.push_back(Mat::Zero(c->dim(), T_ + 1));
    penalty_.push_back(Mat::Constant(c->dim(), T_ + 1, options_.penalty_initial));
  }
  objective_ =
      std::make_unique<detail::AugmentedObjective>(ocp, lambda_, penalty_, options_.inner.hessian);
  c_.resize(max_dim_);
  cx_.resize(max_dim_, nx_);
  cu_.resize(max_dim_, nu_);
  projection_ = std::make_unique<Projection>();
  // A fixed block's states do not move: the projection's variables are the free ones.
  projection_->blocks = ocp.free_blocks();
  projection_->compact.assign(static_cast<size_t>(nx_), -1);
  for (const auto& b : projection_->blocks) {
    for (int i = 0; i < b.n; ++i) projection_->compact[static_cast<size_t>(b.x + i)] = b.xc + i;
    projection_->nf += b.n;
  }
  projection_->dU = Mat::Zero(nu_, T_);
  projection_->trial.U = Mat::Zero(nu_, T_);
  projection_->trial.X = Mat::Zero(nx_, T_ + 1);
  scratch_.U = Mat::Zero(nu_, T_);
  scratch_.X = Mat::Zero(nx_, T_ + 1);
  A_ = Mat::Zero(nx_, nx_);
  B_ = Mat::Zero(nx_, nu_);
}

AltroSolver::~AltroSolver() = default;

double AltroSolver::violation(const Trajectory& t) { return ocp_.max_violation(t, c_); }

void AltroSolver::update_multipliers(const Trajectory& t, bool increase_penalty) {
  detail::update_multipliers(ocp_, t, lambda_, penalty_, increase_penalty ? options_.penalty_scaling : 1.0,
                             options_.penalty_max, c_, 1.0 / cost_scale_);
  objective_->multipliers_changed();
}

// Active-set projection: treat the equalities and the active inequalities as equalities and take
// minimum-norm Newton steps onto them and the linearised dynamics, in the stacked variables
// z = (du_0, dx_1, du_1, ..., dx_T) over the free blocks' states (a fixed block's states do
// not depend on the controls): dz = D' (D D')^{-1} r with D sparse and banded, so a step costs
// O(T). The controls take the step and the states follow by rollout, so the dynamics stay
// exact; a backtracking search on the violation accepts the step. The symbolic factorisation
// is reused while the active set (the pattern of D) stays the same.
int AltroSolver::project(Trajectory& t) {
  if (!options_.projection || !ocp_.has_constraints()) return 0;
  const auto& cons = ocp_.constraints();
  Projection& P = *projection_;
  const int nf = P.nf;
  const int stride = nu_ + nf;
  auto uvar = [&](int k) { return k * stride; };
  auto xvar = [&](int k) { return (k - 1) * stride + nu_; };  // k >= 1
  const int nz = T_ * stride;
  int it = 0;
  double v = violation(t);
  for (; it < options_.max_projection_iterations && v > options_.projection_tolerance; ++it) {
    P.triplets.clear();
    P.rhs.clear();
    int row = 0;
    // Structural entries are kept even when zero, so that the pattern depends only on the
    // active set.
    auto add = [&](int r, int c, double val) { P.triplets.emplace_back(r, c, val); };
    // Linearised dynamics per free block: dx_{k+1} - A_k dx_k - B_k du_k = 0 (dx_0 = 0).
    for (int k = 0; k < T_; ++k) {
      ocp_.linearize_blocks(k, t.X.col(k), t.U.col(k), A_, B_);
      for (const auto& b : P.blocks)
        for (int r = 0; r < b.n; ++r) {
          add(row + b.xc + r, xvar(k + 1) + b.xc + r, 1.0);
          for (int c = 0; c < b.n && k > 0; ++c) add(row + b.xc + r, xvar(k) + b.xc + c, -A_(b.x + r, b.x + c));
          for (int c = 0; c < b.m; ++c) add(row + b.xc + r, uvar(k) + b.u + c, -B_(b.x + r, b.u + c));
        }
      for (int r = 0; r < nf; ++r) P.rhs.push_back(0.0);
      row += nf;
    }
    // Active constraints: c + C_x dx_k + C_u du_k = 0 (the hard ones: a soft term is a cost).
    for (size_t i = 0; i < cons.size(); ++i) {
      if (ocp_.soft_price(i) > 0) continue;
      const int d = cons[i]->dim();
      auto c = c_.head(d);
      auto cx = cx_.topRows(d);
      auto cu = cu_.topRows(d);
      for (int k = 0; k <= T_; ++k) {
        if (!cons[i]->active_at(k, T_)) continue;
        const CVecRef u = k < T_ ? CVecRef(t.U.col(k)) : CVecRef(ocp_.no_control());
        cons[i]->evaluate(t.X.col(k), u, c);
        auto active = [&](int r) {
          return cons[i]->kind() == ConstraintKind::Equality || c(r) > -options_.active_tolerance ||
                 lambda_[i](r, k) > 0;
        };
        bool any = false;
        for (int r = 0; r < d; ++r) any = any || active(r);
        if (!any) continue;
        cons[i]->jacobian(t.X.col(k), u, cx, cu);
        for (int r = 0; r < d; ++r) {
          if (!active(r)) continue;
          const detail::TermSupport& sp = objective_->supports()[i];  // the Jacobian's structure
          for (int col : sp.states) {
            const int cc = P.compact[static_cast<size_t>(col)];
            if (cc >= 0 && k > 0) add(row, xvar(k) + cc, cx(r, col));
          }
          if (k < T_)
            for (int col : sp.controls) add(row, uvar(k) + col, cu(r, col));
          P.rhs.push_back(-c(r));
          ++row;
        }
      }
    }
    Eigen::SparseMatrix<double> D(row, nz);
    D.setFromTriplets(P.triplets.begin(), P.triplets.end());
    Eigen::SparseMatrix<double> DDt = D * D.transpose();
    // A tiny shift keeps redundant active rows (e.g. a bound met from both sides) solvable.
    for (int r = 0; r < row; ++r) DDt.coeffRef(r, r) += 1e-12;
    bool same = P.analysed && P.pattern.size() == P.triplets.size();
    for (size_t e = 0; same && e < P.triplets.size(); ++e)
      same = P.pattern[e].first == P.triplets[e].row() && P.pattern[e].second == P.triplets[e].col();
    if (!same) {
      P.pattern.clear();
      for (const auto& tr : P.triplets) P.pattern.emplace_back(tr.row(), tr.col());
      P.ldlt.analyzePattern(DDt);
      P.analysed = true;
    }
    P.ldlt.factorize(DDt);
    if (P.ldlt.info() != Eigen::Success) {
      P.analysed = false;
      break;
    }
    const Vec y = P.ldlt.solve(Eigen::Map<const Vec>(P.rhs.data(), row));
    const Vec dz = D.transpose() * y;
    for (int k = 0; k < T_; ++k) P.dU.col(k) = dz.segment(uvar(k), nu_);
    bool improved = false;
    for (double alpha = 1.0; alpha > 1e-3; alpha *= 0.5) {
      P.trial.U = t.U + alpha * P.dU;
      ocp_.rollout(P.trial.U, P.trial.X);
      const double vn = violation(P.trial);
      if (std::isfinite(vn) && vn < v) {
        t.U.swap(P.trial.U);
        t.X.swap(P.trial.X);
        v = vn;
        improved = true;
        break;
      }
    }
    if (!improved) break;
  }
  return it;
}

void AltroSolver::set_cost_scale(double scale) {
  if (!(scale >= 0) || !std::isfinite(scale)) throw std::invalid_argument("altro: the cost scale must be >= 0");
  fixed_cost_scale_ = scale;
}

void AltroSolver::shift_multipliers() {
  for (std::vector<Mat>* v : {&lambda_, &penalty_})
    for (Mat& M : *v)
      for (int k = 0; k + 1 < M.cols(); ++k) M.col(k) = M.col(k + 1);
  // The penalties one raise lower than where the last solve left them. Carried over unchanged
  // they only grew: each step starts violated where the world left the prediction, the
  // violation does not fall 4x in one outer iteration, the penalty rises 10x, and after a few
  // steps at 1e8 the inner solves stalled at line-search steps of 1e-6 until the budget (20
  // random rod scenes: 114-137 of 2400 steps flagged, against 8-11). Restarting them at
  // penalty_initial flagged 6-10, but the nominal scene's steps took 9 inner iterations instead
  // of 6 (median step +40-70 %); keeping only the equalities' ~650 flagged.
  for (Mat& p : penalty_) p = (p / options_.penalty_scaling).cwiseMax(options_.penalty_initial);
  objective_->multipliers_changed();
}

AltroResult AltroSolver::solve(Trajectory& traj, bool warm_multipliers) {
  return run(traj, warm_multipliers, nullptr);
}

void AltroSolver::check_multipliers(const std::vector<Mat>& multipliers) const {
  const auto& cons = ocp_.constraints();
  if (multipliers.size() != cons.size())
    throw std::invalid_argument("altro: " + std::to_string(multipliers.size()) +
                                " multiplier blocks for " + std::to_string(cons.size()) + " constraint terms");
  for (size_t t = 0; t < cons.size(); ++t)
    if (multipliers[t].rows() != cons[t]->dim() || multipliers[t].cols() != T_ + 1)
      throw std::invalid_argument("altro: the multipliers of '" + cons[t]->describe() + "' must be " +
                                  std::to_string(cons[t]->dim()) + " x " + std::to_string(T_ + 1));
}

void AltroSolver::set_multipliers(const std::vector<Mat>* seed) {
  for (size_t t = 0; t < lambda_.size(); ++t) {
    if (!seed) {
      lambda_[t].setZero();
      continue;
    }
    // Into the units of the scaled cost; a non-finite seed starts that entry from zero.
    const bool inequality = ocp_.constraints()[t]->kind() == ConstraintKind::Inequality;
    for (Eigen::Index k = 0; k < lambda_[t].size(); ++k) {
      const double l = (*seed)[t].data()[k] / cost_scale_;
      lambda_[t].data()[k] = !std::isfinite(l) ? 0.0 : inequality ? std::max(0.0, l) : l;
    }
  }
  objective_->multipliers_changed();
}

AltroResult AltroSolver::solve(Trajectory& traj, const std::vector<Mat>& initial_multipliers) {
  check_multipliers(initial_multipliers);
  return run(traj, false, &initial_multipliers);
}

AltroResult AltroSolver::run(Trajectory& traj, bool warm_multipliers, const std::vector<Mat>* seed) {
  const auto t0 = std::chrono::steady_clock::now();
  AltroResult res;
  if (traj.U.rows() != nu_ || traj.U.cols() != T_)
    throw std::invalid_argument("altro: initial controls must be " + std::to_string(nu_) + " x " +
                                std::to_string(T_));
  scale_cost_at(traj);
  if (!warm_multipliers) {
    for (auto& p : penalty_) p.setConstant(options_.penalty_initial);
    set_multipliers(seed);
  }
  IlqrOptions& inner = ilqr_.mutable_options();
  const double final_tol = options_.inner.gradient_tolerance;
  double tol = ocp_.has_constraints() ? options_.inner_tolerance_initial : final_tol;
  double v_prev = INFINITY, v_best = INFINITY;
  int no_progress = 0;
  bool converged_at_final = false, out_of_time = false;
  IlqrResult ir;
  double newton_reg = 0.0;  // where the last inner solve with Newton's model ended
  auto pass_on_budget = [&] {  // what is left of the budget to the inner solve, at least a little
    if (options_.time_budget_ms > 0)
      inner.time_budget_ms = std::max(1e-3, options_.time_budget_ms - std::chrono::duration<double, std::milli>(
                                                                           std::chrono::steady_clock::now() - t0).count());
  };
  // One inner solve on Newton's model or Gauss-Newton's. Newton's model after Newton's model
  // starts at the regularisation the previous one ended with: its indefinite curvature needed
  // it, and climbing to it again from zero costs a failed factorisation per level (crowd of
  // 128: 5 per round).
  auto inner_solve = [&](bool newton) {
    use_newton_model(newton);
    inner.linear_rate_exit = newton ? 0 : options_.newton_on_linear_rate;
    inner.regularization_initial = newton ? std::max(options_.inner.regularization_initial, newton_reg)
                                          : options_.inner.regularization_initial;
    pass_on_budget();
    ir = ilqr_.solve(*objective_, traj);
    if (newton) newton_reg = ir.regularization;
    res.inner_iterations += ir.iterations;
    res.linear_solve = ir.linear_solve;
    res.steps.add(ir.steps);
  };
  for (int outer = 0; outer < options_.max_outer_iterations; ++outer) {
    inner.gradient_tolerance = tol;
    // Newton's model near the solution (see AltroOptions::newton_tail): after an inner solve
    // that converged, not after one that ran out of iterations far from any stationary point.
    inner_solve(options_.newton_tail && outer >= 1 && ir.status == SolveStatus::Converged);
    // Gauss-Newton converging linearly with full steps: the rest of this inner solve takes
    // Newton's model (see AltroOptions::newton_on_linear_rate).
    if (ir.linear_rate) inner_solve(true);
    if (ir.status == SolveStatus::TimeLimit) out_of_time = true;
    res.outer_iterations = outer + 1;
    if (ir.status == SolveStatus::NonFinite) break;
    // The hard constraints' violation, and (the same units) how far the soft rows' multipliers
    // would still move: both must settle before the outer loop stops.
    const double v_hard = violation(traj);
    res.max_violation = v_hard;
    if (options_.on_outer_iteration)
      options_.on_outer_iteration({res.outer_iterations, res.inner_iterations, v_hard, ir.gradient_norm});
    if (out_of_time) break;
    const double v = ocp_.has_soft_constraints() ? std::max(v_hard, detail::soft_residual(ocp_, traj, lambda_, penalty_, c_,
                                                                          1.0 / cost_scale_))
                                 : v_hard;
    // Done at the final tolerance when the schedule has reached it, or when the inner solve
    // already got there (a Newton step lands far below a loose tolerance): the schedule then
    // only bought more outer iterations (crossing 6 -> 4, circle N = 8 6 -> 3).
    const bool inner_done = ir.status == SolveStatus::Converged &&
                            (tol <= final_tol || ir.gradient_norm <= final_tol);
    converged_at_final = inner_done;
    // Stop below the outer target, so that the final projection moves the trajectory by
    // round-off only (see AltroOptions::outer_violation_target). Feasible is not enough: an
    // inequality the augmented Lagrangian still prices (lambda + mu c > 0) while it is slack
    // (c < 0) is not a KKT point; more multiplier updates drive one of the two to zero.
    const double target = std::min(options_.outer_violation_target, options_.constraint_tolerance);
    no_progress = v < 0.9 * v_best ? 0 : no_progress + 1;
    v_best = std::min(v_best, v);
    const bool stuck_within_tolerance = no_progress >= 3 && v <= options_.constraint_tolerance;
    if ((v <= target || stuck_within_tolerance) && inner_done &&
        detail::complementarity_violation(ocp_, traj, lambda_, penalty_, c_) <= options_.constraint_tolerance) {
      // First-order multiplier estimate at the solution, lambda <- max(0, lambda + mu c), so
      // that multipliers() are those of the KKT conditions it satisfies.
      update_multipliers(traj, false);
      break;
    }
    if (!ocp_.has_constraints()) break;
    // An infeasible problem: the penalties are at their cap and the violation no longer falls.
    if (no_progress >= 3 && max_penalty() >= options_.penalty_max) break;
    // Raise the penalty only where the violation did not drop enough.
    update_multipliers(traj, v > target && v > 0.25 * v_prev);
    v_prev = v;
    tol = std::max(final_tol, tol * 0.1);
    if (options_.time_budget_ms > 0 &&
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() >
            options_.time_budget_ms) {
      out_of_time = true;
      break;
    }
  }
  inner.gradient_tolerance = final_tol;
  if (ir.status != SolveStatus::NonFinite) {
    // The projection is a minimum-norm step onto the active constraints, blind to the cost:
    // from a point already within the tolerance it can cost more stationarity than it gains in
    // feasibility (measured on the intersection: violation 9.3e-7 -> 6e-16, the pedestrian's
    // KKT residual 1.4e-9 -> 8e-4). Such a polish is undone.
    const double v_before = violation(traj);
    const bool feasible_before = v_before <= options_.constraint_tolerance && converged_at_final;
    if (feasible_before) projection_->before = traj;
    res.projection_iterations = project(traj);
    if (feasible_before && res.projection_iterations > 0) {
      const double s_before = ir.gradient_norm;
      const double s_after = ilqr_.stationarity(*objective_, traj);
      if (!(s_after <= 10.0 * std::max(s_before, final_tol))) {
        traj = projection_->before;
        res.projection_undone = true;
      }
    }
  }
  res.max_violation = violation(traj);
  res.cost = ocp_.total_cost(traj);
  res.cost_scale = cost_scale_;
  res.gradient_norm = ir.gradient_norm;
  res.roundoff_limited = ir.roundoff_limited;
  res.max_penalty = max_penalty();
  if (!traj.X.allFinite() || !traj.U.allFinite() || !std::isfinite(res.cost) ||
      !std::isfinite(res.max_violation))
    res.status = SolveStatus::NonFinite;
  else if (out_of_time) res.status = SolveStatus::TimeLimit;
  else if (res.max_violation > options_.constraint_tolerance) res.status = SolveStatus::ConstraintsNotSatisfied;
  else if (converged_at_final)
    res.status = SolveStatus::Converged;
  else res.status = ir.status == SolveStatus::Converged ? SolveStatus::MaxIterations : ir.status;
  res.solve_time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

bool AltroSolver::second_order_sufficient(const Trajectory& traj, const std::vector<Mat>& multipliers,
                                          double penalty, double min_relative_pivot) {
  if (traj.U.rows() != nu_ || traj.U.cols() != T_ || traj.X.rows() != nx_ || traj.X.cols() != T_ + 1)
    throw std::invalid_argument("altro: second_order_sufficient needs a trajectory of the problem's size");
  if (!(penalty > 0)) throw std::invalid_argument("altro: second_order_sufficient needs a penalty > 0");
  check_multipliers(multipliers);
  scale_cost_at(traj);
  set_multipliers(&multipliers);
  // Only the rows with a positive multiplier (and equalities) are priced: a weakly active
  // inequality (multiplier 0, c ~ 0, maybe +1e-9) allows moves into its interior, and a penalty
  // on it would hide negative curvature there. Its penalty is ~0 instead (the augmented term
  // needs mu > 0), which tests a larger subspace: stricter, never wrong.
  for (size_t t = 0; t < penalty_.size(); ++t) {
    const bool equality = ocp_.constraints()[t]->kind() == ConstraintKind::Equality;
    for (Eigen::Index k = 0; k < penalty_[t].size(); ++k)
      penalty_[t].data()[k] = equality || lambda_[t].data()[k] > 0 ? penalty : 1e-12 * penalty;
  }
  use_newton_model(true);  // (a solve sets its model again every outer iteration)
  return ilqr_.positive_definite(*objective_, traj, min_relative_pivot);
}

void AltroSolver::scale_cost_at(const Trajectory& traj) {
  // The cost is divided by its scale: penalties and tolerances then mean the same for a game
  // whatever the units of its costs (the same game times 1e-12 takes the same iterates).
  cost_scale_ = fixed_cost_scale_ > 0 ? fixed_cost_scale_ : gameplan::cost_scale(ocp_, traj, scratch_);
  objective_->set_cost_factor(1.0 / cost_scale_);
}

void AltroSolver::use_newton_model(bool newton) {
  objective_->set_constraint_curvature(newton);
  // The costs' indefinite curvature too (proximity costs): with their Gauss-Newton Hessians
  // the tail converged linearly on the circle swap (N = 16: 17 outer / 251 inner iterations,
  // exact: 6 / 167).
  objective_->set_cost_hessian(newton ? HessianMode::Exact : options_.inner.hessian);
  ilqr_.mutable_options().second_order_dynamics = newton || options_.inner.second_order_dynamics;
}

double AltroSolver::max_penalty() const {
  double m = 0.0;
  for (const auto& p : penalty_)
    if (p.size()) m = std::max(m, p.maxCoeff());
  return m;
}

}  // namespace gameplan
