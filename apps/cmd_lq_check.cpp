// gameplan lq-check: potential minimisation against the exact open-loop Nash equilibrium.
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>

#include "cli_common.hpp"
#include "gameplan/io/result.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/verify/lq_check.hpp"

namespace gameplan::cli {

namespace {

struct LqCheckArgs {
  std::string scenario;
  int horizon = -1;
  LqCheckOptions options;
  double tolerance = 1e-9;
  std::string plot;
  bool json = false;
};

nlohmann::json stats_json(const LqCheckResult& r) {
  return {{"potential", {{"mean_states", matrix_json(r.potential_mean_X)},
                         {"std_states", matrix_json(r.potential_std_X)},
                         {"mean_controls", matrix_json(r.potential_mean_U)},
                         {"std_controls", matrix_json(r.potential_std_U)}}},
          {"nash", {{"mean_states", matrix_json(r.nash_mean_X)},
                    {"std_states", matrix_json(r.nash_std_X)},
                    {"mean_controls", matrix_json(r.nash_mean_U)},
                    {"std_controls", matrix_json(r.nash_std_U)}}}};
}

int run(const LqCheckArgs& a) {
  Game game;
  std::string source = "built-in paper game";
  if (a.scenario.empty()) {
    game = paper_lq_game(a.horizon > 0 ? a.horizon : 30);
  } else {
    Scenario sc = load_scenario_warned(a.scenario);
    game = sc.game;
    source = a.scenario;
    if (a.horizon > 0) {
      for (const auto& ag : game.agents)
        if (ag.cost.reference.cols() > 1)
          throw UsageError("--horizon cannot stretch the time-varying reference of agent '" +
                           ag.name + "'; change the horizon in the file");
      game.horizon = a.horizon;  // LQ games carry no other per-step data
    }
  }
  if (!a.plot.empty()) check_output_path(a.plot, "--plot", kFigureExtensions);
  const LqCheckResult r = run_lq_check(game, a.options);
  const bool potential = r.analysis.is_potential;
  const bool passed = potential && r.max_state_difference <= a.tolerance &&
                      r.max_control_difference <= a.tolerance;
  if (!a.plot.empty() && potential) {
    const std::string data = temporary_path(".json");
    nlohmann::json d = stats_json(r);
    d["title"] = game.name;
    d["dt"] = game.dt;
    std::vector<std::string> names;
    for (const auto& ag : game.agents) names.push_back(ag.name);
    d["agents"] = names;
    d["state_dims"] = nlohmann::json::array();
    for (const auto& ag : game.agents) d["state_dims"].push_back(ag.dynamics->state_dim());
    write_file_atomically(data, d.dump());
    try {
      run_plot_script({"lq-check", data, "-o", a.plot});
    } catch (...) {
      std::filesystem::remove(data);
      throw;
    }
    std::filesystem::remove(data);
  }
  if (a.json) {
    nlohmann::json j = {{"command", "lq-check"},
                        {"scenario", source},
                        {"horizon", game.horizon},
                        {"samples", r.samples},
                        {"spread", a.options.spread},
                        {"seed", a.options.seed},
                        {"max_state_difference", r.max_state_difference},
                        {"max_control_difference", r.max_control_difference},
                        {"tolerance", a.tolerance},
                        {"potential_not_converged", r.potential_not_converged},
                        {"max_nash_kkt_residual", r.max_nash_residual},
                        {"mean_potential_solve_ms", r.mean_potential_solve_ms},
                        {"mean_nash_solve_ms", r.mean_nash_solve_ms},
                        {"passed", passed}};
    j.update(nlohmann::json::parse(analysis_json(game, r.analysis)));
    if (!a.plot.empty() && potential) j["figure"] = a.plot;
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    fmt::print("gameplan lq-check: {} ({})\n", game.name, source);
    fmt::print("  {:<28}{}\n", "structure", to_string(r.analysis.structure));
    if (!potential) {
      fmt::print("\n{}\n\nNothing was solved: the potential would not describe this game.\n",
                 r.analysis.diagnosis);
      return kResultFailed;
    }
    fmt::print("  {:<28}{}\n", "weights w^i", weights_text(game, r.analysis));
    fmt::print("  {:<28}{} steps\n", "horizon", game.horizon);
    fmt::print("  {:<28}{} (spread {}, seed {})\n", "initial conditions", r.samples,
               a.options.spread, a.options.seed);
    fmt::print("  {:<28}{:.3e}\n", "max |x_potential - x_nash|", r.max_state_difference);
    fmt::print("  {:<28}{:.3e}\n", "max |u_potential - u_nash|", r.max_control_difference);
    fmt::print("  {:<28}iLQR {:.3f} ms, exact Nash KKT {:.3f} ms (means)\n", "solve time",
               r.mean_potential_solve_ms, r.mean_nash_solve_ms);
    if (r.potential_not_converged)
      fmt::print("  {:<28}{} potential solves did not converge\n", "warning",
                 r.potential_not_converged);
    if (!a.plot.empty()) fmt::print("  {:<28}{}\n", "figure", a.plot);
    fmt::print("  {:<28}{}\n", "result",
               passed ? fmt::format("PASS: potential minimisation recovers the open-loop Nash "
                                    "equilibrium (differences <= {:.0e})", a.tolerance)
                      : fmt::format("FAIL: differences exceed {:.0e}", a.tolerance));
  }
  if (!potential) return kResultFailed;
  return passed ? kOk : kResultFailed;
}

}  // namespace

void register_lq_check(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<LqCheckArgs>();
  CLI::App* c = app.add_subcommand(
      "lq-check",
      "Compare potential minimisation with the exact open-loop Nash equilibrium of an LQ game "
      "(the paper's game when no file is given) over random initial conditions.");
  c->add_option("scenario", args->scenario, "LQ scenario file (YAML)")->check(CLI::ExistingFile);
  c->add_option("--samples", args->options.samples, "number of random initial conditions")
      ->capture_default_str()->check(CLI::PositiveNumber);
  c->add_option("--spread", args->options.spread, "std. deviation of the initial-state noise")
      ->capture_default_str()->check(non_negative("a number"));
  c->add_option("--seed", args->options.seed, "random seed")->capture_default_str();
  c->add_option("--horizon", args->horizon, "horizon T in steps (default: the file's, or 30)")
      ->check(CLI::PositiveNumber);
  c->add_option("--tolerance", args->tolerance, "largest difference that passes")
      ->capture_default_str()->check(CLI::PositiveNumber);
  c->add_option("--plot", args->plot, "write a figure (PNG) of mean and std of both solutions");
  c->add_flag("--json", args->json, "print the summary as one JSON object");
  c->callback([args, &exit_code] { exit_code = run(*args); });
}

}  // namespace gameplan::cli
