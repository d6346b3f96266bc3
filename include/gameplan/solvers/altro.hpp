#pragma once
// Constrained trajectory optimisation in the manner of ALTRO (Howell, Jackson, Manchester 2019):
// an augmented Lagrangian around iLQR for inequality and equality constraints, with multiplier
// and penalty updates, followed by an active-set projection that polishes the solution onto the
// active constraints. Workspace is sized once in the constructor.
#include <functional>
#include <memory>
#include <vector>

#include "gameplan/solvers/ilqr.hpp"

namespace gameplan {

namespace detail {
class AugmentedObjective;
}

/// What the solve had done after an outer iteration (AltroOptions::on_outer_iteration).
struct AltroProgress {
  int outer_iterations = 0;
  int inner_iterations = 0;
  double max_violation = 0.0;  // of the hard constraints
  double stationarity = 0.0;   // the last inner solve's relative stationarity
};

struct AltroOptions {
  IlqrOptions inner;                       // the inner iLQR; its gradient tolerance is the final one
  int max_outer_iterations = 30;
  double constraint_tolerance = 1e-6;      // max violation for convergence
  /// The outer iterations go on while the violation is above this (or constraint_tolerance if
  /// smaller) and they, and the penalties, have not run out: the final projection then only
  /// moves the trajectory by round-off. A minimum-norm projection from 1e-6 is blind to the
  /// cost and can undo stationarity (measured on the intersection: the pedestrian's KKT
  /// residual 1.4e-9 -> 8e-4). A solve that cannot get below it still converges at
  /// constraint_tolerance.
  double outer_violation_target = 1e-8;
  double penalty_initial = 1.0;             // on the cost divided by its scale (cost_scale)
  double penalty_scaling = 10.0;
  double penalty_max = 1e9;
  /// Inner gradient tolerance of the first outer iteration (x 0.1 per outer iteration down to
  /// the final one). 1e-2 rather than 1e-3 since an inner solve that lands below the final
  /// tolerance ends the schedule (measured, inner iterations: crossing 15 -> 14, 100 random
  /// crossings 26.2 -> 24.8, intersection 197 -> 178, circle N = 8 73 -> 69, rod 59 -> 57).
  double inner_tolerance_initial = 1e-2;
  /// After an outer iteration whose inner solve converged, the next inner iLQR takes the exact
  /// Hessian of the augmented Lagrangian: the costs' exact Hessians, the constraints'
  /// curvature weighted by their multipliers and the dynamics' second derivatives (DDP). Far from the solution
  /// Gauss-Newton's convex model descends faster (exact from the start: 97 inner iterations on
  /// the crossing instead of 18; after an inner solve that ran out of iterations, one of the
  /// intersection's best responses took 7 s instead of 1.2 s); near it Newton's converges
  /// quadratically where Gauss-Newton's is linear (60 random crossings: 13.5 -> 7.1 inner
  /// iterations after the first outer one).
  bool newton_tail = true;
  /// Within an inner solve on Gauss-Newton's model: after this many consecutive full undamped
  /// steps that each cut the stationarity by less than half (linear convergence: the model's
  /// missing curvature sets the rate, not the line search) the solve goes on with Newton's
  /// model. 0: never. Measured, inner iterations (off / 10): the intersection from the solo
  /// start 160 / 152, 30 random intersections from their solo optima 269 / 244 on average,
  /// circle swap N = 16 from the solo start 95 / 79, N = 64 434 / 435; the crossing (nominal
  /// and 200 random starts), circle N = 8 and N = 32 and the rod unchanged. Sooner is not
  /// better everywhere: 5 gave the intersection 148 but N = 64 1071 (another equilibrium,
  /// 2 x the time); 2 and 3 cost the crossing 14 -> 48 / 34, switching while Gauss-Newton
  /// still descended.
  int newton_on_linear_rate = 10;
  bool projection = true;                  // active-set projection at the end
  int max_projection_iterations = 10;
  /// Violation the projection aims for; it runs only above it. At the outer target (1e-8) by
  /// default: below it the polish cost the crossing 10 % of its solve time (a sparse
  /// factorisation and a stationarity check) for a violation 100 times inside the tolerance.
  double projection_tolerance = 1e-8;
  double active_tolerance = 1e-4;          // an inequality with c > -this (or lambda > 0) is active
  /// Wall-clock budget checked after every outer iteration (0 = none): when it runs out the
  /// solve stops with status TimeLimit and returns its current (projected) trajectory.
  double time_budget_ms = 0.0;
  /// Called after every outer iteration, from the thread that solves (a progress display; the
  /// solver itself never prints). Empty: nothing is called. It must not throw.
  std::function<void(const AltroProgress&)> on_outer_iteration;
  void validate() const;
};

struct AltroResult {
  SolveStatus status = SolveStatus::MaxIterations;
  int outer_iterations = 0;
  int inner_iterations = 0;
  int projection_iterations = 0;
  bool projection_undone = false;          // the projection cost stationarity and was undone
  double cost = 0.0;                       // the problem's own cost (no penalty terms)
  double cost_scale = 1.0;                 // the cost was divided by this while solving
  double max_violation = 0.0;
  double gradient_norm = 0.0;              // relative stationarity of the last inner solve
  bool roundoff_limited = false;           // the last inner solve ended at the cost's round-off
  double max_penalty = 0.0;
  double solve_time_ms = 0.0;
  LinearSolveStats linear_solve;           // of the last inner solve
  StepStats steps;                         // of every inner solve
};

class AltroSolver {
 public:
  explicit AltroSolver(const Ocp& ocp, AltroOptions options = {});
  ~AltroSolver();
  /// Solves from traj.U; traj holds the result on return. With `warm_multipliers` the
  /// multipliers and penalties of the previous solve are the start instead of zero and the
  /// initial penalty: a receding-horizon warm start, after shift_multipliers().
  AltroResult solve(Trajectory& traj, bool warm_multipliers = false);
  /// Solves from traj.U with the given multipliers (per constraint term, dim x (T+1), in the
  /// problem's own cost units, as Stationarity::multipliers; inequalities' are clamped at 0) and
  /// the initial penalty: a start near a point whose multipliers are known.
  AltroResult solve(Trajectory& traj, const std::vector<Mat>& initial_multipliers);
  /// The second-order sufficient conditions at a KKT point `traj` with the given multipliers
  /// (as above): the exact Hessian of the augmented Lagrangian with penalty `penalty` (on the
  /// cost divided by its scale) on the equalities and the inequality rows with a positive
  /// multiplier, the dynamics' curvature included, is positive definite in the controls
  /// (IlqrSolver::positive_definite). On the directions that keep those rows at zero the
  /// penalty adds nothing, so the Lagrangian's Hessian is positive definite there, a superset
  /// of the critical cone: with the first-order conditions, traj is a strict local minimiser.
  /// A false answer proves nothing (the penalty may be too small, a direction may be flat).
  bool second_order_sufficient(const Trajectory& traj, const std::vector<Mat>& multipliers,
                               double penalty, double min_relative_pivot = 1e-10);
  /// Receding horizon: moves the multipliers and penalties one step earlier (the last repeats)
  /// and lowers the penalties by one raise (penalty_scaling), not below penalty_initial.
  void shift_multipliers();
  /// Fixes the cost's scale (> 0) instead of taking it from each solve's initial guess (0):
  /// a receding-horizon loop keeps the first step's, so that a guess resting at the goal (cost
  /// ~0) does not make round-off the unit of its tolerances.
  void set_cost_scale(double scale);
  /// Multipliers of constraint term t, dim x (T+1) (zero at steps where the term is inactive),
  /// for the cost divided by cost_scale(): multiply by it for the problem's own cost.
  const Mat& multipliers(size_t term) const { return lambda_.at(term); }
  double cost_scale() const { return cost_scale_; }
  const AltroOptions& options() const { return options_; }

 private:
  AltroResult run(Trajectory& traj, bool warm_multipliers, const std::vector<Mat>* seed);
  void check_multipliers(const std::vector<Mat>& multipliers) const;  // throws on a size mismatch
  /// lambda_ from the given multipliers (own cost units; inequalities clamped at 0), or zero.
  void set_multipliers(const std::vector<Mat>* seed);
  void scale_cost_at(const Trajectory& traj);  // cost_scale_ (fixed, or from traj's cost)
  /// Newton's model of the augmented Lagrangian (exact cost Hessians, constraint and dynamics
  /// curvature) or Gauss-Newton's (the inner options' own).
  void use_newton_model(bool newton);
  double violation(const Trajectory& t);
  void update_multipliers(const Trajectory& t, bool increase_penalty);
  int project(Trajectory& t);
  double max_penalty() const;

  const Ocp& ocp_;
  AltroOptions options_;
  IlqrSolver ilqr_;
  int nx_, nu_, T_, max_dim_;
  std::vector<Mat> lambda_, penalty_;     // per constraint term: dim x (T+1)
  std::unique_ptr<detail::AugmentedObjective> objective_;
  // scratch
  Vec c_;
  Mat cx_, cu_;
  // Projection workspace; its sparse factorisation is sized by the active set, so the
  // projection (a final polish, not part of the iterations) allocates.
  struct Projection;
  std::unique_ptr<Projection> projection_;
  Mat A_, B_;
  Trajectory scratch_;
  double cost_scale_ = 1.0;
  double fixed_cost_scale_ = 0.0;
};

}  // namespace gameplan
