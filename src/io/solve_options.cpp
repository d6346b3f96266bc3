#include "gameplan/io/solve_options.hpp"

#include <initializer_list>
#include <stdexcept>

namespace gameplan {

namespace {

// The scenario's choice unless the caller made one; the caller's is checked here (the
// scenario's was checked by its parser).
std::string chosen(const std::string& given, const std::string& scenario, const char* what,
                   std::initializer_list<const char*> names) {
  if (given.empty()) return scenario;
  std::string list;
  for (const char* n : names) {
    if (given == n) return given;
    list += std::string(list.empty() ? "" : ", ") + n;
  }
  throw std::invalid_argument(std::string(what) + " must be one of " + list + ", not '" + given + "'");
}

}  // namespace

EquilibriumOptions equilibrium_options(const Scenario& sc, const SolveOverrides& a, bool certify) {
  if (a.max_iterations == 0 || a.max_iterations > 1000)
    throw std::invalid_argument("max_iterations must be in 1..1000");
  if (a.equilibria < 0) throw std::invalid_argument("equilibria must be >= 0");
  if (a.fallback_starts < 0) throw std::invalid_argument("fallback_starts must be >= 0");
  if (!(a.certificate_tolerance > 0)) throw std::invalid_argument("certificate_tolerance must be > 0");
  if (!(a.kkt_tolerance > 0)) throw std::invalid_argument("kkt_tolerance must be > 0");
  if (a.perturbation && !(*a.perturbation >= 0)) throw std::invalid_argument("perturbation must be >= 0");
  EquilibriumOptions o;
  if (sc.solve.max_iterations > 0) o.solver.max_outer_iterations = sc.solve.max_iterations;
  if (a.max_iterations > 0) o.solver.max_outer_iterations = a.max_iterations;
  if (sc.solve.constraint_tolerance > 0) o.solver.constraint_tolerance = sc.solve.constraint_tolerance;
  o.seed = a.seed.value_or(sc.solve.seed);
  o.perturbation = a.perturbation.value_or(sc.solve.perturbation);
  o.certify = certify;
  o.decompose = a.decompose;
  o.search_starts = a.equilibria;
  o.fallback_starts = a.fallback_starts;
  const std::string method = chosen(a.solver, sc.solve.solver, "solver", {"auto", "potential", "algames", "mcp"});
  o.method = method == "potential" ? EquilibriumMethod::Potential
             : method == "algames"  ? EquilibriumMethod::Algames
             : method == "mcp"      ? EquilibriumMethod::Mcp
                                    : EquilibriumMethod::Auto;
  o.backend = chosen(a.backend, sc.solve.backend, "backend", {"altro", "ipopt"}) == "ipopt" ? OcpBackend::Ipopt
                                                                                            : OcpBackend::Altro;
  o.initial_guess =
      initial_guess_named(chosen(a.initial_guess, sc.solve.initial_guess, "initial_guess", {"auto", "zero", "solo"}));
  if (sc.solve.constraint_tolerance > 0) o.ipopt.constraint_tolerance = sc.solve.constraint_tolerance;
  o.certificate = verification_options(sc, a.certificate_tolerance, a.kkt_tolerance);
  o.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
  o.solver.inner.linear_solver = linear_solver_named(
      chosen(a.linear_solver, sc.solve.linear_solver, "linear_solver", {"auto", "riccati", "sparse"}));
  o.certificate.solver.constraint_tolerance = o.solver.constraint_tolerance;
  o.certificate.solver.max_outer_iterations = o.solver.max_outer_iterations;
  return o;
}

CertificateOptions verification_options(const Scenario& sc, double relative_tolerance, double kkt_tolerance) {
  CertificateOptions co;
  co.relative_tolerance = relative_tolerance;
  co.stationarity_tolerance = kkt_tolerance;
  co.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
  if (sc.solve.constraint_tolerance > 0) co.solver.constraint_tolerance = sc.solve.constraint_tolerance;
  return co;
}

}  // namespace gameplan
