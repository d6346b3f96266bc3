#pragma once
// The solver choices that `solve` and `equilibria` share: their flags and the options they make.
#include <CLI/CLI.hpp>

#include <optional>
#include <string>

#include "gameplan/equilibrium.hpp"
#include "gameplan/io/scenario.hpp"

namespace gameplan::cli {

struct SolverArgs {
  bool no_decompose = false;
  int max_iterations = -1;
  int equilibria = 0;  // > 0: search that many starts, the lowest potential wins
  int fallback_starts = EquilibriumOptions{}.fallback_starts;
  double certificate_tolerance = 1e-6;
  double kkt_tolerance = CertificateOptions{}.stationarity_tolerance;
  std::optional<unsigned> seed;
  std::optional<double> perturbation;
  std::string solver;         // empty: the scenario's solve.solver
  std::string backend;        // empty: the scenario's solve.backend
  std::string initial_guess;  // empty: the scenario's solve.initial_guess
  std::string linear_solver;  // empty: the scenario's solve.linear_solver
};

/// Registers the flags of SolverArgs on a subcommand (`search`: also --equilibria and
/// --fallback-starts, which only a single solve has).
void add_solver_options(CLI::App& c, SolverArgs& a, bool search = true);

/// The scenario's solve: section, overridden by the flags given.
EquilibriumOptions options_from(const Scenario& sc, const SolverArgs& a, bool certify);

}  // namespace gameplan::cli
