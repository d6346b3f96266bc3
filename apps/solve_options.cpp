#include "solve_options.hpp"

namespace gameplan::cli {

void add_solver_options(CLI::App& c, SolverArgs& a, bool search) {
  c.add_flag("--no-decompose", a.no_decompose,
             "solve the whole game as one problem even when its agents split into groups that never meet");
  if (search) {
    c.add_option("--equilibria", a.equilibria,
                 "search this many further starts and return the certified equilibrium of lowest potential "
                 "(gameplan equilibria lists them all)")
        ->check(CLI::Range(1, 100000));
    c.add_option("--fallback-starts", a.fallback_starts,
                 "when the answer is not converged and certified, solve up to this many further starts of "
                 "the equilibrium search and return the first certified one (0: none)")
        ->capture_default_str()->check(CLI::Range(0, 100000));
  }
  c.add_option("--max-iterations", a.max_iterations, "outer iterations of the solver (1..1000)")
      ->check(CLI::Range(1, 1000));
  c.add_option("--certificate-tolerance", a.certificate_tolerance,
               "largest relative improvement that certifies")->capture_default_str()
      ->check(CLI::PositiveNumber);
  c.add_option("--kkt-tolerance", a.kkt_tolerance,
               "largest relative first-order (KKT) residual that certifies")->capture_default_str()
      ->check(CLI::PositiveNumber);
  c.add_option("--seed", a.seed, "seed of the tie-breaking perturbation");
  c.add_option("--perturbation", a.perturbation, "size of the tie-breaking perturbation")
      ->check(CLI::NonNegativeNumber);
  c.add_option("--solver", a.solver,
               "potential (WCPDGs), algames (the direct ALGAMES-style solver, any game), mcp (the "
               "PATH-style complementarity solver, any game) or auto (the potential when the game "
               "is a WCPDG, else algames); overrides the scenario's solve.solver")
      ->check(CLI::IsMember({"auto", "potential", "algames", "mcp"}));
  c.add_option("--backend", a.backend,
               "the potential's solver: altro (augmented-Lagrangian iLQR) or ipopt (IPOPT on a "
               "sparse transcription, exact Hessian); overrides the scenario's solve.backend")
      ->check(CLI::IsMember({"altro", "ipopt"}));
  c.add_option("--initial-guess", a.initial_guess,
               "the cold start: zero (zero controls), solo (every agent's optimum alone, the others "
               "ignored) or auto (solo for the agents in interaction groups of " + std::to_string(kSoloStartGroup) +
               " or more, zero for the others); overrides the scenario's solve.initial_guess")
      ->check(CLI::IsMember({"auto", "zero", "solo"}));
  c.add_option("--linear-solver", a.linear_solver,
               "the potential solver's Newton step: riccati (the dense recursion), sparse (one "
               "CHOLMOD LDL' of the whole-horizon KKT system) or auto (by their flop counts); "
               "overrides the scenario's solve.linear_solver")
      ->check(CLI::IsMember({"auto", "riccati", "sparse"}));
}

EquilibriumOptions options_from(const Scenario& sc, const SolverArgs& a, bool certify) {
  EquilibriumOptions o;
  if (sc.solve.max_iterations > 0) o.solver.max_outer_iterations = sc.solve.max_iterations;
  if (a.max_iterations > 0) o.solver.max_outer_iterations = a.max_iterations;
  if (sc.solve.constraint_tolerance > 0) o.solver.constraint_tolerance = sc.solve.constraint_tolerance;
  o.seed = a.seed.value_or(sc.solve.seed);
  o.perturbation = a.perturbation.value_or(sc.solve.perturbation);
  o.certify = certify;
  o.decompose = !a.no_decompose;
  o.search_starts = a.equilibria;
  o.fallback_starts = a.fallback_starts;
  const std::string method = a.solver.empty() ? sc.solve.solver : a.solver;
  o.method = method == "potential" ? EquilibriumMethod::Potential
             : method == "algames"  ? EquilibriumMethod::Algames
             : method == "mcp"      ? EquilibriumMethod::Mcp
                                    : EquilibriumMethod::Auto;
  o.backend = (a.backend.empty() ? sc.solve.backend : a.backend) == "ipopt" ? OcpBackend::Ipopt
                                                                             : OcpBackend::Altro;
  o.initial_guess = initial_guess_named(a.initial_guess.empty() ? sc.solve.initial_guess : a.initial_guess);
  if (sc.solve.constraint_tolerance > 0) o.ipopt.constraint_tolerance = sc.solve.constraint_tolerance;
  o.certificate.relative_tolerance = a.certificate_tolerance;
  o.certificate.stationarity_tolerance = a.kkt_tolerance;
  o.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
  o.solver.inner.linear_solver = linear_solver_named(a.linear_solver.empty() ? sc.solve.linear_solver : a.linear_solver);
  o.certificate.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
  o.certificate.solver.constraint_tolerance = o.solver.constraint_tolerance;
  o.certificate.solver.max_outer_iterations = o.solver.max_outer_iterations;
  return o;
}

}  // namespace gameplan::cli
