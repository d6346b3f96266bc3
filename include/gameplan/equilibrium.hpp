#pragma once
// The whole pipeline in one call: analyse the game; for a WCPDG build the potential OCP and solve
// it (iLQR when unconstrained, the ALTRO-style solver otherwise), for any other game (or when
// asked) solve every player's conditions directly (ALGAMES-style or PATH-style); certify the
// answer.
#include <functional>
#include <limits>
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

/// Where a cold solve starts: zero controls, every agent's solo optimum (its own cost and
/// bounds, the others ignored; see solo_optimum), or auto: the solo optima of the agents in
/// interaction groups of kSoloStartGroup or more (the groups of zero controls and the straight
/// paths to the goals, whether or not the game is then solved group by group), zero controls for
/// the others (and for the direct solvers). All get the seeded tie-breaking perturbation.
/// Measured (inner iterations, the solo solves' included, zero -> solo): circle swap N = 8
/// 69 -> 19, N = 16 153 -> 79, N = 32 296 -> 177; random crowds N = 16 median 40 -> 35
/// (310 -> 91 ms), N = 32 from 343 inner iterations in the first augmented-Lagrangian round
/// to 15 (20 s -> 1.3 s), N = 64 no answer in 15 minutes -> 7.8 s; intersection 178 -> 152;
/// but the crossing 14 -> 28 (its solo paths meet head-on in the centre), the rod transport
/// 57 -> 85, four crossings 51 -> 101. A global line search is cut by the worst pair: from zero
/// controls in a crowd every step waits for the pair it fits least, while from the solo optima
/// most agents are already where they stay.
enum class InitialGuess { Auto, Zero, Solo };
/// Interaction groups of at least this many agents start from their solo optima (auto). Random
/// crowds of 5 and 6 were even (median ms, zero / solo: 15.2 / 12.9 and 13.2 / 15.5; 10 seeds),
/// of 8 the solo start ahead (21.1 / 17.4), and the 4-agent scenes faster from zero.
constexpr int kSoloStartGroup = 8;
std::string to_string(InitialGuess g);
/// "solo" -> Solo, "zero" -> Zero, anything else -> Auto (callers pass names already checked).
InitialGuess initial_guess_named(const std::string& name);

/// How far a solve has come (EquilibriumOptions::progress).
struct SolveProgress {
  enum class Phase { Start, Solve, Certificate, Search };
  Phase phase = Phase::Start;
  int restarts = 0;        // best-response restarts so far
  AltroProgress solver;    // Solve: the potential solver's last outer iteration (a group's, when solved apart)
  int judged = 0, agents = 0;  // Certificate: agents judged so far, of all
  int searched = 0, search_starts = 0;  // Search: further starts solved so far, of at most
};

struct EquilibriumOptions {
  EquilibriumMethod method = EquilibriumMethod::Auto;
  OcpBackend backend = OcpBackend::Altro;
  AltroOptions solver;        // the potential solver (ALTRO-style backend)
  IpoptOptions ipopt;         // the potential solver (IPOPT backend)
  /// The direct solver at the certificate's accuracy (AlgamesOptions::published() is Algames.jl's
  /// 1e-3, whose answers the certificate rejects: their violations are up to 1e-3).
  AlgamesOptions algames = AlgamesOptions::at_tolerance(1e-6);
  McpOptions mcp;             // the PATH-style solver (PATH's defaults)
  /// The crossing games are symmetric; a tiny seeded perturbation of the zero initial guess
  /// breaks the tie deterministically (0 disables it).
  double perturbation = 1e-3;
  unsigned seed = 1;
  /// A warm start: joint controls (nu x T) to start from instead of the perturbed zeros, e.g. a
  /// neighbouring problem's solution. Empty: cold start.
  Mat initial_controls;
  /// The cold start (ignored when initial_controls is given).
  InitialGuess initial_guess = InitialGuess::Auto;
  bool certify = true;
  CertificateOptions certificate;
  /// A local solver can stop on a saddle of the potential where an agent could still gain.
  /// When the certificate finds such a gain, the agent's best response lowers the potential too
  /// (it is a potential game), so the solve restarts from the candidate with that agent's best
  /// response in place, at most this many times.
  int max_restarts = 3;
  /// When the answer from the start (and its restarts) is not converged and certified, the
  /// equilibrium search (gameplan/search.hpp) goes on with its further starts, at most this
  /// many, and the first certified answer is the result: a stalled answer is never returned
  /// when another start succeeds. 0: no search.
  int fallback_starts = 8;
  /// > 0: search this many starts whatever the first answer, and return the certified
  /// equilibrium of lowest potential among all they found (and the first answer).
  int search_starts = 0;
  /// Agents that cannot come within range of each other's pair terms are solved as separate
  /// games (game/decompose.hpp), one potential solve per interaction group, and the answer is
  /// checked for contacts between groups (groups that met are merged and solved again). The
  /// ALTRO-style backend only; the certificate always judges the whole game.
  bool decompose = true;
  /// Added to every pair term's range when grouping (m): how far an agent may stray from its
  /// initial guess and its straight path to its goal before the check merges its group.
  double decomposition_margin = 1.0;
  /// Several processes solving together (MPI ranks under `mpirun gameplan solve`): each solves
  /// its share of the interaction groups, the solo optima and the certificate's agents, and every
  /// process ends with the whole answer, the one a single process gives (see ProcessGroup).
  /// Every process must call solve_equilibrium with the same game and options. Not owned; null:
  /// this process alone (its threads still run the independent parts side by side).
  const ProcessGroup* processes = nullptr;
  /// Called as the solve goes (the start, every outer iteration of the potential solver, every
  /// agent the certificate judged), one call at a time, from whichever thread got there: for a
  /// progress display. Empty: nothing is called. It must not throw.
  std::function<void(const SolveProgress&)> progress;
};

struct EquilibriumResult {
  PotentialAnalysis analysis;
  std::string solver;          // "ilqr", "altro", "ipopt", "algames" or "mcp"; empty when nothing was solved
  std::string method_reason;   // which method ran and why (auto says what it saw)
  SolveStatus status = SolveStatus::MaxIterations;
  int iterations = 0;          // outer iterations (iLQR: its iterations)
  int inner_iterations = 0;
  /// Of inner_iterations, those spent on the start (the agents' solo optima, each a one-agent
  /// problem): they grow with N by construction, the joint problem's are the rest.
  int start_inner_iterations = 0;
  int restarts = 0;            // best-response restarts after a failed certificate
  /// Starts of the equilibrium search solved after the first answer (fallback_starts, or
  /// search_starts), and how many distinct certified equilibria they found. Their solve times
  /// and inner iterations add to the result's (the answer's own outer iterations stay its own).
  int search_starts = 0, search_found = 0;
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
  StepStats steps;             // the potential solver's Newton steps (altro, ilqr)
  /// The potential solver's relative stationarity at the answer (its last inner solve; the
  /// largest over the groups solved), and whether that solve ended at the cost's round-off,
  /// converged within IlqrOptions::roundoff_acceptable x its tolerance (NaN / false otherwise).
  double stationarity = std::numeric_limits<double>::quiet_NaN();
  bool roundoff_limited = false;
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
