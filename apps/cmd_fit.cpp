// gameplan fit: a scenario's parameters from observed trajectories (the inverse game on the
// potential, gameplan/fit/fit.hpp).
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli_common.hpp"
#include "gameplan/fit/scenario_fit.hpp"
#include "gameplan/io/observations.hpp"

namespace gameplan::cli {

namespace {

struct FitArgs {
  std::string scenario, observations, out, method = "likelihood";
  std::vector<std::string> fit;
  double noise = 0.0;
  int max_iterations = 50;
  bool json = false;
};

nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json fit_summary(const FitArgs& a, const ScenarioFit& f) {
  const FitResult& r = f.result;
  nlohmann::json params = nlohmann::json::object();
  for (size_t p = 0; p < r.parameters.size(); ++p) {
    const FitParameter& fp = r.parameters[p];
    nlohmann::json j = {{"value", fp.value}, {"stderr", number_or_null(fp.standard_error)},
                        {"identifiable", fp.identifiable}, {"at_bound", fp.at_bound}};
    if (f.groups[p].size() > 1) j["shared_by"] = f.groups[p];
    params[fp.name] = j;
  }
  nlohmann::json j = {{"command", "fit"}, {"scenario", a.scenario}, {"observations", a.observations},
                      {"method", a.method}, {"status", to_string(r.status)}, {"message", r.message},
                      {"warning", r.warning},
                      {"parameters", params}, {"residual", r.rms}, {"initial_residual", r.initial_rms},
                      {"iterations", r.iterations}, {"solves", r.solves}, {"time_ms", r.time_ms}};
  if (!a.out.empty()) j["fitted_scenario"] = a.out;
  return j;
}

int run_fit(const FitArgs& a) {
  if (!a.out.empty()) check_output_path(a.out, "--out", {".yaml", ".yml"});
  if (a.method != "likelihood")
    throw UsageError("--method " + a.method + ": only 'likelihood' is built (the equilibrium's positions against "
                     "the observations); the residual method is not yet");
  const ScenarioDocument doc = ScenarioDocument::load(a.scenario);
  const std::vector<Observation> obs = load_observations(a.observations, doc.scenario().game);
  FitOptions options;
  options.max_iterations = a.max_iterations;
  std::optional<ProgressLine> progress;
  progress.emplace();
  options.progress = [&progress](const FitProgress& p) {
    progress->show(fmt::format("fitting: iteration {}, {} equilibrium solves, rms residual {:.4g}", p.iteration,
                               p.solves, p.rms));
  };
  const ScenarioFit f = fit_scenario(doc, obs, {a.fit, a.noise}, options);
  progress.reset();
  if (!a.out.empty()) write_file_atomically(a.out, f.fitted_text);
  const FitResult& r = f.result;
  if (a.json) {
    std::printf("%s\n", fit_summary(a, f).dump(2).c_str());
  } else {
    fmt::print("gameplan fit: {} to {} ({} observations)\n", a.scenario, a.observations, obs.size());
    fmt::print("  {:<20}{} ({})\n", "status", to_string(r.status), r.message);
    if (!r.warning.empty()) fmt::print("  {:<20}{}\n", "WARNING", r.warning);
    fmt::print("  {:<20}{:.4g} -> {:.4g} (root mean square, observation units)\n", "residual", r.initial_rms, r.rms);
    fmt::print("  {:<20}{} iterations, {} equilibrium solves, {:.0f} ms\n", "work", r.iterations, r.solves, r.time_ms);
    for (size_t p = 0; p < r.parameters.size(); ++p) {
      const FitParameter& fp = r.parameters[p];
      const std::string err = fp.identifiable ? fmt::format("+- {:.3g}", fp.standard_error)
                                              : "NOT IDENTIFIABLE: the observations do not determine it";
      fmt::print("  {:<40}{:>12.6g}  {}{}{}\n", fp.name, fp.value, err, fp.at_bound ? " (at its bound)" : "",
                 f.groups[p].size() > 1 ? fmt::format(" (shared by {} paths)", f.groups[p].size()) : "");
    }
    if (!a.out.empty()) fmt::print("  {:<20}{}\n", "fitted scenario", a.out);
  }
  return r.status == SolveStatus::Converged ? kOk : kResultFailed;
}

}  // namespace

void register_fit(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<FitArgs>();
  CLI::App* c = app.add_subcommand(
      "fit", "Estimate a scenario's parameters (costs, goals, interaction coefficients, ...) from observed "
             "trajectories: the inverse game on the potential.");
  c->add_option("scenario", args->scenario, "scenario file (YAML): the game's structure and the starting values")
      ->required()->check(CLI::ExistingFile);
  c->add_option("observations", args->observations,
                "observed trajectories (CSV: agent,step,x,y[,x<r>...]; steps may be missing)")
      ->required()->check(CLI::ExistingFile);
  c->add_option("--fit", args->fit, "a parameter to estimate, by its path (repeatable); default: the scenario's "
                                    "fit.parameters");
  c->add_option("--noise", args->noise, "the observations' noise (m), for the standard errors; default: the "
                                        "scenario's fit.noise, else estimated from the residual")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--method", args->method, "likelihood: the equilibrium's positions against the observations")
      ->capture_default_str();
  c->add_option("--max-iterations", args->max_iterations, "Levenberg-Marquardt iterations")
      ->capture_default_str()->check(CLI::Range(1, 10000));
  c->add_option("--out,-o", args->out, "write the fitted scenario (YAML, the input's text with the fitted values)");
  c->add_flag("--json", args->json, "print the summary as one JSON object");
  c->callback([args, &exit_code] { exit_code = run_fit(*args); });
}

}  // namespace gameplan::cli
