#pragma once
// The whole pipeline in one call: analyse the game; for a WCPDG build the potential OCP and solve
// it (iLQR when unconstrained, the ALTRO-style solver otherwise), for any other game (or when
// asked) solve every player's conditions directly (ALGAMES-style or PATH-style); certify the
// answer.
#include <optional>
#include <string>

#include "gameplan/game/potential.hpp"
#include "gameplan/solvers/algames.hpp"
#include "gameplan/solvers/altro.hpp"
#include "gameplan/solvers/ipopt.hpp"
#include "gameplan/solvers/mcp.hpp"
#include "gameplan/verify/certificate.hpp"

namespace gameplan {

/// Which solver finds the equilibrium: the potential OCP (WCPDGs only: Theorem 1), a direct
/// solver on every player's own cost (any game: ALGAMES-style, or the PATH-style
/// complementarity solver), or auto: the potential when the game is a WCPDG, ALGAMES otherwise.
enum class EquilibriumMethod { Auto, Potential, Algames, Mcp };
std::string to_string(EquilibriumMethod m);

/// Which solver minimises the potential OCP: the ALTRO-style augmented-Lagrangian iLQR, or IPOPT
/// on a sparse transcription with exact derivatives.
enum class OcpBackend { Altro, Ipopt };
std::string to_string(OcpBackend b);

/// Where a cold solve starts: zero controls, or every agent's solo optimum (its own cost and
/// bounds, the others ignored; see solo_optimum). Both get the seeded tie-breaking perturbation.
/// Measured (inner iterations, the solo solves' included, zero -> solo): circle swap N = 8
/// 69 -> 19, N = 16 153 -> 79, N = 32 296 -> 177; intersection 178 -> 152 and a lower potential
/// (910 vs 1721); but the crossing 14 -> 28, the rod transport 57 -> 85, four crossings
/// 51 -> 101. Neither start is better everywhere.
enum class InitialGuess { Zero, Solo };
std::string to_string(InitialGuess g);
/// "solo" -> Solo, anything else -> Zero (callers pass names already checked: zero or solo).
InitialGuess initial_guess_named(const std::string& name);

struct EquilibriumOptions {
  EquilibriumMethod method = EquilibriumMethod::Auto;
  OcpBackend backend = OcpBackend::Altro;
  AltroOptions solver;        // the potential solver (ALTRO-style backend)
  IpoptOptions ipopt;         // the potential solver (IPOPT backend)
  AlgamesOptions algames;     // the direct solver (Algames.jl's published defaults)
  McpOptions mcp;             // the PATH-style solver (PATH's defaults)
  /// The crossing games are symmetric; a tiny seeded perturbation of the zero initial guess
  /// breaks the tie deterministically (0 disables it).
  double perturbation = 1e-3;
  unsigned seed = 1;
  /// A warm start: joint controls (nu x T) to start from instead of the perturbed zeros, e.g. a
  /// neighbouring problem's solution. Empty: cold start.
  Mat initial_controls;
  /// The cold start (ignored when initial_controls is given).
  InitialGuess initial_guess = InitialGuess::Zero;
  bool certify = true;
  CertificateOptions certificate;
  /// A local solver can stop on a saddle of the potential where an agent could still gain.
  /// When the certificate finds such a gain, the agent's best response lowers the potential too
  /// (it is a potential game), so the solve restarts from the candidate with that agent's best
  /// response in place, at most this many times.
  int max_restarts = 3;
  /// Agents that cannot come within range of each other's pair terms are solved as separate
  /// games (game/decompose.hpp), one potential solve per interaction group, and the answer is
  /// checked for contacts between groups (groups that met are merged and solved again). The
  /// ALTRO-style backend only; the certificate always judges the whole game.
  bool decompose = true;
  /// Added to every pair term's range when grouping (m): how far an agent may stray from its
  /// initial guess and its straight path to its goal before the check merges its group.
  double decomposition_margin = 1.0;
};

struct EquilibriumResult {
  PotentialAnalysis analysis;
  std::string solver;          // "ilqr", "altro", "ipopt", "algames" or "mcp"; empty when nothing was solved
  std::string method_reason;   // which method ran and why (auto says what it saw)
  SolveStatus status = SolveStatus::MaxIterations;
  int iterations = 0;          // outer iterations (iLQR: its iterations)
  int inner_iterations = 0;
  int restarts = 0;            // best-response restarts after a failed certificate
  double solve_time_ms = 0.0;  // the equilibrium solves alone (all restarts, no certificate)
  double potential_value = 0.0;  // NaN when the direct solver ran (it has no potential)
  double max_violation = 0.0;
  double min_distance = 0.0;
  std::vector<double> agent_costs;  // J^i of each agent
  /// Distance of each agent's final position from its goal position (NaN without either).
  std::vector<double> goal_distances;
  Trajectory trajectory;
  std::string initial_guess;   // how the solve was started
  /// The interaction groups solved apart (agent indices), one group when the game was solved
  /// whole; `group_merges` counts the contacts between groups that made the solver merge them.
  std::vector<std::vector<int>> groups;
  int group_merges = 0;
  /// The potential solver's linear algebra in its last inner solve (the largest group's when
  /// groups were solved apart): Riccati or sparse KKT, and the sparse factor's size and flops.
  LinearSolveStats linear_solve;
  std::optional<Certificate> certificate;
  /// Converged and (when asked) certified.
  bool ok() const;
};

/// Throws std::invalid_argument when the initial states already violate a shared constraint.
/// With method Potential and a game that is not a WCPDG nothing is solved (solver empty).
EquilibriumResult solve_equilibrium(const Game& game, const EquilibriumOptions& options = {});

/// Names the shared constraints that the initial states violate; empty when none.
std::string initial_state_violations(const Game& game);

}  // namespace gameplan
