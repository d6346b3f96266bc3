#pragma once
// Iterative LQR (Li & Todorov 2004) with Armijo line search and adaptive regularisation.
// The workspace is sized once in the constructor; iterations allocate nothing.
#include <memory>
#include <string>
#include <vector>

#include "gameplan/ocp/ocp.hpp"
#include "gameplan/solvers/status.hpp"


namespace gameplan {

namespace detail {
class SparseKkt;
}

/// How the Newton step of each iteration's linear-quadratic subproblem is computed: the Riccati
/// recursion (time first, dense in the free agents' joint state: O(nf^3) per stage), one sparse
/// Cholesky factorisation of the whole-horizon KKT system with its multipliers eliminated
/// (CHOLMOD with a fill-reducing ordering: cost grows with the pairs that interact, not with
/// N^3), or auto: the sparse one when the
/// problem has more than 128 controls and its symbolic factor's flop count, weighted by its
/// measured rate, beats the Riccati's.
enum class LinearSolver { Auto, Riccati, Sparse };
std::string to_string(LinearSolver s);
/// "riccati" -> Riccati, "sparse" -> Sparse, anything else -> Auto (names already checked).
LinearSolver linear_solver_named(const std::string& name);

/// What the last solve's linear algebra was and cost (the sparse factor's figures are zero when
/// the Riccati recursion ran).
struct LinearSolveStats {
  LinearSolver used = LinearSolver::Riccati;
  double riccati_flops = 0;     // estimated flops of one Riccati backward pass
  double matrix_nonzeros = 0;   // the factored matrix's upper triangle
  double factor_nonzeros = 0;   // of its Cholesky factor
  double factor_flops = 0;      // of one numeric factorisation
  long long analyses = 0;       // symbolic analyses (the pattern grew), over the solver's life
  long long factorizations = 0;  // numeric factorisations, over the solver's life
  long long refused = 0;         // of them, refused (not convex in the controls: more regularisation)
  std::string ordering;         // the fill-reducing ordering CHOLMOD chose
  std::string factorization;    // CHOLMOD's choice: supernodal or simplicial
};

/// How a solve's Newton steps went, summed over its inner solves: the step lengths the line
/// search accepted and the model's predicted decrease against the actual one. A solve whose
/// iterations grow (crowds) shows here whether its steps are cut or its model is poor.
struct StepStats {
  long long accepted = 0;         // steps taken
  long long full = 0;             // of them, alpha = 1
  long long short_steps = 0;      // of them, alpha < 0.1
  long long regularized = 0;      // of them, taken with a regularisation above 0
  long long refused = 0;          // line searches without an acceptable step (the regularisation rose)
  long long not_factored = 0;     // steps not computed: the model not convex (the regularisation rose)
  double sum_log2_alpha = 0.0;    // over the accepted steps
  /// log10(actual / predicted decrease) over the accepted steps where both were > 0.
  double sum_log10_ratio = 0.0;
  long long ratios = 0;
  void add(const StepStats& o);
  /// The geometric means (1 when there was nothing to average).
  double mean_alpha() const;
  double mean_ratio() const;
};

/// What iLQR minimises: sum_{k<T} l_k(x_k, u_k) + l_T(x_T) along the problem's dynamics.
class StageObjective {
 public:
  virtual ~StageObjective() = default;
  virtual double value(int k, const CVecRef& x, const CVecRef& u) const = 0;
  virtual void derivatives(int k, const CVecRef& x, const CVecRef& u, StageDerivatives& d) const = 0;
};

/// The problem's own cost as an objective, times a positive factor (solvers divide the cost by
/// its scale so that penalties and step sizes do not depend on the units of the cost).
class OcpCostObjective final : public StageObjective {
 public:
  OcpCostObjective(const Ocp& ocp, HessianMode mode, double factor = 1.0);
  double value(int k, const CVecRef& x, const CVecRef& u) const override;
  void derivatives(int k, const CVecRef& x, const CVecRef& u, StageDerivatives& d) const override;
  void set_factor(double f) { factor_ = f; }
  void set_mode(HessianMode m) { mode_ = m; }

 private:
  const Ocp& ocp_;
  HessianMode mode_;
  double factor_;
  bool dense_ = false;                // the costs' supports cover most entries (or are unknown)
  std::vector<int> states_, controls_;  // else the entries they write
};

/// A positive scale of the problem's cost, covariant with it (the cost times c has scale times
/// c): |J| at the guess, else at zero controls, else 1. Uses `scratch` (resized once).
double cost_scale(const Ocp& ocp, const Trajectory& guess, Trajectory& scratch);

struct IlqrOptions {
  int max_iterations = 500;
  /// Converged when the stationarity, max_k |dJ/du_k|_inf, is at most this fraction of the
  /// size of the terms that cancel in it, max_k max(|l_u(k)|_inf, |B_k' lambda_{k+1}|_inf).
  /// Relative, so the same game with its costs scaled by 1e-12 converges to the same point.
  double gradient_tolerance = 1e-7;
  /// The terms of that ratio are taken as at least this (on the cost divided by its scale).
  /// 0 by default; a receding-horizon loop, whose scale is its first step's cost, sets a floor
  /// so that at rest at the goal (every term ~1e-17) round-off is not divided by round-off.
  double gradient_floor = 0.0;
  double regularization_initial = 0.0;
  double regularization_min = 1e-8;
  double regularization_max = 1e10;
  double regularization_factor = 10.0;
  double armijo = 1e-4;
  double step_shrink = 0.5;
  int max_line_search = 20;
  // Gauss-Newton drops the indefinite curvature of distance penalties: on the three-unicycle
  // example it needs 17 iterations where the exact Hessian needs 68, to the same cost.
  HessianMode hessian = HessianMode::GaussNewton;
  /// Add the costate-weighted second derivatives of the dynamics (DDP instead of iLQR).
  bool second_order_dynamics = false;
  /// Wall-clock budget checked every iteration (0 = none); running out ends with TimeLimit.
  double time_budget_ms = 0.0;
  /// Ends the solve (status Stalled, IlqrResult::linear_rate) after this many consecutive full
  /// undamped steps that each cut the stationarity by less than half: the model's missing
  /// curvature, not the line search, limits the rate. 0: never.
  int linear_rate_exit = 0;
  /// A solve whose progress has reached the cost's round-off (steps whose decrease J cannot
  /// resolve no longer shrink the gradient) has converged when its stationarity is within this
  /// factor of gradient_tolerance, else it has stalled; IlqrResult::roundoff_limited says so.
  /// 100 as IPOPT's acceptable level (tol 1e-8, acceptable_tol 1e-6) and L-BFGS-B's test of the
  /// relative reduction against machine precision. Measured: crowds of 64 ended their last
  /// augmented-Lagrangian rounds there at relative stationarity 2e-7 to 1.3e-6 (J ~ 1, its
  /// predicted decrease ~1e-15), 3 of 10 then ran out of outer iterations as stalled.
  double roundoff_acceptable = 100.0;
  /// Riccati, sparse KKT or auto (see LinearSolver). The sparse step needs every block free
  /// (a best response, with the other agents replayed, always takes the Riccati recursion).
  /// With linear dynamics both give the same iterates up to round-off; with nonlinear dynamics
  /// the sparse step's line search is open-loop (u + alpha du) where the Riccati's is closed-loop,
  /// and its second-order dynamics term is weighted by the costates (Newton's method) where the
  /// Riccati's is weighted by the value gradient (DDP).
  LinearSolver linear_solver = LinearSolver::Auto;
  /// Throws std::invalid_argument naming the first bad option.
  void validate() const;
};

struct IlqrResult {
  SolveStatus status = SolveStatus::MaxIterations;
  int iterations = 0;
  double cost = 0.0;
  /// Relative stationarity at the returned trajectory (see gradient_tolerance): the absolute
  /// max_k |dJ/du_k|_inf divided by gradient_scale.
  double gradient_norm = 0.0;
  double gradient_scale = 0.0;
  double regularization = 0.0;
  double solve_time_ms = 0.0;
  bool linear_rate = false;  // ended by linear_rate_exit
  bool roundoff_limited = false;  // ended at the cost's round-off (see roundoff_acceptable)
  LinearSolveStats linear_solve;
  StepStats steps;
};

class IlqrSolver {
 public:
  explicit IlqrSolver(const Ocp& ocp, IlqrOptions options = {});
  ~IlqrSolver();
  /// Minimises the problem's cost starting from traj.U; traj.X is recomputed by rollout and
  /// traj holds the result on return.
  IlqrResult solve(Trajectory& traj);
  /// Same, for another objective over the same dynamics (used by the augmented Lagrangian).
  IlqrResult solve(const StageObjective& objective, Trajectory& traj);
  const IlqrOptions& options() const { return options_; }
  IlqrOptions& mutable_options() { return options_; }
  /// The relative stationarity (see gradient_tolerance) of `objective` at `traj` (its states
  /// consistent with its controls), without a step.
  double stationarity(const StageObjective& objective, const Trajectory& traj);
  /// Adjoint gradient dJ/du_k of the objective at the last linearisation (nu x T).
  const Mat& last_gradient() const { return grad_; }
  /// Whether the Hessian of `objective` in the controls (the states eliminated through the
  /// dynamics) is positive definite at `traj`: the backward pass's Quu_k are the pivots of a
  /// block factorisation of it, so it is iff every Quu_k factors without regularisation, here
  /// with every pivot above `min_relative_pivot` times the largest diagonal entry of its Quu_k.
  /// Exact only with the objective's exact Hessians and second_order_dynamics on.
  bool positive_definite(const StageObjective& objective, const Trajectory& traj,
                         double min_relative_pivot);

 private:
  double evaluate(const StageObjective& obj, const Mat& X, const Mat& U) const;
  void linearize_all(const StageObjective& obj, const Trajectory& t);
  /// Fills grad_ and returns the relative stationarity; `scale` gets the term size. At a
  /// solve's start it also sets the floor of the term size (scale_floor_).
  double adjoint_gradient(double& scale, bool at_start = false);
  /// false when a Quu_k is not positive definite, or has a pivot below min_relative_pivot x
  /// its largest diagonal entry.
  bool backward_pass(double reg, double& dV1, double& dV2, double min_relative_pivot = 0.0);
  /// The same step by the sparse KKT system (sparse_kkt.hpp); dV2 = -dV1 / 2 (exact solve).
  bool sparse_step(double reg, double& dV1, double& dV2);
  /// Whether this solve takes the sparse step (options and, for auto, the flop counts).
  bool choose_sparse();
  double riccati_flops() const;
  void forward_pass(double alpha, const Trajectory& t);

  /// Copies the free blocks' entries of a full-state vector or matrix into compact form.
  void gather_free(const Vec& full, Vec& compact) const;
  void gather_free(const Mat& full, Mat& compact) const;
  /// The free blocks' rows of lux' (nf x nu) from the full lux (nu x nx).
  void gather_free_transposed(const Mat& lux, Mat& compact_xu) const;

  const Ocp& ocp_;
  IlqrOptions options_;
  int nx_, nu_, T_;
  int nf_ = 0;            // states of the free blocks (the Riccati recursion's dimension)
  bool all_free_ = true;  // no fixed blocks: compact and full coordinates coincide
  std::vector<FreeBlock> blocks_;  // the free blocks only (xc: compact state offset)
  // workspace
  std::vector<Mat> A_, B_, K_;  // K_ holds the feedback gains transposed (nf x nu)
  // Many agents (more than kManyControls controls): the backward pass uses Eigen's blocked
  // factorisation and triangular solves, and the gains stay factored: K_ holds Wt = Qxu L^{-T}
  // and gain_factors_ the Cholesky factors L, and the forward pass applies K dx =
  // -L^{-T} (Wt' dx). That saves the solve K = -Wt L^{-1} (nf nu^2 / 2 per stage) for nu^2 / 2
  // per stage and trial. Measured (same iterates): circle swap N = 16 403 -> 372 ms, N = 32
  // 3.62 -> 3.03 s, N = 64 (solo start) 20.0 -> 17.0 s; with fewer controls the forward pass's
  // extra solve costs more than it saves (crossing 2.23 -> 2.32 ms, circle N = 8 39 -> 42 ms).
  static constexpr int kManyControls = 16;
  // Measured, random crowds (scripts/crowd_study.py), the sparse step against the Riccati:
  // N = 16 (32 controls) 16 vs 10 ms per iteration, N = 32 (64) 68 ms per factorisation vs
  // 46 ms per backward pass, and more iterations (per-agent feedback in the line search);
  // N = 64 (128 controls, from the solo start, no certificate) seeds 1 / 6 / 9: 7.8 / 17.5 /
  // 51 s against 6.2 / 4.7 / 28 s, although auto's flop test chose the sparse step there.
  static constexpr int kAutoSparseControls = 128;
  bool many_controls_ = false;
  std::vector<Mat> gain_factors_;
  std::vector<Vec> d_;
  std::vector<StageDerivatives> l_;
  Vec Vx_, Qx_, Qu_, lam_, lam_next_, dx_, w_;
  Mat Vxx_, Qxx_, Quu_, Qxu_, VxxA_, VxxB_;
  Mat X_new_, U_new_, grad_;
  Vec Btl_;
  Mat H_;                             // one block's dynamics Hessian contraction (DDP)
  const Trajectory* current_ = nullptr;  // the trajectory being linearised (backward pass)
  static constexpr double kStartScaleFloor = 1e-13;  // ~500 x machine epsilon
  double scale_floor_ = 0.0;  // kStartScaleFloor x the gradient terms at the solve's start
  // The sparse KKT step (all blocks free only): its factorisation, the step and the costates.
  std::unique_ptr<detail::SparseKkt> kkt_;
  bool sparse_ = false;  // this solve's steps are sparse KKT solves
  bool store_costates_ = false;
  Mat du_, dx_step_, costates_;
  // The trial rollouts' feedback with the sparse step: per agent, the gains of a Riccati
  // recursion over its own blocks only (m x n at the block's columns; zero where its own Quu
  // is not positive definite). They only correct the rollout's nonlinearity: with linear
  // dynamics the trial points are u + alpha du whatever the gains.
  void block_feedback(double reg, bool curvature);
  std::vector<Mat> feedback_;
  Mat fb_V_, fb_Qxx_, fb_Quu_, fb_Qux_, fb_VA_, fb_VB_;
  Trajectory scratch_;  // for the cost scale
  OcpCostObjective own_objective_;  // the problem's cost, for solve(traj); built once
};

}  // namespace gameplan
