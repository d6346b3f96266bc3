#pragma once
// Scenario files (YAML) in: agents, dynamics, costs, coefficients, constraints, horizon, dt.
// Every error names the file, the line, the key and what was expected.
#include <stdexcept>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "gameplan/game/game.hpp"

namespace gameplan {

class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Settings for the equilibrium solve that a scenario may carry (all optional).
struct SolveSettings {
  int max_iterations = -1;            // outer iterations of the constrained solver; -1 = default
  double constraint_tolerance = -1;   // -1 = default
  unsigned seed = 1;                  // for the symmetry-breaking perturbation of the guess
  double perturbation = 1e-3;         // size of that perturbation (0 disables it)
  bool second_order_dynamics = false; // DDP steps (the dynamics' curvature) instead of iLQR
  std::string solver = "auto";        // potential, algames, mcp or auto (EquilibriumMethod)
  std::string backend = "altro";      // the potential's solver: altro or ipopt (OcpBackend)
  std::string initial_guess = "auto"; // the cold start: auto, zero or solo (InitialGuess)
  std::string linear_solver = "auto"; // the potential solver's Newton step: riccati, sparse or auto
};

/// A person of a receding-horizon run: moved by the world's social-force model.
struct MpcPersonSettings {
  int agent = 0;
  double preferred_speed = 1.2, max_speed = 1.5, relaxation_time = 0.5;
  double repulsion = 2.0, range = 0.3, body_radius = 0.3, robot_clearance = 0.9;
};

struct MpcGoalChangeSettings {
  int step = 0;
  int agent = 0;
  Vec goal;
};

/// `mpc.people: {replay: {...}, radius}`: recorded people instead of the file's own.
struct MpcReplaySettings {
  std::string file;           // as written
  std::string path;           // resolved against the scenario file's folder
  std::string format = "eth-ucy";
  int start_frame = -1;       // -1: the recording's first frame
  double radius = 0.3;        // a person's (m)
};

/// The scenario's `mpc:` section (gameplan mpc); every entry optional.
struct MpcSettings {
  int steps = 100;
  std::string backend = "altro";
  double time_budget_ms = 0.0;
  /// The IPOPT backend's per-solve budget (< 0: time_budget_ms): its solves cost more (a MUMPS
  /// analysis and factorisation per iteration of a 100-variable problem), so a budget that
  /// fits the ALTRO-style solver's steps cuts most of IPOPT's.
  double ipopt_time_budget_ms = -1.0;
  double goal_tolerance = 0.1;
  double clearance_margin = 0.0;        // m the planner adds to every collision constraint
  std::vector<double> reference_speed;  // per agent (0 = the goal itself)
  std::vector<MpcPersonSettings> people;
  std::vector<MpcGoalChangeSettings> goal_changes;
  std::optional<MpcReplaySettings> replay;
  double robot_radius = 0.3;            // m
  std::string prediction;               // constant_velocity, game, social_force; empty: the default
  double prediction_radius = 6.0;       // m
  std::string model;                    // a pedestrian model file (resolved), for prediction: game
  double people_share = 0.0;            // prediction: game, the people's share of the clearances
};

/// The scenario's `fit:` section (gameplan fit): what to estimate from observations, each
/// parameter named by its path in the file (gameplan/io/parameters.hpp).
struct FitSettings {
  std::vector<std::string> parameters;
  /// [lower, upper] per path; NaN: no bound on that side.
  std::vector<std::pair<std::string, std::pair<double, double>>> bounds;
  /// Groups of paths that share one value (the first path names it); each path of a group may
  /// also be in `parameters`, or not.
  std::vector<std::vector<std::string>> shared;
  double noise = 0.0;  // m; 0: estimated from the residual
};

struct Scenario {
  std::string source;       // file name, for messages
  std::string description;  // free text from the file
  Game game;
  SolveSettings solve;
  MpcSettings mpc;
  FitSettings fit;
};

Scenario load_scenario(const std::string& path);
Scenario parse_scenario(const std::string& yaml_text, const std::string& source_name);

/// What in a valid scenario will likely not mean what its author meant, one sentence each naming
/// the entries: cost weights spanning more than 1e12 (the small ones below the round-off of
/// the large), a lane that turns back on itself, a weighted goal entry outside the agent's
/// state bounds. The commands print them before any solve.
std::vector<std::string> scenario_warnings(const Scenario& scenario);

}  // namespace gameplan
