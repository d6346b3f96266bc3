// gameplan mpc --episodes: the scenario's robots planning among recorded people (mpc.people:
// {replay: ...}), episodes drawn from a seed, scored as SocNavBench scores them.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <optional>

#include "cli_common.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/mpc/replay.hpp"
#include "mpc_replay.hpp"

namespace gameplan::cli {

namespace {

nlohmann::json episode_json(const ReplayEpisode& e) {
  const EpisodeScores& s = e.scores;
  nlohmann::json causes = nlohmann::json::object();
  for (const auto& [cause, n] : e.flagged_causes) causes[cause] = n;
  return {{"start_frame", e.draw.start_frame}, {"start", {e.draw.start.x(), e.draw.start.y()}},
          {"goal", {e.draw.goal.x(), e.draw.goal.y()}}, {"success", s.success}, {"reached_goal", s.reached_goal},
          {"collisions", s.collisions}, {"collisions_on_appearance", s.collisions_on_appearance},
          {"min_distance", finite_or_null(s.min_distance)},
          {"time_to_goal", finite_or_null(s.time_to_goal)}, {"path_length", s.path_length},
          {"path_irregularity", s.path_irregularity}, {"jerk", s.jerk}, {"steps", e.steps},
          {"flagged_steps", e.flagged}, {"flagged_causes", causes}, {"max_rod_error", e.max_rod_error},
          {"step_time_ms", time_stats(e.step_ms)}};
}

ReplayRunOptions replay_options(const Scenario& sc, const ReplayCliArgs& a) {
  ReplayRunOptions o = replay_run_options(sc);
  if (!a.backend.empty()) o.planner.backend = a.backend == "ipopt" ? OcpBackend::Ipopt : OcpBackend::Altro;
  if (a.time_budget_ms >= 0) o.planner.time_budget_ms = o.planner.ipopt_time_budget_ms = a.time_budget_ms;
  if (a.steps > 0) o.max_steps = a.steps;
  return o;
}

nlohmann::json points_json(const Mat& P) {
  nlohmann::json out = nlohmann::json::array();
  for (int k = 0; k < P.cols(); ++k) out.push_back({P(0, k), P(1, k)});
  return out;
}

/// The first episode as the plot script's `replay` figure (and GIF): the people, the robots,
/// the plan and the predictions at every step.
void draw_episode(const Scenario& sc, const ReplayEpisode& e, const ReplayRunOptions& o, const ReplayCliArgs& a) {
  nlohmann::json frames = nlohmann::json::array();
  for (const ReplayFrame& f : e.frames) {
    nlohmann::json people = nlohmann::json::array(), predicted = nlohmann::json::array();
    for (const auto& p : f.people) people.push_back({p.x(), p.y()});
    for (const Mat& p : f.predicted) predicted.push_back(points_json(p));
    nlohmann::json robots = nlohmann::json::array();
    for (Eigen::Index r = 0; r + 1 < f.robots.size(); r += 2) robots.push_back({f.robots(r), f.robots(r + 1)});
    frames.push_back({{"t", f.t}, {"robots", robots}, {"plan", points_json(f.plan)}, {"people", people},
                      {"predicted", predicted}});
  }
  const nlohmann::json doc = {{"name", sc.game.name}, {"dt", sc.game.dt}, {"start", {e.draw.start.x(), e.draw.start.y()}},
                              {"goal", {e.draw.goal.x(), e.draw.goal.y()}}, {"robot_radius", o.robot_radius},
                              {"person_radius", o.person_radius}, {"path", points_json(e.robot_positions)},
                              {"collisions", e.scores.collisions}, {"success", e.scores.success},
                              {"start_frame", e.draw.start_frame}, {"frames", frames}};
  const std::string figure = a.plot.empty() ? temporary_path(".png") : a.plot;
  std::vector<std::string> extra;
  if (!a.gif.empty()) extra = {"--gif", a.gif};
  try {
    plot_from_json("replay", "", doc.dump(), figure, extra);
  } catch (...) {
    if (a.plot.empty()) std::remove(figure.c_str());
    throw;
  }
  if (a.plot.empty()) std::remove(figure.c_str());
}

}  // namespace

int run_replay_episodes(const Scenario& sc, const ReplayCliArgs& a) {
  if (!sc.mpc.replay) throw UsageError("--episodes plans among recorded people: the scenario's mpc.people must be "
                                       "{replay: {file: ...}} (docs/scenarios.md#mpcpeople)");
  if (!a.out.empty()) check_output_path(a.out, "--out", {".json"});
  if (!a.plot.empty()) check_output_path(a.plot, "--plot", kFigureExtensions);
  if (!a.gif.empty()) check_output_path(a.gif, "--gif", {".gif"});
  const MpcReplaySettings& r = *sc.mpc.replay;
  const Tracks tracks = load_eth_ucy(r.path);
  const ReplayRunOptions o = replay_options(sc, a);
  const int first = r.start_frame >= 0 ? r.start_frame : tracks.frames.front();
  const std::vector<EpisodeDraw> draws = draw_episodes(tracks, a.episodes, a.seed, o.max_steps * sc.game.dt, first);
  std::vector<ReplayEpisode> episodes;
  std::optional<ProgressLine> progress(std::in_place);
  for (size_t e = 0; e < draws.size(); ++e) {
    ReplayRunOptions oe = o;
    oe.record_frames = e == 0 && (!a.plot.empty() || !a.gif.empty());  // the figures draw the first episode
    oe.on_step = [&progress, e, &draws, &o](int step) {
      progress->show(fmt::format("episode {} of {}, step {} of at most {}", e + 1, draws.size(), step, o.max_steps));
    };
    episodes.push_back(run_replay_episode(sc.game, tracks, draws[e], oe));
  }
  progress.reset();
  int successes = 0, collided = 0, collided_seen = 0, flagged = 0, steps = 0;
  double rod = 0.0;
  std::vector<double> times;
  nlohmann::json list = nlohmann::json::array();
  for (const ReplayEpisode& e : episodes) {
    successes += e.scores.success;
    collided += e.scores.collisions > 0;
    collided_seen += e.scores.collisions > e.scores.collisions_on_appearance;
    flagged += e.flagged;
    steps += e.steps;
    rod = std::max(rod, e.max_rod_error);
    times.insert(times.end(), e.step_ms.begin(), e.step_ms.end());
    list.push_back(episode_json(e));
  }
  const double n = static_cast<double>(episodes.size());
  const std::string prediction = to_string(o.prediction);
  nlohmann::json j = {{"command", "mpc"}, {"scenario", a.scenario}, {"replay", r.path}, {"prediction", prediction},
                      {"seed", a.seed}, {"episodes", list}, {"success_rate", successes / n},
                      {"collision_rate", collided / n}, {"collision_rate_seen", collided_seen / n},
                      {"flagged_steps", flagged}, {"steps", steps},
                      {"max_rod_error", rod},
                      {"step_time_ms", time_stats(times)}};
  if (o.prediction == ReplayPrediction::Game) j["people_share"] = o.people_share;
  if (!a.out.empty()) write_file_atomically(a.out, j.dump(1) + "\n");
  if (!a.plot.empty() || !a.gif.empty()) draw_episode(sc, episodes.front(), o, a);
  if (a.json) {
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    fmt::print("gameplan mpc: {} among the people of {} ({} episodes, seed {}, prediction {}{})\n", sc.game.name, r.path,
               episodes.size(), a.seed, prediction,
               o.prediction == ReplayPrediction::Game ? fmt::format(", people's share {:g}", o.people_share) : "");
    for (size_t e = 0; e < episodes.size(); ++e) {
      const EpisodeScores& s = episodes[e].scores;
      fmt::print("  episode {:>3}: frame {:>5}, {}, {} collision step(s){}, closest {:.2f} m, {} steps, {} flagged\n", e + 1,
                 episodes[e].draw.start_frame,
                 s.reached_goal ? fmt::format("goal in {:.1f} s", s.time_to_goal) : std::string("goal NOT reached"),
                 s.collisions,
                 s.collisions_on_appearance > 0 ? fmt::format(" ({} on a person's appearance)", s.collisions_on_appearance) : "",
                 s.min_distance, episodes[e].steps, episodes[e].flagged);
    }
    const auto& st = j["step_time_ms"];
    fmt::print("  success {:.0f} %, episodes with a collision {:.0f} % ({:.0f} % with someone recorded for {} s or more), "
               "{} of {} steps flagged\n",
               100.0 * successes / n, 100.0 * collided / n, 100.0 * collided_seen / n, kAppearanceTime, flagged, steps);
    if (!sc.game.constraints.empty() && rod > 0) fmt::print("  worst rod error {:.1e} m\n", rod);
    if (!st.is_null())
      fmt::print("  solve time / step: median {:.2f} ms, p90 {:.2f}, max {:.2f}\n", st["median"].get<double>(),
                 st["p90"].get<double>(), st["max"].get<double>());
  }
  return successes == static_cast<int>(episodes.size()) ? kOk : kResultFailed;
}

}  // namespace gameplan::cli
