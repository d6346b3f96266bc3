#pragma once
// A scenario's solve: section turned into the solver's options, with what a caller overrides:
// the command line's flags, or a Python call's keyword arguments.
#include <optional>
#include <string>

#include "gameplan/equilibrium.hpp"
#include "gameplan/io/scenario.hpp"

namespace gameplan {

/// What a caller may set over the scenario's solve: section. Empty strings and unset optionals
/// keep the scenario's choice; names are checked (std::invalid_argument names the bad one).
struct SolveOverrides {
  bool decompose = true;
  int max_iterations = -1;    // > 0 overrides solve.max_iterations
  int equilibria = 0;         // > 0: search that many starts, the lowest potential wins
  int fallback_starts = EquilibriumOptions{}.fallback_starts;
  double certificate_tolerance = CertificateOptions{}.relative_tolerance;
  double kkt_tolerance = CertificateOptions{}.stationarity_tolerance;
  std::optional<unsigned> seed;
  std::optional<double> perturbation;
  std::string solver;         // auto, potential, algames or mcp
  std::string backend;        // altro or ipopt
  std::string initial_guess;  // auto, zero or solo
  std::string linear_solver;  // auto, riccati or sparse
};

/// The scenario's solve: section, overridden by `o`.
EquilibriumOptions equilibrium_options(const Scenario& scenario, const SolveOverrides& o, bool certify);

/// The certificate's options for checking a trajectory of the scenario (its constraint
/// tolerance and dynamics model), with the two tolerances that decide.
CertificateOptions verification_options(const Scenario& scenario, double relative_tolerance,
                                        double kkt_tolerance);

}  // namespace gameplan
