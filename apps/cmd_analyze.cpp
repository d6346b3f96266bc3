// gameplan analyze: is the scenario a weighted potential game, with which weights?
#include <fmt/format.h>

#include <cstdio>

#include "cli_common.hpp"
#include "gameplan/game/lemma1.hpp"
#include "gameplan/io/result.hpp"
#include "gameplan/io/scenario.hpp"

namespace gameplan::cli {

namespace {

struct AnalyzeArgs {
  std::string scenario;
  bool json = false;
};

int run(const AnalyzeArgs& a) {
  const Scenario sc = load_scenario_warned(a.scenario);
  const Game& g = sc.game;
  const PotentialAnalysis pa = analyze_potential(g);
  // An independent numeric check of the construction (Lemma 1 by finite differences).
  Lemma1Check l1;
  if (pa.is_potential) l1 = check_lemma1(g, pa, 40, 7);
  if (a.json) {
    nlohmann::json j = {{"command", "analyze"},
                        {"scenario", a.scenario},
                        {"agents", g.num_agents()},
                        {"horizon", g.horizon},
                        {"dt", g.dt}};
    j.update(nlohmann::json::parse(analysis_json(g, pa)));
    if (pa.is_potential)
      j["lemma1_check"] = {{"holds", l1.holds}, {"max_residual", l1.max_residual}, {"message", l1.message}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    fmt::print("gameplan analyze: {} ({})\n", g.name, a.scenario);
    fmt::print("  {:<22}{} agents, {} interactions, {} shared constraints\n", "game", g.num_agents(),
               g.interactions.size(), g.constraints.size());
    fmt::print("  {:<22}{} steps of {} s\n", "horizon", g.horizon, g.dt);
    fmt::print("  {:<22}{}\n", "structure", to_string(pa.structure));
    if (pa.is_potential) {
      fmt::print("  {:<22}{}\n", "weights w^i", weights_text(g, pa));
      fmt::print("  {:<22}{} (max residual {:.1e}{})\n", "Lemma 1 numeric check",
                 l1.holds ? "holds" : "FAILS", l1.max_residual,
                 l1.holds ? "" : ": " + l1.message);
    } else {
      fmt::print("\n{}\n", pa.diagnosis);
    }
  }
  return pa.is_potential && l1.holds ? kOk : kResultFailed;
}

}  // namespace

void register_analyze(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<AnalyzeArgs>();
  CLI::App* c = app.add_subcommand(
      "analyze", "Decide whether a scenario is a weighted constrained potential game (which "
                 "lemma, which weights) or name the coefficients that prevent it.");
  c->add_option("scenario", args->scenario, "scenario file (YAML)")->required()->check(CLI::ExistingFile);
  c->add_flag("--json", args->json, "print the summary as one JSON object");
  c->callback([args, &exit_code] { exit_code = run(*args); });
}

}  // namespace gameplan::cli
