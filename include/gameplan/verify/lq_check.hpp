#pragma once
// The paper's first result (Sec. Dyadic Linear Quadratic Interactions): for a potential LQ game,
// minimising the potential recovers the exact open-loop Nash equilibrium. Both are computed for
// many random initial conditions and compared.
#include "gameplan/game/potential.hpp"
#include "gameplan/solvers/ilqr.hpp"

namespace gameplan {

/// The paper's two-player LQ game (eq. lqgame), with the typos the issue notes corrected:
/// the potential's Q is rows 1-2 of Q^1 and rows 3-4 of Q^2, and R^22 = 2.
Game paper_lq_game(int horizon = 30);

struct LqCheckOptions {
  int samples = 200;
  double spread = 0.5;  // standard deviation of the initial-condition perturbation
  unsigned seed = 1;
  void validate() const;
};

struct LqCheckResult {
  PotentialAnalysis analysis;
  int samples = 0;
  int potential_not_converged = 0;  // iLQR runs that did not report convergence
  double max_state_difference = 0.0;
  double max_control_difference = 0.0;
  double max_nash_residual = 0.0;   // of the stacked KKT solve
  double mean_potential_solve_ms = 0.0;
  double mean_nash_solve_ms = 0.0;
  // Mean and standard deviation over the samples (for the figure).
  Mat potential_mean_X, potential_std_X, nash_mean_X, nash_std_X;
  Mat potential_mean_U, potential_std_U, nash_mean_U, nash_std_U;
};

/// Throws std::invalid_argument when the game is not linear-quadratic; returns with
/// analysis.is_potential == false (and nothing solved) when it is not a WCPDG.
LqCheckResult run_lq_check(const Game& game, const LqCheckOptions& options);

}  // namespace gameplan
