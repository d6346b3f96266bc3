// gameplan fit: a scenario's parameters from observed trajectories (the inverse game on the
// potential, gameplan/fit/fit.hpp), or a pedestrian model's from recorded tracks (--tracks,
// gameplan/fit/pedestrians.hpp).
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli_common.hpp"
#include "gameplan/fit/pedestrians.hpp"
#include "gameplan/fit/scenario_fit.hpp"
#include "gameplan/io/observations.hpp"

namespace gameplan::cli {

namespace {

struct FitArgs {
  std::string scenario, observations, out, method = "likelihood", format = "eth-ucy", model;
  std::vector<std::string> fit, tracks;
  double noise = 0.0;
  int max_iterations = 50, max_windows = 200;
  bool json = false;
};

FitMethod method_of(const FitArgs& a) { return a.method == "residual" ? FitMethod::Residual : FitMethod::Likelihood; }

nlohmann::json fit_summary(const FitArgs& a, const FitResult& r, const std::vector<std::vector<std::string>>& groups) {
  nlohmann::json params = nlohmann::json::object();
  for (size_t p = 0; p < r.parameters.size(); ++p) {
    const FitParameter& fp = r.parameters[p];
    nlohmann::json j = {{"value", fp.value}, {"stderr", finite_or_null(fp.standard_error)},
                        {"identifiable", fp.identifiable}, {"at_bound", fp.at_bound}};
    if (groups[p].size() > 1) j["shared_by"] = groups[p];
    params[fp.name] = j;
  }
  nlohmann::json j = {{"command", "fit"}, {"method", a.method}, {"status", to_string(r.status)},
                      {"message", r.message}, {"warning", r.warning}, {"parameters", params},
                      {"residual", finite_or_null(r.rms)}, {"initial_residual", finite_or_null(r.initial_rms)},
                      {"kkt_residual", finite_or_null(r.kkt_rms)}, {"started_from_residual", r.started_from_residual},
                      {"iterations", r.iterations},
                      {"solves", r.solves}, {"time_ms", r.time_ms}};
  if (a.tracks.empty()) {
    j["scenario"] = a.scenario;
    j["observations"] = a.observations;
  } else {
    j["tracks"] = a.tracks;
    j["model"] = a.model.empty() ? "default" : a.model;
  }
  if (!a.out.empty()) j["fitted_file"] = a.out;
  return j;
}

void print_fit(const FitArgs& a, const FitResult& r, const std::vector<std::vector<std::string>>& groups,
               const std::string& what, const std::string& data) {
  fmt::print("gameplan fit: {} to {}\n", what, data);
  fmt::print("  {:<20}{} ({})\n", "status", to_string(r.status), r.message);
  if (!r.warning.empty()) fmt::print("  {:<20}{}\n", "WARNING", r.warning);
  if (std::isnan(r.kkt_rms))
    fmt::print("  {:<20}{:.4g} -> {:.4g} (root mean square, observation units){}\n", "residual", r.initial_rms, r.rms,
               r.started_from_residual ? "; started from the KKT-residual fit" : "");
  else
    fmt::print("  {:<20}{:.4g} (KKT stationarity, cost units); the equilibrium there: {:.4g} (observation units)\n",
               "residual", r.kkt_rms, r.rms);
  fmt::print("  {:<20}{} iterations, {} equilibrium solves, {:.0f} ms\n", "work", r.iterations, r.solves, r.time_ms);
  for (size_t p = 0; p < r.parameters.size(); ++p) {
    const FitParameter& fp = r.parameters[p];
    const std::string err = fp.identifiable ? fmt::format("+- {:.3g}", fp.standard_error)
                                            : "NOT IDENTIFIABLE: the observations do not determine it";
    fmt::print("  {:<44}{:>12.6g}  {}{}{}\n", fp.name, fp.value, err, fp.at_bound ? " (at its bound)" : "",
               groups[p].size() > 1 ? fmt::format(" (shared by {} paths)", groups[p].size()) : "");
  }
  if (!a.out.empty()) fmt::print("  {:<20}{}\n", "fitted file", a.out);
}

std::function<void(const FitProgress&)> progress_to(std::optional<ProgressLine>& line, const char* what) {
  return [&line, what](const FitProgress& p) {
    line->show(fmt::format("{}: iteration {}, {} equilibrium solves, rms residual {:.4g}", what, p.iteration,
                           p.solves, p.rms));
  };
}

int report(const FitArgs& a, const FitResult& r, const std::vector<std::vector<std::string>>& groups,
           const std::string& what, const std::string& data) {
  if (a.json)
    std::printf("%s\n", fit_summary(a, r, groups).dump(2).c_str());
  else
    print_fit(a, r, groups, what, data);
  return r.status == SolveStatus::Converged ? kOk : kResultFailed;
}

/// gameplan fit --tracks: the pedestrian model's population parameters over recorded scenes.
int run_fit_tracks(const FitArgs& a) {
  if (!a.scenario.empty() || !a.observations.empty())
    throw UsageError("--tracks fits a pedestrian model (--model): give no scenario or observations file");
  if (a.format != "eth-ucy") throw UsageError("--format " + a.format + ": the formats read are: eth-ucy");
  std::vector<Tracks> scenes;
  for (const auto& f : a.tracks) scenes.push_back(load_eth_ucy(f));
  const NumberDocument model(a.model.empty() ? default_pedestrian_model_text() : read_text_file(a.model),
                             a.model.empty() ? "the default pedestrian model" : a.model);
  const std::vector<std::string> paths = a.fit.empty() ? model_fit_paths(model.text(), model.source()) : a.fit;
  TrackFitOptions o;
  o.max_windows = a.max_windows;
  o.fit.max_iterations = a.max_iterations;
  o.fit.noise = a.noise;
  o.fit.method = method_of(a);
  std::optional<ProgressLine> progress;
  progress.emplace();
  o.fit.progress = progress_to(progress, "fitting the pedestrian model");
  progress->show("fitting the pedestrian model: the first solve of every window");
  const FitResult r = fit_pedestrian_model(model, paths, scenes, o);
  progress.reset();
  NumberDocument fitted = model;
  for (size_t p = 0; p < paths.size(); ++p) fitted.set(paths[p], r.values(static_cast<Eigen::Index>(p)));
  if (!a.out.empty()) write_file_atomically(a.out, fitted.text());
  std::vector<std::vector<std::string>> groups;
  for (const auto& p : paths) groups.push_back({p});
  return report(a, r, groups, model.source(), fmt::format("the true futures of {} track file(s)", a.tracks.size()));
}

int run_fit(const FitArgs& a) {
  if (!a.out.empty()) check_output_path(a.out, "--out", {".yaml", ".yml"});
  if (!a.tracks.empty()) return run_fit_tracks(a);
  if (a.scenario.empty() || a.observations.empty())
    throw UsageError("give a scenario and its observations (gameplan fit scene.yaml observations.csv), or --tracks");
  if (!a.model.empty()) throw UsageError("--model goes with --tracks");
  const ScenarioDocument doc = ScenarioDocument::load(a.scenario);
  const std::vector<Observation> obs = load_observations(a.observations, doc.scenario().game);
  FitOptions options;
  options.max_iterations = a.max_iterations;
  options.method = method_of(a);
  std::optional<ProgressLine> progress;
  progress.emplace();
  options.progress = progress_to(progress, "fitting");
  const ScenarioFit f = fit_scenario(doc, obs, {a.fit, a.noise}, options);
  progress.reset();
  if (!a.out.empty()) write_file_atomically(a.out, f.fitted_text);
  return report(a, f.result, f.groups, a.scenario, fmt::format("{} ({} observations)", a.observations, obs.size()));
}

}  // namespace

void register_fit(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<FitArgs>();
  CLI::App* c = app.add_subcommand(
      "fit", "Estimate a scenario's parameters (costs, goals, interaction coefficients, ...) from observed "
             "trajectories, the inverse game on the potential; or with --tracks a pedestrian model's from recorded "
             "pedestrians.");
  c->add_option("scenario", args->scenario, "scenario file (YAML): the game's structure and the starting values")
      ->check(CLI::ExistingFile);
  c->add_option("observations", args->observations,
                "observed trajectories (CSV: agent,step,x,y[,x<r>...]; steps may be missing)")
      ->check(CLI::ExistingFile);
  c->add_option("--tracks", args->tracks, "recorded pedestrian tracks to fit a pedestrian model to (instead of a "
                                          "scenario; repeatable)")->check(CLI::ExistingFile);
  c->add_option("--format", args->format, "the tracks' format: eth-ucy")->capture_default_str();
  c->add_option("--model", args->model, "with --tracks: the pedestrian model to start from (YAML); default: the "
                                        "project's default model")->check(CLI::ExistingFile);
  c->add_option("--max-windows", args->max_windows, "with --tracks: windows fitted (the most interacting half "
                                                    "of them, the rest spread)")
      ->capture_default_str()->check(CLI::Range(1, 1000000));
  c->add_option("--fit", args->fit, "a parameter to estimate, by its path (repeatable); default: the file's "
                                    "fit.parameters");
  c->add_option("--noise", args->noise, "the observations' noise (m), for the standard errors; default: the "
                                        "scenario's fit.noise, else estimated from the residual")
      ->check(non_negative("a number of metres"));
  c->add_option("--method", args->method,
                "likelihood: the equilibrium's positions against the observations (a solve per step; starts from "
                "the residual fit where that is nearer); residual: the potential's KKT conditions at the smoothed "
                "observations (no solve per step; biased under noise)")
      ->capture_default_str()->check(CLI::IsMember({"likelihood", "residual"}));
  c->add_option("--max-iterations", args->max_iterations, "Levenberg-Marquardt iterations")
      ->capture_default_str()->check(CLI::Range(1, 10000));
  c->add_option("--out,-o", args->out, "write the fitted file (YAML: the input's text with the fitted values)");
  c->add_flag("--json", args->json, "print the summary as one JSON object");
  c->callback([args, &exit_code] { exit_code = run_fit(*args); });
}

}  // namespace gameplan::cli
