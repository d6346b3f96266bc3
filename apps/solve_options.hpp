#pragma once
// The solver choices that `solve` and `equilibria` share: their flags and the options they make.
#include <CLI/CLI.hpp>

#include "gameplan/io/solve_options.hpp"

namespace gameplan::cli {

// The flags set a SolveOverrides (gameplan/io/solve_options.hpp); --no-decompose is its
// negation.
struct SolverArgs {
  bool no_decompose = false;
  SolveOverrides o;
};

/// Registers the flags of SolverArgs on a subcommand (`search`: also --equilibria and
/// --fallback-starts, which only a single solve has).
void add_solver_options(CLI::App& c, SolverArgs& a, bool search = true);

/// The scenario's solve: section, overridden by the flags given.
EquilibriumOptions options_from(const Scenario& sc, const SolverArgs& a, bool certify);

}  // namespace gameplan::cli
