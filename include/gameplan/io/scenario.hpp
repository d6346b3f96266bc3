#pragma once
// Scenario files (YAML) in: agents, dynamics, costs, coefficients, constraints, horizon, dt.
// Every error names the file, the line, the key and what was expected.
#include <stdexcept>
#include <string>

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
};

struct Scenario {
  std::string source;       // file name, for messages
  std::string description;  // free text from the file
  Game game;
  SolveSettings solve;
};

Scenario load_scenario(const std::string& path);
Scenario parse_scenario(const std::string& yaml_text, const std::string& source_name);

}  // namespace gameplan
