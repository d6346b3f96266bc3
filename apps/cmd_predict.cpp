// gameplan predict: recorded pedestrians predicted by the equilibria of a fitted pedestrian
// game, scored against constant velocity and social force (gameplan/fit/pedestrians.hpp).
#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli_common.hpp"
#include "gameplan/fit/pedestrians.hpp"

namespace gameplan::cli {

namespace {

struct PredictArgs {
  std::vector<std::string> tracks;
  std::string format = "eth-ucy", model, plot;
  int observe = 8, predict = 12, stride = 1, best_of = 1;
  bool json = false;
};

nlohmann::json scores_json(const PredictionScores& s) {
  return {{"windows", s.windows}, {"pedestrians", s.pedestrians}, {"ade", s.ade}, {"fde", s.fde}};
}

nlohmann::json with_interacting(const PredictionScores& all, const PredictionScores& close) {
  nlohmann::json j = scores_json(all);
  j["interacting"] = scores_json(close);
  return j;
}

nlohmann::json percentiles(std::vector<double> v) {
  if (v.empty()) return nullptr;
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) { return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))]; };
  double mean = 0.0;
  for (double x : v) mean += x / static_cast<double>(v.size());
  return {{"mean", mean}, {"median", at(0.5)}, {"p90", at(0.9)}, {"p99", at(0.99)}, {"max", v.back()}};
}

nlohmann::json paths_json(const std::vector<Mat>& paths) {
  nlohmann::json out = nlohmann::json::array();
  for (const Mat& P : paths) {
    nlohmann::json rows = nlohmann::json::array();
    for (int k = 0; k < P.cols(); ++k) rows.push_back({P(0, k), P(1, k)});
    out.push_back(rows);
  }
  return out;
}

std::vector<Tracks> load_tracks(const std::vector<std::string>& files, const std::string& format) {
  if (format != "eth-ucy") throw UsageError("--format " + format + ": the formats read are: eth-ucy");
  std::vector<Tracks> scenes;
  for (const auto& f : files) scenes.push_back(load_eth_ucy(f));
  return scenes;
}

int run_predict(const PredictArgs& a) {
  if (!a.plot.empty()) check_output_path(a.plot, "--plot", kFigureExtensions);
  const std::vector<Tracks> scenes = load_tracks(a.tracks, a.format);
  const PedestrianModel model = a.model.empty() ? parse_pedestrian_model(default_pedestrian_model_text(), "default model")
                                                : parse_pedestrian_model(read_text_file(a.model), a.model);
  PredictOptions o;
  o.observe = a.observe;
  o.predict = a.predict;
  o.stride = a.stride;
  o.best_of = a.best_of;
  std::optional<ProgressLine> progress;
  progress.emplace();
  o.progress = [&progress](int done, int windows) {
    progress->show(fmt::format("predicting: window {} of {}", done, windows));
  };
  const PredictionReport r = predict_tracks(model, scenes, o);
  progress.reset();
  nlohmann::json j = with_interacting(r.model, r.model_interacting);
  j["command"] = "predict";
  j["tracks"] = a.tracks;
  j["model"] = a.model.empty() ? "default" : a.model;
  j["observe"] = a.observe;
  j["predict"] = a.predict;
  j["failed"] = r.failed;
  j["baselines"] = {{"constant_velocity", with_interacting(r.constant_velocity, r.constant_velocity_interacting)},
                    {"social_force", with_interacting(r.social_force, r.social_force_interacting)}};
  if (r.best_of > 1) {
    j["best_of_k"] = with_interacting(r.best_of_k, r.best_of_k_interacting);
    j["best_of_k"]["k"] = r.best_of;
  }
  j["time_ms"] = percentiles(r.window_ms);
  if (!a.plot.empty()) {
    const nlohmann::json fig = {{"scene", r.example.scene},
                                {"observed", paths_json(r.example.observed)},
                                {"predicted", paths_json(r.example.predicted)},
                                {"constant_velocity", paths_json(r.example.constant_velocity)},
                                {"truth", paths_json(r.example.truth)}};
    plot_from_json("prediction", "", fig.dump(), a.plot);
    j["figure"] = a.plot;
  }
  if (a.json) {
    std::printf("%s\n", j.dump(2).c_str());
    return r.model.windows > 0 ? kOk : kResultFailed;
  }
  fmt::print("gameplan predict: {} window(s) of {} observed / {} predicted steps\n", r.model.windows, a.observe,
             a.predict);
  fmt::print("  {:<22}{:>10}{:>10}{:>22}{:>10}\n", "", "ADE (m)", "FDE (m)", "interacting: ADE", "FDE");
  const auto row = [](const char* name, const PredictionScores& s, const PredictionScores& c) {
    fmt::print("  {:<22}{:>10.3f}{:>10.3f}{:>22.3f}{:>10.3f}\n", name, s.ade, s.fde, c.ade, c.fde);
  };
  row("equilibrium", r.model, r.model_interacting);
  if (r.best_of > 1) row(fmt::format("best of {} equilibria", r.best_of).c_str(), r.best_of_k, r.best_of_k_interacting);
  row("constant velocity", r.constant_velocity, r.constant_velocity_interacting);
  row("social force", r.social_force, r.social_force_interacting);
  fmt::print("  {} pedestrian-window(s) scored, {} of them in {} interacting window(s)\n", r.model.pedestrians,
             r.model_interacting.pedestrians, r.model_interacting.windows);
  if (!j["time_ms"].is_null())
    fmt::print("  time per window: median {:.1f} ms, 90th percentile {:.1f} ms, max {:.1f} ms\n",
               j["time_ms"]["median"].get<double>(), j["time_ms"]["p90"].get<double>(), j["time_ms"]["max"].get<double>());
  if (r.failed > 0)
    fmt::print("  {} window(s) whose equilibrium did not converge: scored with constant velocity\n", r.failed);
  if (!a.plot.empty()) fmt::print("  figure: {}\n", a.plot);
  return r.model.windows > 0 ? kOk : kResultFailed;
}

}  // namespace

void register_predict(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<PredictArgs>();
  CLI::App* c = app.add_subcommand(
      "predict", "Predict recorded pedestrians by the equilibria of a pedestrian game, scored (ADE, FDE) against "
                 "constant velocity and social force on every window of the protocol.");
  c->add_option("tracks", args->tracks, "track files (ETH / UCY: frame pedestrian x y)")->required()
      ->check(CLI::ExistingFile);
  c->add_option("--format", args->format, "the tracks' format: eth-ucy")->capture_default_str();
  c->add_option("--model", args->model, "a pedestrian model (YAML, gameplan fit --tracks writes one); default: "
                                        "the project's default model")->check(CLI::ExistingFile);
  c->add_option("--observe", args->observe, "observed steps per window")->capture_default_str()->check(CLI::Range(2, 1000));
  c->add_option("--predict", args->predict, "predicted steps per window")->capture_default_str()->check(CLI::Range(1, 1000));
  c->add_option("--stride", args->stride, "every K-th window (1: all, the protocol)")->capture_default_str()
      ->check(CLI::Range(1, 100000));
  c->add_option("--best-of", args->best_of, "also score the best of up to K equilibria per window (the equilibrium "
                                           "search; each pedestrian's lowest ADE and FDE over them)")
      ->capture_default_str()->check(CLI::Range(1, 100));
  c->add_option("--plot", args->plot, "a figure of the most interacting window: observed, predicted, true paths");
  c->add_flag("--json", args->json, "print the scores as one JSON object");
  c->callback([args, &exit_code] { exit_code = run_predict(*args); });
}

}  // namespace gameplan::cli
