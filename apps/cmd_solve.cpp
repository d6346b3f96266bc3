// gameplan solve / gameplan verify: the equilibrium of a scenario, and its Nash certificate.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <sstream>

#include "cli_common.hpp"
#include "mpi_session.hpp"
#include "solve_options.hpp"
#include "gameplan/equilibrium.hpp"
#include "gameplan/fit/sensitivity.hpp"
#include "gameplan/io/parameters.hpp"
#include "gameplan/io/result.hpp"
#include "gameplan/verify/verify.hpp"

namespace gameplan::cli {

namespace {

struct SolveArgs {
  std::string scenario, out, csv, plot;
  std::vector<std::string> sensitivity;  // parameter paths
  bool json = false, no_certify = false;
  double goal_tolerance = 0.1;
  SolverArgs solver;
};

nlohmann::json certificate_summary(const Certificate& c) {
  return nlohmann::json::parse(certificate_json(c));
}

std::string certificate_line(const Certificate& c, double tol) {
  if (c.certified) {
    const auto strict = std::count_if(c.agents.begin(), c.agents.end(),
                                      [](const AgentCertificate& a) { return a.second_order_sufficient; });
    return fmt::format("CERTIFIED local equilibrium: no agent gains more than {:.0e} alone from "
                       "the starts tried (max relative gain {:.1e}, max relative KKT residual "
                       "{:.1e}; a strict local minimum for {} of {} agents by the second-order "
                       "test; took {:.0f} ms)",
                       tol, c.max_relative_improvement, c.max_stationarity, strict, c.agents.size(), c.time_ms);
  }
  return fmt::format("NOT CERTIFIED: {} (max relative gain {:.1e}, max relative KKT residual {:.1e})",
                     c.reason, c.max_relative_improvement, c.max_stationarity);
}

void print_certificate_table(const Certificate& c) {
  fmt::print("  {:<14}{:>14}{:>14}{:>12}{:>12}{:>11}{:>10}\n", "agent", "J^i", "best response",
             "rel. gain", "rel. KKT", "2nd order", "feasible");
  for (const auto& a : c.agents)
    fmt::print("  {:<14}{:>14.6g}{:>14.6g}{:>12.1e}{:>12.1e}{:>11}{:>7}/{}\n", a.agent, a.cost,
               a.best_response_cost, a.relative_improvement, a.stationarity,
               a.second_order_sufficient ? "holds" : "-", a.feasible_starts, a.starts);
}

/// The equilibrium's derivatives with respect to the parameters asked for, as JSON; an
/// "sensitivity_error" instead when there are none to give (a solve that did not converge, a game that is
/// not a WCPDG, a degenerate KKT point).
nlohmann::json sensitivities_of(const ScenarioDocument& doc, const std::vector<std::string>& paths,
                                const Game& g, const EquilibriumResult& r) {
  if (r.status != SolveStatus::Converged)
    return {{"sensitivities", nullptr}, {"sensitivity_error", "not computed: the solve did not converge (" + to_string(r.status) + ")"}};
  if (!r.analysis.is_potential)
    return {{"sensitivities", nullptr},
            {"sensitivity_error", "not computed: sensitivities are taken on the potential's KKT conditions, and "
                                  "the game is not a WCPDG"}};
  try {
    const EquilibriumSensitivity s(parameterized_game(doc, paths), r.trajectory);
    return nlohmann::json::parse(sensitivity_json(g, s));
  } catch (const std::invalid_argument& e) {
    return {{"sensitivities", nullptr}, {"sensitivity_error", std::string("not computed: ") + e.what()}};
  }
}

void print_sensitivities(const nlohmann::json& s) {
  if (s.contains("sensitivity_error")) {
    fmt::print("  {:<20}{}\n", "sensitivities", s["sensitivity_error"].get<std::string>());
    return;
  }
  const auto& st = s["sensitivity_stats"];
  fmt::print("  {:<20}d trajectory / d parameter by the implicit function theorem ({} unknowns, {} active "
             "rows, KKT residual {:.1e}, {:.1f} ms); largest |d state| per parameter:\n", "sensitivities",
             st["unknowns"].get<int>(), st["active_rows"].get<int>(), st["kkt_residual"].get<double>(),
             st["build_ms"].get<double>() + st["factor_ms"].get<double>());
  for (const auto& [path, agents] : s["sensitivities"].items()) {
    double largest = 0.0;
    std::string who;
    for (const auto& [name, d] : agents.items())
      for (const auto& row : d["states"])
        for (const auto& v : row)
          if (std::abs(v.get<double>()) > largest) largest = std::abs(v.get<double>()), who = name;
    fmt::print("    {:<40}{:.4g} ({})\n", path, largest, who);
  }
  if (!s["weakly_active"].empty())
    fmt::print("  {:<20}{} weakly active row(s) (slack and multiplier both ~0): the derivative is one-sided "
               "there (--json lists them)\n", "", s["weakly_active"].size());
}

int run_solve(const SolveArgs& a) {
  if (!a.out.empty()) check_output_path(a.out, "--out");
  if (!a.csv.empty()) check_output_path(a.csv, "--csv");
  if (!a.plot.empty()) check_output_path(a.plot, "--plot", kFigureExtensions);
  const Scenario sc = load_scenario_warned(a.scenario);
  const Game& g = sc.game;
  std::optional<ScenarioDocument> doc;  // the parameters' paths, checked before the solve
  if (!a.sensitivity.empty()) {
    doc.emplace(ScenarioDocument::load(a.scenario));
    for (const auto& path : a.sensitivity) (void)doc->locate(path);
  }
  EquilibriumOptions opt = options_from(sc, a.solver, !a.no_certify);
  // Under mpirun every rank runs the solve and solves its share of the independent parts
  // (interaction groups, solo optima, the certificate's agents); rank 0 writes and reports.
  const MpiSession mpi;
  if (mpi.active()) opt.processes = &mpi;
  std::optional<ProgressLine> progress;  // a many-agent solve takes minutes: say how far it is
  if (mpi.rank() == 0) {
    progress.emplace();
    opt.progress = [&progress, agents = g.num_agents()](const SolveProgress& p) {
      const std::string restarts = p.restarts ? fmt::format(", restart {}", p.restarts) : "";
      if (p.phase == SolveProgress::Phase::Start)
        progress->show(fmt::format("starting ({} agents)", agents));
      else if (p.phase == SolveProgress::Phase::Solve)
        progress->show(fmt::format("solving: outer iteration {} ({} inner so far), violation {:.1e}, stationarity {:.1e}{}",
                                   p.solver.outer_iterations, p.solver.inner_iterations, p.solver.max_violation,
                                   p.solver.stationarity, restarts));
      else if (p.phase == SolveProgress::Phase::Certificate)
        progress->show(fmt::format("certificate: {} of {} agents judged{}", p.judged, p.agents, restarts));
      else
        progress->show(fmt::format("searching further starts: {} of at most {} solved", p.searched, p.search_starts));
    };
  }
  const EquilibriumResult r = solve_equilibrium(g, opt);
  progress.reset();
  if (mpi.rank() != 0) return r.ok() ? kOk : kResultFailed;
  if (r.solver.empty()) {
    if (a.json) {
      nlohmann::json j = nlohmann::json::parse(solve_summary_json(sc, r));
      j["command"] = "solve";
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      fmt::print("gameplan solve: {} ({})\n  {:<20}{}\n\n{}\n\nNothing was solved and no result "
                 "was written: minimising a potential would not give an equilibrium of this game "
                 "(--solver algames or auto solves it directly).\n",
                 g.name, a.scenario, "structure", to_string(r.analysis.structure), r.analysis.diagnosis);
    }
    return kResultFailed;
  }
  nlohmann::json sensitivities;
  if (doc) sensitivities = sensitivities_of(*doc, a.sensitivity, g, r);
  std::string result = result_json(sc, r);
  if (doc) {
    nlohmann::json j = nlohmann::json::parse(result);
    j.update(sensitivities);
    result = j.dump(2);
  }
  if (!a.out.empty()) write_file_atomically(a.out, result);
  if (!a.csv.empty()) write_file_atomically(a.csv, trajectories_csv(g, r.trajectory));
  if (!a.plot.empty()) plot_from_json("trajectories", a.out, result, a.plot);
  if (a.json) {
    nlohmann::json j = nlohmann::json::parse(solve_summary_json(sc, r));
    j["command"] = "solve";
    if (!a.out.empty()) j["result_file"] = a.out;
    if (doc) j.update(sensitivities);
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    fmt::print("gameplan solve: {} ({})\n", g.name, a.scenario);
    fmt::print("  {:<20}{}\n", "structure", to_string(r.analysis.structure));
    fmt::print("  {:<20}{}\n", "weights w^i", weights_text(g, r.analysis));
    fmt::print("  {:<20}{}\n", "method", r.method_reason);
    fmt::print("  {:<20}{}: {} after {} iterations ({} inner{}){}\n", "solver", r.solver,
               to_string(r.status), r.iterations, r.inner_iterations,
               r.start_inner_iterations ? fmt::format(", {} of them for the solo start", r.start_inner_iterations) : "",
               r.restarts ? fmt::format(", {} best-response restart(s)", r.restarts) : "");
    if (r.groups.size() > 1 || r.group_merges > 0) {
      std::string sizes;
      for (const auto& grp : r.groups) sizes += fmt::format("{}{}", sizes.empty() ? "" : ", ", grp.size());
      fmt::print("  {:<20}{} interaction group(s) solved apart ({} agents){}\n", "groups", r.groups.size(), sizes,
                 r.group_merges ? fmt::format("; {} contact(s) between groups merged them", r.group_merges)
                                : "; no contact between groups");
    }
    if (r.solver == "altro" || r.solver == "ilqr") {
      const LinearSolveStats& ls = r.linear_solve;
      if (ls.used == LinearSolver::Sparse)
        fmt::print("  {:<20}sparse KKT (CHOLMOD {} Cholesky, {} ordering): {:.3g} nonzeros, factor {:.3g} "
                   "({:.3g} flops; the Riccati: {:.3g}), {} symbolic analyses, {} factorisations ({} "
                   "refused for their inertia)\n", "Newton step",
                   ls.factorization, ls.ordering, ls.matrix_nonzeros, ls.factor_nonzeros, ls.factor_flops,
                   ls.riccati_flops, ls.analyses, ls.factorizations, ls.refused);
      else
        fmt::print("  {:<20}Riccati recursion ({:.3g} flops per pass)\n", "Newton step", ls.riccati_flops);
      const StepStats& st = r.steps;
      if (st.accepted + st.refused + st.not_factored > 0)
        fmt::print("  {:<20}{} accepted ({} full, {} shorter than 0.1, {} regularised), {} line searches failed, "
                   "{} models not convex; step length {:.3g} and actual/predicted decrease {:.3g} (geometric "
                   "means)\n",
                   "Newton steps", st.accepted, st.full, st.short_steps, st.regularized, st.refused,
                   st.not_factored, st.mean_alpha(), st.mean_ratio());
      fmt::print("  {:<20}{:.2g} relative{}\n", "stationarity", r.stationarity,
                 r.roundoff_limited ? " (ended at the cost's round-off: the last steps' decrease was below it)" : "");
    }
    fmt::print("  {:<20}{:.2f} ms (equilibrium solve only)\n", "solve time", r.solve_time_ms);
    fmt::print("  {:<20}{}\n", "initial guess", r.initial_guess);
    if (r.search_starts > 0)
      fmt::print("  {:<20}{} further start(s) solved, {} distinct certified equilibria among them\n", "search",
                 r.search_starts, r.search_found);
    std::string costs;
    for (int i = 0; i < g.num_agents(); ++i)
      costs += fmt::format("{}{} {:.6g}", i ? ", " : "", g.agents[static_cast<size_t>(i)].name,
                           r.agent_costs[static_cast<size_t>(i)]);
    fmt::print("  {:<20}{}\n", "cost J^i", costs);
    fmt::print("  {:<20}{:.2e}\n", "max violation", r.max_violation);
    if (std::isfinite(r.min_distance)) fmt::print("  {:<20}{:.4f} m\n", "min distance", r.min_distance);
    std::string missed;
    int with_goal = 0;  // agents that have both a goal and a position
    for (int i = 0; i < g.num_agents(); ++i) {
      const double d = r.goal_distances[static_cast<size_t>(i)];
      with_goal += std::isfinite(d);
      if (std::isfinite(d) && d > a.goal_tolerance)
        missed += fmt::format("{}{} ends {:.3g} m from its goal", missed.empty() ? "" : "; ",
                              g.agents[static_cast<size_t>(i)].name, d);
    }
    if (with_goal > 0)
      fmt::print("  {:<20}{}\n", "goals",
                 missed.empty() ? fmt::format("all reached (within {} m)", a.goal_tolerance)
                                : "NOT ALL REACHED: " + missed);
    if (r.certificate) {
      fmt::print("  {:<20}{}\n", "certificate", certificate_line(*r.certificate, a.solver.o.certificate_tolerance));
      print_certificate_table(*r.certificate);
    } else {
      fmt::print("  {:<20}not computed (--no-certify): the answer is not proven an equilibrium\n",
                 "certificate");
    }
    if (doc) print_sensitivities(sensitivities);
    if (!a.out.empty()) fmt::print("  {:<20}{}\n", "result", a.out);
    if (!a.csv.empty()) fmt::print("  {:<20}{}\n", "csv", a.csv);
    if (!a.plot.empty()) fmt::print("  {:<20}{}\n", "figure", a.plot);
    if (r.status != SolveStatus::Converged)
      fmt::print("\nThe solver did not converge ({}): the trajectory is not an equilibrium.\n",
                 to_string(r.status));
  }
  const bool sensitivities_missing = doc && sensitivities.contains("sensitivity_error");  // asked for, not given
  return r.ok() && !sensitivities_missing ? kOk : kResultFailed;
}

struct VerifyArgs {
  std::string scenario, result;
  double tolerance = 1e-6;
  double kkt_tolerance = CertificateOptions{}.stationarity_tolerance;
  bool json = false;
  int equilibrium = 0;  // > 0: the result is the K-th of a `gameplan equilibria --out` file
};

// The K-th equilibrium's result in a file written by `gameplan equilibria --out`.
std::string equilibrium_result(const std::string& text, const std::string& file, int k) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw UsageError(file + ": not JSON (" + e.what() + ")");
  }
  if (!doc.is_object() || !doc.contains("equilibria") || !doc["equilibria"].is_array())
    throw UsageError(file + ": no equilibria list (--equilibrium reads a file of gameplan equilibria --out)");
  const auto& list = doc["equilibria"];
  if (k > static_cast<int>(list.size()))
    throw UsageError(fmt::format("{}: --equilibrium {} asked for, the file has {}", file, k, list.size()));
  const auto& e = list[static_cast<size_t>(k - 1)];
  if (!e.is_object() || !e.contains("result"))
    throw UsageError(fmt::format("{}: equilibria[{}] has no result", file, k - 1));
  return e["result"].dump();
}

int run_verify(const VerifyArgs& a) {
  const Scenario sc = load_scenario_warned(a.scenario);
  std::ifstream in(a.result);
  if (!in) throw UsageError("cannot open " + a.result);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = a.equilibrium > 0 ? equilibrium_result(ss.str(), a.result, a.equilibrium) : ss.str();
  const Trajectory t = read_result_trajectory(text, a.result, sc.game);
  CertificateOptions co = verification_options(sc, a.tolerance, a.kkt_tolerance);
  const MpiSession mpi;  // under mpirun the ranks judge the agents between them; rank 0 reports
  if (mpi.active()) co.processes = &mpi;
  std::optional<ProgressLine> progress;
  if (mpi.rank() == 0) {
    progress.emplace();
    co.on_agent = [&progress](int judged, int agents) {
      progress->show(fmt::format("certificate: {} of {} agents judged", judged, agents));
    };
  }
  const Verification v = verify_trajectory(sc.game, t, co);
  const Certificate& c = v.certificate;
  const double dynamics_gap = v.dynamics_gap;
  progress.reset();
  if (mpi.rank() != 0) return c.certified ? kOk : kResultFailed;
  if (a.json) {
    nlohmann::json j = {{"command", "verify"}, {"scenario", a.scenario}, {"result", a.result},
                        {"dynamics_gap", dynamics_gap}, {"certificate", certificate_summary(c)}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    fmt::print("gameplan verify: {} against {}\n", a.result, a.scenario);
    fmt::print("  {:<20}{}\n", "certificate", certificate_line(c, a.tolerance));
    print_certificate_table(c);
  }
  return c.certified ? kOk : kResultFailed;
}

}  // namespace

void register_solve(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<SolveArgs>();
  CLI::App* c = app.add_subcommand(
      "solve", "Find an equilibrium of a scenario by potential minimisation and certify it.");
  c->add_option("scenario", args->scenario, "scenario file (YAML)")->required()->check(CLI::ExistingFile);
  c->add_option("--out,-o", args->out, "write the result (JSON)");
  c->add_option("--csv", args->csv, "write the trajectories (CSV)");
  c->add_option("--plot", args->plot, "write a figure of the trajectories (PNG)");
  c->add_flag("--json", args->json, "print the summary as one JSON object");
  c->add_flag("--no-certify", args->no_certify, "skip the Nash certificate");
  c->add_option("--sensitivity", args->sensitivity,
                "the equilibrium's derivative with respect to this number of the scenario, named by its path "
                "(agents.agent1.cost.goal.0, interactions.0.d_m, ...; repeatable); --json and --out get it");
  c->add_option("--goal-tolerance", args->goal_tolerance, "distance (m) within which a goal counts as reached")
      ->capture_default_str()->check(non_negative("a number of metres"));
  add_solver_options(*c, args->solver);
  c->callback([args, &exit_code] { exit_code = run_solve(*args); });

  auto vargs = std::make_shared<VerifyArgs>();
  CLI::App* v = app.add_subcommand(
      "verify", "Check that a result file is a Nash equilibrium of its scenario (best responses "
                "of every agent with the others fixed).");
  v->add_option("scenario", vargs->scenario, "scenario file (YAML)")->required()->check(CLI::ExistingFile);
  v->add_option("result", vargs->result, "result file (JSON) from gameplan solve")->required()
      ->check(CLI::ExistingFile);
  v->add_option("--tolerance", vargs->tolerance, "largest relative improvement that certifies")
      ->capture_default_str()->check(CLI::PositiveNumber);
  v->add_option("--kkt-tolerance", vargs->kkt_tolerance,
                "largest relative first-order (KKT) residual that certifies")->capture_default_str()
      ->check(CLI::PositiveNumber);
  v->add_option("--equilibrium", vargs->equilibrium,
                "the result is the K-th equilibrium of a file written by gameplan equilibria --out")
      ->check(CLI::Range(1, 1000000));
  v->add_flag("--json", vargs->json, "print the summary as one JSON object");
  v->callback([vargs, &exit_code] { exit_code = run_verify(*vargs); });
}

}  // namespace gameplan::cli
