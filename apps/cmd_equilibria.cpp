// gameplan equilibria: several certified equilibria of a scenario, ranked, each with its mode.
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <optional>

#include "cli_common.hpp"
#include "solve_options.hpp"
#include "gameplan/io/result.hpp"
#include "gameplan/search.hpp"

namespace gameplan::cli {

namespace {

struct EquilibriaArgs {
  std::string scenario, out, plot;
  bool json = false;
  int starts = 16, jobs = 0;
  double duplicate_tolerance = SearchOptions{}.duplicate_tolerance;
  SolverArgs solver;
};

int run_equilibria(const EquilibriaArgs& a) {
  if (!a.out.empty()) check_output_path(a.out, "--out");
  if (!a.plot.empty()) check_output_path(a.plot, "--plot", kFigureExtensions);
  const Scenario sc = load_scenario_warned(a.scenario);
  SearchOptions o;
  o.solve = options_from(sc, a.solver, true);
  o.starts = a.starts;
  o.jobs = a.jobs;
  o.seed = o.solve.seed;
  o.duplicate_tolerance = a.duplicate_tolerance;
  std::optional<ProgressLine> progress;
  progress.emplace();
  o.progress = [&progress](const SearchProgress& p) {
    progress->show(fmt::format("equilibria: {} of at most {} starts solved ({} pruned), {} found", p.solved,
                               p.starts, p.pruned, p.found));
  };
  const SearchResult r = search_equilibria(sc.game, o);
  progress.reset();
  const nlohmann::json full = nlohmann::json::parse(search_json(sc, r, a.starts));
  if (!a.out.empty()) write_file_atomically(a.out, full.dump(1));
  if (!a.plot.empty()) plot_from_json("equilibria", a.out, full.dump(1), a.plot);
  if (a.json) {
    nlohmann::json j = full;  // the summary: without the whole results
    for (auto& e : j["equilibria"]) e.erase("result");
    if (!a.out.empty()) j["result_file"] = a.out;
    std::printf("%s\n", j.dump(2).c_str());
    return r.empty() ? kResultFailed : kOk;
  }
  const Game& g = sc.game;
  fmt::print("gameplan equilibria: {} ({})\n", g.name, a.scenario);
  fmt::print("  {:<20}{} solved, {} pruned before solving (their rollout was in the mode of an equilibrium found), {:.0f} ms wall\n",
             "starts", r.solved, r.pruned, r.wall_time_ms);
  fmt::print("  {:<20}{} distinct, converged and certified, lowest {} first\n", "equilibria",
             r.equilibria.size(), std::isfinite(r.empty() ? 0.0 : r.equilibria[0].result.potential_value)
                                      ? "potential" : "total cost (a direct solver: no potential)");
  for (size_t e = 0; e < r.equilibria.size(); ++e) {
    const FoundEquilibrium& f = r.equilibria[e];
    std::string costs;
    for (int i = 0; i < g.num_agents(); ++i)
      costs += fmt::format("{}{} {:.6g}", i ? ", " : "", g.agents[static_cast<size_t>(i)].name,
                           f.result.agent_costs[static_cast<size_t>(i)]);
    const double pot = f.result.potential_value;
    fmt::print("\n  #{}  {} {:.8g}  (reached by {} start(s); first: {})\n", e + 1,
               std::isfinite(pot) ? "potential" : "total cost", std::isfinite(pot) ? pot : ranking_value(f.result),
               f.reached_by, r.starts[static_cast<size_t>(f.start)].kind);
    fmt::print("      cost J^i: {}\n", costs);
    if (e == 0)
      fmt::print("      mode: {}\n", f.mode.describe(g));
    else
      fmt::print("      mode: as #1 but {}\n", f.mode.difference(g, r.equilibria[0].mode));
    fmt::print("      certificate: max relative gain {:.1e}, max relative KKT residual {:.1e}{}\n",
               f.result.certificate->max_relative_improvement, f.result.certificate->max_stationarity,
               std::isfinite(f.result.min_distance) ? fmt::format("; min distance {:.4f} m", f.result.min_distance) : "");
  }
  if (r.empty())
    fmt::print("\nNo start converged to a certified equilibrium ({} tried): nothing to report.\n", r.solved);
  if (!a.out.empty()) fmt::print("\n  {:<20}{} (each equilibrium's result: gameplan verify {} {} --equilibrium K)\n",
                                 "result", a.out, a.scenario, a.out);
  if (!a.plot.empty()) fmt::print("  {:<20}{}\n", "figure", a.plot);
  return r.empty() ? kResultFailed : kOk;
}

}  // namespace

void register_equilibria(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<EquilibriaArgs>();
  CLI::App* c = app.add_subcommand(
      "equilibria", "Search for several equilibria: many starts (zero, solo, one per way the close pairs can "
                    "pass, one per crossing pair with the agent that went first delayed, samples around the "
                    "equilibria found) solved side by side, the certified answers merged and ranked by potential, "
                    "each labelled by how its pairs passed.");
  c->add_option("scenario", args->scenario, "scenario file (YAML)")->required()->check(CLI::ExistingFile);
  c->add_option("--starts", args->starts, "starts solved at most (pruned starts do not count)")
      ->capture_default_str()->check(CLI::Range(1, 100000));
  c->add_option("--jobs", args->jobs, "solves side by side (0: one per core); 1 is reproducible bit for bit")->capture_default_str()
      ->check(CLI::Range(0, 4096));
  c->add_option("--duplicate-tolerance", args->duplicate_tolerance,
                "two answers are one equilibrium when no position differs by more (m)")
      ->capture_default_str()->check(non_negative("a number"));
  c->add_option("--out,-o", args->out, "write every equilibrium with its whole result (JSON)");
  c->add_option("--plot", args->plot, "draw the equilibria side by side, lowest potential first (PNG)");
  c->add_flag("--json", args->json, "print the summary as one JSON object");
  add_solver_options(*c, args->solver, false);
  c->callback([args, &exit_code] { exit_code = run_equilibria(*args); });
}

}  // namespace gameplan::cli
