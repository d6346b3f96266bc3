#include "solve_options.hpp"
#include "cli_common.hpp"

namespace gameplan::cli {

void add_solver_options(CLI::App& c, SolverArgs& a, bool search) {
  c.add_flag("--no-decompose", a.no_decompose,
             "solve the whole game as one problem even when its agents split into groups that never meet");
  if (search) {
    c.add_option("--equilibria", a.o.equilibria,
                 "search this many further starts and return the certified equilibrium of lowest potential "
                 "(gameplan equilibria lists them all)")
        ->check(CLI::Range(1, 100000));
    c.add_option("--fallback-starts", a.o.fallback_starts,
                 "when the answer is not converged and certified, solve up to this many further starts of "
                 "the equilibrium search and return the first certified one (0: none)")
        ->capture_default_str()->check(CLI::Range(0, 100000));
  }
  c.add_option("--max-iterations", a.o.max_iterations, "outer iterations of the solver (1..1000)")
      ->check(CLI::Range(1, 1000));
  c.add_option("--certificate-tolerance", a.o.certificate_tolerance,
               "largest relative improvement that certifies")->capture_default_str()
      ->check(CLI::PositiveNumber);
  c.add_option("--kkt-tolerance", a.o.kkt_tolerance,
               "largest relative first-order (KKT) residual that certifies")->capture_default_str()
      ->check(CLI::PositiveNumber);
  c.add_option("--seed", a.o.seed, "seed of the tie-breaking perturbation");
  c.add_option("--perturbation", a.o.perturbation, "size of the tie-breaking perturbation")
      ->check(non_negative("a number"));
  c.add_option("--solver", a.o.solver,
               "potential (WCPDGs), algames (the direct ALGAMES-style solver, any game), mcp (the "
               "PATH-style complementarity solver, any game) or auto (the potential when the game "
               "is a WCPDG, else algames); overrides the scenario's solve.solver")
      ->check(CLI::IsMember({"auto", "potential", "algames", "mcp"}));
  c.add_option("--backend", a.o.backend,
               "the potential's solver: altro (augmented-Lagrangian iLQR) or ipopt (IPOPT on a "
               "sparse transcription, exact Hessian); overrides the scenario's solve.backend")
      ->check(CLI::IsMember({"altro", "ipopt"}));
  c.add_option("--initial-guess", a.o.initial_guess,
               "the cold start: zero (zero controls), solo (every agent's optimum alone, the others "
               "ignored) or auto (solo for the agents in interaction groups of " + std::to_string(kSoloStartGroup) +
               " or more, zero for the others); overrides the scenario's solve.initial_guess")
      ->check(CLI::IsMember({"auto", "zero", "solo"}));
  c.add_option("--linear-solver", a.o.linear_solver,
               "the potential solver's Newton step: riccati (the dense recursion), sparse (one "
               "CHOLMOD Cholesky of the whole-horizon KKT system) or auto (by their flop counts); "
               "overrides the scenario's solve.linear_solver")
      ->check(CLI::IsMember({"auto", "riccati", "sparse"}));
}

EquilibriumOptions options_from(const Scenario& sc, const SolverArgs& a, bool certify) {
  SolveOverrides o = a.o;
  o.decompose = !a.no_decompose;
  return equilibrium_options(sc, o, certify);
}

}  // namespace gameplan::cli
