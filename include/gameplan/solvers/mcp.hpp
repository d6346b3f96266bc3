#pragma once
// A complementarity solver in the manner of PATH (Dirkse & Ferris; PATH itself is closed source
// with a size-limited licence: this is an open, in-tree PATH-style method, not PATH). All
// players' KKT conditions as one mixed complementarity problem: the players' stationarity with
// their own multipliers on the joint dynamics (as in ALGAMES), the dynamics, and for every row of
// every shared inequality constraint one multiplier that all players in it share,
//   0 <= lambda  _|_  -c(x, u) >= 0,
// (equalities: c = 0 with a free multiplier). One shared multiplier per row gives the
// variational (normalised) generalized Nash equilibrium: every player prices a shared constraint
// alike. Solved by a semismooth Newton method on the Fischer-Burmeister reformulation
// phi(a, b) = a + b - sqrt(a^2 + b^2), a non-monotone Armijo line search on 1/2 |F|^2, and a
// proximal perturbation when the step is singular or gives no descent. Each step eliminates the
// rows' multipliers at their stages and comes from the stage recursion with each player's
// curvature checked (mcp_stagewise.hpp); a smoothing (path-following) and an interior-point
// homotopy in tau -> 0 are the other methods. A crash start (McpOptions::crash) first brings the
// start near the answer.
#include <memory>
#include <string>

#include "gameplan/game/game.hpp"
#include "gameplan/solvers/status.hpp"

namespace gameplan {

enum class McpMethod {
  Auto,           // semismooth: of the methods below, the one that certified most random crossings
  Smoothing,      // smoothed Fischer-Burmeister, tau -> 0, each step stage by stage (mcp_stagewise.hpp)
  InteriorPoint,  // slacks, s lambda = tau -> 0, each step stage by stage (mcp_stagewise.hpp)
  Semismooth,     // plain Fischer-Burmeister (PATH-style), each step stage by stage
  Ipopt,          // the same conditions as an NLP for IPOPT (complementarity as a penalty,
                  // limited-memory Hessian; mcp_ipopt.hpp): how a CasADi/IPOPT user would pose them
};
std::string to_string(McpMethod m);

struct McpOptions {
  McpMethod method = McpMethod::Auto;
  double tolerance = 1e-6;        // |F|_inf at convergence (PATH's default convergence tolerance)
  int max_iterations = 500;       // Newton steps (PATH's major iteration limit)
  int nonmonotone_memory = 5;     // the line search compares with the largest of the last merits
  double armijo = 1e-4;
  int max_line_search = 30;
  /// Added to every player's primal Hessian in the semismooth methods' Newton matrix (the step
  /// only; the solution is that of the unperturbed conditions), as ALGAMES does with 1e-3.
  /// Measured on 20 random crossings (150 iterations): 1 converges 14, 1e-3 5 of 10, 0.1 3 of
  /// 10, 10 none. The homotopies use none.
  double regularization = 1.0;
  /// The local phase (semismooth method): where the natural residual is below local_residual,
  /// the step of the unregularised matrix is tried first, and kept only when it cuts the merit
  /// |F|^2 to local_decrease of its value (Newton's local quadratic rate, which the regularised
  /// step's linear one lacks); otherwise the regularised step is taken. 0 turns it off.
  /// Measured on 200 random crossings after the crash start (bench's starts, seed 1): a typical
  /// start 38 -> 5 iterations; mean 48 -> 29 ms; 196 -> 197 certified.
  double local_residual = 3e-2;
  double local_decrease = 0.25;
  double proximal_initial = 1e-8; // first perturbation of the Jacobian's diagonal when needed
  double proximal_max = 1e4;
  // The interior point's barrier: tau starts here, falls by this factor (or to tau^1.5), and
  // every step stops short of the boundary s, lambda = 0 by this fraction (IPOPT's 0.995).
  double barrier_initial = 1.0;
  /// Shift a player's Hessian where its own problem is not locally convex (game_newton.hpp).
  bool inertia_correction = true;
  /// A crash start before the Newton iterations: the ALGAMES-style solver to this tolerance
  /// (its shared constraints' multipliers equal for every player in a row), whose multiplier
  /// estimates seed the rows'. Measured on 200 random crossings: 197 certified, 111 ms mean,
  /// against 124 certified, 763 ms without it.
  bool crash = true;
  double crash_tolerance = 1e-2;
  double barrier_decrease = 0.2;
  double fraction_to_boundary = 0.995;
  void validate() const;
};

struct McpResult {
  SolveStatus status = SolveStatus::MaxIterations;
  int iterations = 0;
  int proximal_steps = 0;         // steps taken with a perturbed Jacobian
  int local_steps = 0;            // semismooth: unregularised steps kept (McpOptions::local_residual)
  int shifted_steps = 0;          // interior point: steps in which a player's Hessian was shifted
  int barrier_updates = 0;        // interior point: decreases of tau
  std::string method;             // to_string(McpMethod) of the method that ran
  bool crash = false;             // a crash start ran (its time is in solve_time_ms)
  SolveStatus crash_status = SolveStatus::MaxIterations;
  double residual = 0.0;          // |F|_inf at the end
  double max_violation = 0.0;     // of the returned trajectory (states rolled out from the controls)
  double solve_time_ms = 0.0;
};

class McpSolver {
 public:
  explicit McpSolver(const Game& game, McpOptions options = {});
  ~McpSolver();
  /// Solves from joint.U (states its rollout, every multiplier zero); on return joint.U holds
  /// the controls and joint.X their rollout.
  McpResult solve(Trajectory& joint);

 private:
  struct Impl;
  McpOptions options_;
  McpMethod method_;  // the one that runs (Auto resolved)
  std::unique_ptr<Impl> impl_;
};

}  // namespace gameplan
