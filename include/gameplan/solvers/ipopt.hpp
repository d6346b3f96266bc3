#pragma once
// The same Ocp solved by IPOPT (interior point, Waechter & Biegler 2006) through a sparse direct
// transcription: the decision variables are every stage's controls and states, the dynamics are
// equality constraints, and IPOPT gets the exact Jacobians and the exact Hessian of the
// Lagrangian from the models' analytic derivatives (dynamics' costate contraction, costs' exact
// Hessians, constraints' curvature). IPOPT's headers stay out of this one.
#include <memory>
#include <string>

#include "gameplan/ocp/ocp.hpp"
#include "gameplan/solvers/status.hpp"

namespace gameplan {

struct IpoptOptions {
  /// IPOPT's tol (scaled NLP error). Tight by default: at 1e-8 a weakly active bound is left
  /// 1e-5 inside the boundary with a tiny multiplier and the agents' KKT residual stays ~1e-3
  /// (measured on the intersection); at 1e-12 every example certifies without a restart.
  double tolerance = 1e-12;
  /// Largest violation of the rolled-out plan for Converged; IPOPT itself is asked for 1 % of it.
  double constraint_tolerance = 1e-6;
  int max_iterations = 3000;
  double time_budget_ms = 0.0;         // wall clock, checked every iteration; 0 = none
  bool warm_start = true;              // start from the last solve's multipliers when there is one
  std::string linear_solver = "mumps"; // Debian's IPOPT is built with MUMPS
  int print_level = 0;
  void validate() const;
};

struct IpoptResult {
  SolveStatus status = SolveStatus::MaxIterations;
  std::string ipopt_status;   // IPOPT's own name for how it ended
  int iterations = 0;
  double cost = 0.0;
  double max_violation = 0.0;
  double solve_time_ms = 0.0;
  bool warm_started = false;  // the multipliers came from a previous solve
};

class IpoptSolver {
 public:
  /// The transcription's sparsity is fixed here, from the terms' declared supports, and so are
  /// the soft constraint terms (Ocp::set_soft: slack variables); their prices may change later.
  explicit IpoptSolver(const Ocp& ocp, IpoptOptions options = {});
  ~IpoptSolver();
  IpoptSolver(const IpoptSolver&) = delete;
  IpoptSolver& operator=(const IpoptSolver&) = delete;
  /// Solves from traj.U (the states are rolled out from the Ocp's initial state); traj holds
  /// IPOPT's last iterate on return, whatever the status.
  IpoptResult solve(Trajectory& traj);
  /// Receding horizon: moves the stored multipliers one stage earlier (the last stage repeats)
  /// so that the next warm start matches a shifted initial guess.
  void shift_multipliers();
  /// Forgets the stored multipliers: the next solve starts cold.
  void reset_multipliers();
  /// Fixes the cost's scale (> 0) instead of taking it from each solve's initial guess (0).
  void set_cost_scale(double scale);
  int num_variables() const;
  int num_constraints() const;
  int jacobian_nonzeros() const;
  int hessian_nonzeros() const;
  const IpoptOptions& options() const { return options_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  IpoptOptions options_;
  double fixed_cost_scale_ = 0.0;
};

}  // namespace gameplan
