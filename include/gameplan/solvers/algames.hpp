#pragma once
// A direct game solver in the manner of ALGAMES (Le Cleac'h, Schwager, Manchester 2020; the
// public Algames.jl). It works on the Game, every player's own cost, not on the potential, so
// it also solves games that are not WCPDGs.
//
// Unknowns: the joint states x_1..x_T, every player's controls, and for each player nu its own
// multiplier mu^nu_k on the joint dynamics at every step. The residual stacks every player's
// stationarity, grad_{x, u^nu} [J^nu + sum_k mu^nu_k' (f(x_k, u_k) - x_{k+1}) + AL^nu] = 0, and
// the dynamics. Shared constraints enter through augmented Lagrangian terms AL^nu, each player
// with its own copy of the constraints it is part of (its own multipliers). The copies of a
// shared row see the same constraint value and start alike, so they stay equal: the answers are
// the variational equilibria (one price per shared row), as the MCP's (test
// Algames.PlayersCopiesOfASharedRowStayEqual). Newton steps on the whole
// residual, each player's Hessian shifted until its own problem is locally convex (the game's
// inertia correction) and the step computed stage by stage (a coupled Riccati recursion; a
// sparse LU where a stage is singular), a backtracking line search on the residual norm, then
// dual ascent with clamped multipliers and penalty increases.
#include <memory>
#include <vector>

#include "gameplan/game/game.hpp"
#include "gameplan/solvers/status.hpp"

namespace gameplan {

struct AlgamesOptions {
  int max_outer_iterations = 7;
  int max_inner_iterations = 20;
  double penalty_initial = 1.0;
  double penalty_scaling = 10.0;
  double penalty_max = 1e7;
  double regularization = 1e-3;       // added to every player's primal Hessian
  /// Shift a player's Hessian where its own problem is not locally convex (game_newton.hpp).
  bool inertia_correction = true;
  int max_line_search = 25;           // halvings of the step
  double sufficient_decrease = 0.01;  // |G(z + a dz)| <= (1 - this a) |G(z)|
  double optimality_tolerance = 1e-3;  // max |stationarity rows|
  double dynamics_tolerance = 1e-3;    // max |f(x_k, u_k) - x_{k+1}|
  double constraint_tolerance = 1e-3;  // max violation
  /// Outer iteration j's inner solve stops at max(tolerance, this 0.1^j) (0: at the tolerance
  /// from the first).
  double inner_tolerance_initial = 0.0;
  /// Algames.jl's defaults (the values above): what the paper compared against.
  static AlgamesOptions published() { return {}; }
  /// The same method with every tolerance `tol` (and room to reach it), for a comparison at
  /// the potential solver's accuracy.
  static AlgamesOptions at_tolerance(double tol);
  void validate() const;
};

struct AlgamesResult {
  SolveStatus status = SolveStatus::MaxIterations;
  int outer_iterations = 0;
  int inner_iterations = 0;   // Newton steps
  int shifted_steps = 0;      // steps in which some player's Hessian was shifted
  int sparse_fallbacks = 0;   // steps whose stage recursion was singular (a sparse LU took them)
  double optimality = 0.0;    // max |stationarity rows| at the end (absolute, cost units)
  double dynamics_residual = 0.0;
  double max_violation = 0.0;  // of the returned trajectory (states rolled out from the controls)
  double solve_time_ms = 0.0;
};

class AlgamesSolver {
 public:
  explicit AlgamesSolver(const Game& game, AlgamesOptions options = {});
  ~AlgamesSolver();
  /// Solves from joint.U (the states start as its rollout, the multipliers at zero). On return
  /// joint.U holds the controls and joint.X their rollout (exactly dynamically feasible).
  AlgamesResult solve(Trajectory& joint);
  /// Each player's multiplier estimates max(0, lambda + mu c) at the last solve's answer:
  /// [p][i] for the i-th constraint term of player p's own problem, dim x (T + 1).
  const std::vector<std::vector<Mat>>& multiplier_estimates();

 private:
  struct Workspace;
  void residual(const Vec& z, Vec& G);
  /// w.dz from w.z and w.G, each player's Hessian shifted as needed when `correct` (`shifted`:
  /// it was); false when no step exists.
  bool newton_step(AlgamesResult& res, bool correct, bool& shifted);
  bool line_search();  // along w.dz on |G|; false when no step lowers it enough
  /// Max violation at z; also leaves z's trajectory in the workspace for the two below.
  double violation(const Vec& z);
  /// At the trajectory violation() last saw: max over inequality rows of min(multiplier
  /// estimate, slack), 0 at a complementary point; and the multiplier and penalty update.
  double complementarity();
  void dual_ascent();

  AlgamesOptions options_;
  std::unique_ptr<Workspace> w_;
};

}  // namespace gameplan
