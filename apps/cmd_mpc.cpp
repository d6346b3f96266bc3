// gameplan mpc: the potential game in a receding-horizon loop against a simulated world.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <optional>

#include "cli_common.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/mpc/receding_horizon.hpp"
#include "mpc_replay.hpp"

namespace gameplan::cli {

namespace {

struct MpcArgs {
  std::string scenario, out, plot, gif, backend;
  int steps = 0;
  double time_budget_ms = -1;
  bool json = false, cold = false, decentralized = false;
  double noise = 0.0;
  unsigned seed = 1;
  int runs = 1;
  double spread = 0.0;
  int episodes = 0;
};

// Why steps were flagged, counted: the solver's status, or "violation" for a solve that converged
// to a plan outside the constraint tolerance.
nlohmann::json flagged_causes(const MpcRun& run) {
  nlohmann::json causes = nlohmann::json::object();
  for (const auto& s : run.steps) {
    if (!s.plan.flagged) continue;
    const std::string cause = s.plan.status == SolveStatus::Converged ? "violation" : to_string(s.plan.status);
    causes[cause] = causes.value(cause, 0) + 1;
  }
  return causes;
}

void add_causes(nlohmann::json& total, const nlohmann::json& causes) {
  for (const auto& [cause, n] : causes.items()) total[cause] = total.value(cause, 0) + n.get<int>();
}

// " (12 time_limit, 1 stalled)", or nothing when no step was flagged.
std::string describe_causes(const nlohmann::json& causes) {
  std::string out;
  for (const auto& [cause, n] : causes.items()) out += fmt::format("{}{} {}", out.empty() ? "" : ", ", n.get<int>(), cause);
  return out.empty() ? out : " (" + out + ")";
}

// No collision at the steps or along the motion between them, every robot constraint kept.
bool run_safe(const MpcRun& run) {
  return run.min_clearance >= -1e-6 && run.min_clearance_between >= -1e-6 && run.max_violation <= 1e-6;
}

nlohmann::json summary_json(const Scenario& sc, const MpcRunOptions& o, const MpcRun& run) {
  const Game& g = sc.game;
  std::vector<double> all, warm, cold, iters;
  for (const auto& s : run.steps) {
    all.push_back(s.plan.solve_time_ms);
    if (s.plan.warm_started) warm.push_back(s.plan.solve_time_ms);
    iters.push_back(s.plan.iterations);
    if (s.cold) cold.push_back(s.cold->solve_time_ms);
  }
  nlohmann::json reached = nlohmann::json::object(), dist = nlohmann::json::object();
  bool robots_reached = true;
  for (int i = 0; i < g.num_agents(); ++i) {
    const std::string& nm = g.agents[static_cast<size_t>(i)].name;
    reached[nm] = static_cast<bool>(run.reached_goal[static_cast<size_t>(i)]);
    dist[nm] = run.goal_distance[static_cast<size_t>(i)];
    bool person = false;
    for (const auto& p : o.people) person = person || p.agent == i;
    if (!person) robots_reached = robots_reached && run.reached_goal[static_cast<size_t>(i)];
  }
  return {{"scenario", sc.source},
          {"name", g.name},
          {"backend", to_string(o.planner.backend)},
          {"steps", static_cast<int>(run.steps.size())},
          {"horizon", g.horizon},
          {"dt", g.dt},
          {"min_clearance", finite_or_null(run.min_clearance)},
          {"min_clearance_between_steps", finite_or_null(run.min_clearance_between)},
          {"max_rod_error", run.max_rod_error},
          {"max_violation", finite_or_null(run.max_violation)},
          {"people_min_clearance", finite_or_null(run.people_min_clearance)},
          {"reached_goals", reached},
          {"robots_reached_goals", robots_reached},
          {"goal_distance", dist},
          {"step_time_ms", time_stats(all)},
          {"warm_step_time_ms", time_stats(warm)},
          {"cold_step_time_ms", time_stats(cold)},
          {"iterations", time_stats(iters)},
          {"converged_steps", run.converged_steps},
          {"flagged_steps", run.flagged_steps},
          {"flagged_causes", flagged_causes(run)},
          {"previous_plan_steps", run.previous_plan_steps},
          {"decentralized", o.decentralized},
          {"observation_noise", o.observation_noise},
          {"max_plan_drift", run.max_plan_drift}};
}

nlohmann::json run_json(const Scenario& sc, const MpcRunOptions& o, const MpcRun& run) {
  const Game& g = sc.game;
  nlohmann::json j = summary_json(sc, o, run);
  j["kind"] = "mpc";
  j["status"] = fmt::format("receding horizon, {} steps", run.steps.size());
  double radius = 0.0;
  nlohmann::json rods = nlohmann::json::array();
  for (const auto& c : g.constraints) {
    if (c.kind == SharedConstraint::Kind::CylinderClearance || c.kind == SharedConstraint::Kind::MinDistance)
      radius = std::max(radius, c.kind == SharedConstraint::Kind::CylinderClearance ? 2 * c.distance : c.distance);
    if (c.kind == SharedConstraint::Kind::DistanceEquality) rods.push_back(c.agents);
  }
  j["rods"] = rods;
  j["collision_distance"] = radius;
  const auto xoff = g.state_offsets(), uoff = g.control_offsets();
  nlohmann::json agents = nlohmann::json::array();
  for (int i = 0; i < g.num_agents(); ++i) {
    const Agent& a = g.agents[static_cast<size_t>(i)];
    const int n = a.dynamics->state_dim(), m = a.dynamics->control_dim();
    bool person = false;
    for (const auto& p : o.people) person = person || p.agent == i;
    double cylinder = 0.0;  // drawn radius: a person's cylinder, none for robots
    for (const auto& c : g.constraints)
      if (c.kind == SharedConstraint::Kind::CylinderClearance && c.agents[1] == i) cylinder = std::max(cylinder, c.distance);
    Vec goal = a.cost.reference.col(0);
    for (const auto& c : o.goal_changes)
      if (c.agent == i) goal = c.goal;
    nlohmann::json ag = {{"name", a.name},
                         {"person", person},
                         {"radius", person ? cylinder : 0.0},
                         {"position_indices", a.dynamics->position_indices()},
                         {"goal", std::vector<double>(goal.data(), goal.data() + goal.size())},
                         {"states", matrix_json(run.executed.X.middleRows(xoff[static_cast<size_t>(i)], n).transpose())},
                         {"controls", matrix_json(run.executed.U.middleRows(uoff[static_cast<size_t>(i)], m).transpose())}};
    agents.push_back(ag);
  }
  j["agents"] = agents;
  nlohmann::json steps = nlohmann::json::array();
  for (const auto& s : run.steps) {
    // The plan's positions, per agent: (H+1) x |position|.
    nlohmann::json plan = nlohmann::json::array();
    for (int i = 0; i < g.num_agents(); ++i) {
      const auto& pos = g.agents[static_cast<size_t>(i)].dynamics->position_indices();
      nlohmann::json rows = nlohmann::json::array();
      for (int k = 0; k < s.plan_positions.cols(); ++k) {
        nlohmann::json row = nlohmann::json::array();
        for (int p : pos) row.push_back(s.plan_positions(xoff[static_cast<size_t>(i)] + p, k));
        rows.push_back(row);
      }
      plan.push_back(rows);
    }
    nlohmann::json e = {{"step", s.step},
                        {"status", to_string(s.plan.status)},
                        {"iterations", s.plan.iterations},
                        {"solve_time_ms", s.plan.solve_time_ms},
                        {"warm_started", s.plan.warm_started},
                        {"flagged", s.plan.flagged},
                        {"used_previous_plan", s.plan.used_previous_plan},
                        {"projected", s.plan.projected},
                        {"plan_max_violation", finite_or_null(s.plan.max_violation)},
                        {"min_clearance", finite_or_null(s.min_clearance)},
                        {"min_clearance_between", finite_or_null(s.min_clearance_between)},
                        {"max_violation", finite_or_null(s.max_violation)},
                        {"rod_error", s.max_rod_error},
                        {"plan_drift", s.plan_drift},
                        {"plan", plan}};
    if (s.cold) e["cold"] = {{"status", to_string(s.cold->status)}, {"iterations", s.cold->iterations},
                             {"solve_time_ms", s.cold->solve_time_ms}};
    steps.push_back(e);
  }
  j["step_log"] = steps;
  return j;
}

// --runs K: K runs with the people's starts and goals drawn at random, every step of every run
// in the time statistics (the mean and the tail, not only the nominal scene).
int run_many(const Scenario& sc, const MpcRunOptions& o, const MpcArgs& a) {
  nlohmann::json runs = nlohmann::json::array();
  std::vector<double> times, warm;
  int safe_runs = 0, reached_runs = 0, flagged = 0, steps = 0;
  nlohmann::json causes = nlohmann::json::object();
  double worst_clearance = INFINITY, worst_between = INFINITY, worst_violation = 0.0, worst_rod = 0.0;
  std::optional<ProgressLine> progress(std::in_place);  // cleared before the report
  MpcRunOptions each = o;
  for (int r = 0; r < a.runs; ++r) {
    const Game g = perturbed_people(sc.game, o, a.spread, a.seed + 7919u * static_cast<unsigned>(r));
    each.on_step = [&progress, r, runs = a.runs](int done, int steps) {
      progress->show(fmt::format("run {} of {}, step {} of {}", r + 1, runs, done, steps));
    };
    const MpcRun run = run_receding_horizon(g, each);
    Scenario one = sc;
    one.game = g;
    nlohmann::json s = summary_json(one, o, run);
    s["run"] = r;
    runs.push_back(s);
    for (const auto& st : run.steps) {
      times.push_back(st.plan.solve_time_ms);
      if (st.plan.warm_started) warm.push_back(st.plan.solve_time_ms);
    }
    safe_runs += run_safe(run);
    reached_runs += s["robots_reached_goals"].get<bool>();
    flagged += run.flagged_steps;
    add_causes(causes, s["flagged_causes"]);
    steps += static_cast<int>(run.steps.size());
    worst_clearance = std::min(worst_clearance, run.min_clearance);
    worst_between = std::min(worst_between, run.min_clearance_between);
    worst_violation = std::max(worst_violation, run.max_violation);
    worst_rod = std::max(worst_rod, run.max_rod_error);
  }
  progress.reset();
  nlohmann::json j = {{"scenario", sc.source},
                      {"backend", to_string(o.planner.backend)},
                      {"runs", a.runs},
                      {"spread", a.spread},
                      {"safe_runs", safe_runs},
                      {"reached_runs", reached_runs},
                      {"flagged_steps", flagged},
                      {"flagged_causes", causes},
                      {"steps", steps},
                      {"min_clearance", finite_or_null(worst_clearance)},
                      {"min_clearance_between_steps", finite_or_null(worst_between)},
                      {"max_violation", finite_or_null(worst_violation)},
                      {"max_rod_error", worst_rod},
                      {"step_time_ms", time_stats(times)},
                      {"warm_step_time_ms", time_stats(warm)},
                      {"per_run", runs}};
  if (!a.out.empty()) write_file_atomically(a.out, j.dump(1) + "\n");
  if (a.json) {
    nlohmann::json brief = j;
    brief.erase("per_run");
    fmt::print("{}\n", brief.dump(2));
  } else {
    fmt::print("gameplan mpc: {} ({}), {} runs, people's starts and goals within +-{} m\n", sc.game.name, sc.source,
               a.runs, a.spread);
    auto value = [](const nlohmann::json& v) { return v.is_number() ? v.get<double>() : NAN; };
    for (const auto& r : runs)
      fmt::print("  run {:>3}: clearance {:>8.4f} m ({:.4f} between steps), violation {:.1e}, robots {}, median {:.3f} ms, "
                 "max {:.2f} ms, {} flagged{}\n",
                 r["run"].get<int>(), value(r["min_clearance"]), value(r["min_clearance_between_steps"]),
                 value(r["max_violation"]),
                 r["robots_reached_goals"].get<bool>() ? "arrived" : "NOT arrived",
                 r["step_time_ms"]["median"].get<double>(), r["step_time_ms"]["max"].get<double>(),
                 r["flagged_steps"].get<int>(), describe_causes(r["flagged_causes"]));
    const auto& st = j["step_time_ms"];
    fmt::print("  {} of {} runs safe, {} with every robot at its goal; {} of {} steps flagged{}\n", safe_runs, a.runs,
               reached_runs, flagged, steps, describe_causes(causes));
    fmt::print("  worst clearance {:.4f} m at the steps, {:.4f} m between them (the motion interpolated); worst rod "
               "error {:.1e} m\n", worst_clearance, worst_between, worst_rod);
    fmt::print("  solve time / step over all runs: mean {:.3f} ms, median {:.3f}, p90 {:.3f}, max {:.3f}\n",
               st["mean"].get<double>(), st["median"].get<double>(), st["p90"].get<double>(), st["max"].get<double>());
  }
  return safe_runs == a.runs && reached_runs == a.runs ? kOk : kResultFailed;
}

int run_mpc(const MpcArgs& a) {
  if (!a.out.empty()) check_output_path(a.out, "--out", {".json"});
  if (!a.plot.empty()) check_output_path(a.plot, "--plot", kFigureExtensions);
  if (!a.gif.empty()) check_output_path(a.gif, "--gif", {".gif"});
  const Scenario sc = load_scenario_warned(a.scenario);
  if (a.episodes > 0 || sc.mpc.replay) {
    if (a.runs > 1 || a.spread > 0 || a.decentralized || a.cold)
      throw UsageError("among recorded people (mpc.people: {replay: ...}) the run is --episodes K [--seed S]; "
                       "--runs, --spread, --decentralized and --cold apply to the file's own people");
    return run_replay_episodes(sc, {a.scenario, a.out, a.backend, a.plot, a.gif, std::max(a.episodes, 1), a.steps,
                                    a.seed, a.time_budget_ms, a.json});
  }
  MpcRunOptions o = mpc_run_options(sc);
  if (a.steps > 0) o.steps = a.steps;
  if (!a.backend.empty()) o.planner.backend = a.backend == "ipopt" ? OcpBackend::Ipopt : OcpBackend::Altro;
  if (a.time_budget_ms >= 0) o.planner.time_budget_ms = o.planner.ipopt_time_budget_ms = a.time_budget_ms;
  o.measure_cold = a.cold;
  o.decentralized = a.decentralized;
  o.observation_noise = a.noise;
  o.seed = a.seed;
  for (const auto& c : o.goal_changes)
    if (c.step >= o.steps) throw UsageError(fmt::format("a goal change is at step {}, past --steps {}", c.step, o.steps));
  if (a.runs > 1 || a.spread > 0) {
    if (!a.plot.empty() || !a.gif.empty())
      throw UsageError("--plot and --gif draw one run: leave out --runs and --spread");
    return run_many(sc, o, a);
  }
  std::optional<ProgressLine> progress(std::in_place);
  o.on_step = [&progress](int done, int steps) { progress->show(fmt::format("step {} of {}", done, steps)); };
  const MpcRun run = run_receding_horizon(sc.game, o);
  progress.reset();
  const nlohmann::json summary = summary_json(sc, o, run);
  std::string full;
  if (!a.out.empty() || !a.plot.empty() || !a.gif.empty()) full = run_json(sc, o, run).dump(1) + "\n";
  if (!a.out.empty()) write_file_atomically(a.out, full);
  if (!a.plot.empty() || !a.gif.empty()) {
    // The script always draws the figure; a --gif without --plot draws it to a temporary file.
    const std::string figure = a.plot.empty() ? temporary_path(".png") : a.plot;
    std::vector<std::string> extra;
    if (!a.gif.empty()) extra = {"--gif", a.gif};
    try {
      plot_from_json("trajectories", a.out, full, figure, extra);
    } catch (...) {
      if (a.plot.empty()) std::remove(figure.c_str());
      throw;
    }
    if (a.plot.empty()) std::remove(figure.c_str());
  }
  const bool safe = run_safe(run);
  const bool reached = summary["robots_reached_goals"].get<bool>();
  if (a.json) {
    fmt::print("{}\n", summary.dump(2));
  } else {
    const auto& st = summary["step_time_ms"];
    fmt::print("gameplan mpc: {} ({})\n", sc.game.name, sc.source);
    fmt::print("  {:<22}{} ({} steps of {} s, horizon {} steps){}\n", "backend", to_string(o.planner.backend),
               run.steps.size(), sc.game.dt, sc.game.horizon,
               o.decentralized ? fmt::format(", decentralised: one copy per robot, noise {} m", o.observation_noise) : "");
    fmt::print("  {:<22}mean {:.3f} ms, median {:.3f}, p90 {:.3f}, max {:.3f}\n", "solve time / step",
               st["mean"].get<double>(), st["median"].get<double>(), st["p90"].get<double>(), st["max"].get<double>());
    if (!summary["cold_step_time_ms"].is_null())
      fmt::print("  {:<22}mean {:.3f} ms, median {:.3f}, max {:.3f} (same states, not applied)\n", "cold solve / step",
                 summary["cold_step_time_ms"]["mean"].get<double>(), summary["cold_step_time_ms"]["median"].get<double>(),
                 summary["cold_step_time_ms"]["max"].get<double>());
    fmt::print("  {:<22}{} converged, {} flagged{}, {} used the previous plan\n", "solves", run.converged_steps,
               run.flagged_steps, describe_causes(summary["flagged_causes"]), run.previous_plan_steps);
    // A clearance over no pair is +inf: say so rather than print "inf m".
    const auto clearance = [](const char* label, double v, const char* meaning, const char* none) {
      if (std::isfinite(v))
        fmt::print("  {:<22}{:.4f} m ({})\n", label, v, meaning);
      else
        fmt::print("  {:<22}none ({})\n", label, none);
    };
    clearance("min clearance", run.min_clearance, "distance beyond the required clearance; < 0 is a collision",
              "no collision constraint with a robot in it");
    clearance("between steps", run.min_clearance_between, "the same along the motion between steps, interpolated",
              "no collision constraint with a robot in it");
    clearance("people min clearance", run.people_min_clearance,
              "the world's people among themselves; not the planner's to keep", "fewer than two people: no pair");
    const bool rods = std::any_of(sc.game.constraints.begin(), sc.game.constraints.end(), [](const SharedConstraint& c) {
      return c.kind == SharedConstraint::Kind::DistanceEquality;
    });
    if (rods) fmt::print("  {:<22}{:.2e} m\n", "max rod error", run.max_rod_error);
    fmt::print("  {:<22}{:.2e} (the robots' constraints, in the world)\n", "max violation", run.max_violation);
    if (o.decentralized) fmt::print("  {:<22}{:.4f} m\n", "max plan drift", run.max_plan_drift);
    for (int i = 0; i < sc.game.num_agents(); ++i)
      fmt::print("  {:<22}{} ({:.3f} m from its goal)\n", "goal " + sc.game.agents[static_cast<size_t>(i)].name,
                 run.reached_goal[static_cast<size_t>(i)] ? "reached" : "NOT reached",
                 run.goal_distance[static_cast<size_t>(i)]);
    if (!safe) fmt::print("\nA constraint was violated or a collision happened during the run.\n");
    if (!reached) fmt::print("\nNot every robot reached its goal within {} steps.\n", run.steps.size());
  }
  return safe && reached ? kOk : kResultFailed;
}

}  // namespace

void register_mpc(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<MpcArgs>();
  CLI::App* c = app.add_subcommand(
      "mpc", "Receding-horizon planning: solve the potential game over the horizon at every step, apply the "
             "first control, let the world (people by a social-force model) move, repeat.");
  c->add_option("scenario", args->scenario, "scenario file (YAML) with an mpc: section")->required()
      ->check(CLI::ExistingFile);
  c->add_option("--steps", args->steps, "world steps (default: mpc.steps)")->check(CLI::Range(1, 100000));
  c->add_option("--backend", args->backend, "altro or ipopt (default: mpc.backend)")
      ->check(CLI::IsMember({"altro", "ipopt"}));
  c->add_option("--time-budget", args->time_budget_ms, "per-solve budget in ms, 0 = none, for either backend (default: mpc.time_budget_ms, "
                "mpc.ipopt_time_budget_ms for IPOPT)")
      ->check(non_negative("a number of milliseconds"));
  c->add_option("--out,-o", args->out, "write the run (JSON): executed trajectories, every step's plan and log");
  c->add_option("--plot", args->plot, "draw the executed run (PNG); with --episodes, the first episode");
  c->add_option("--gif", args->gif, "animate the run (GIF); with --episodes, the first episode: the people, the robot, "
                                    "its plan and the predictions");
  c->add_flag("--json", args->json, "print the summary as one JSON object");
  c->add_flag("--cold", args->cold, "also solve every step from a cold start (not applied) and report its time");
  c->add_flag("--decentralized", args->decentralized,
              "every robot plans with its own copy of the problem from what it observes");
  c->add_option("--noise", args->noise, "decentralised: std (m) of each robot's observation of the others' positions")
      ->check(non_negative("a number of metres"));
  c->add_option("--seed", args->seed, "seed of the observation noise and of the random scenes");
  c->add_option("--runs", args->runs, "runs with the people's starts and goals drawn at random (with --spread)")
      ->check(CLI::Range(1, 100000));
  c->add_option("--spread", args->spread, "people's starts and goals moved within +-spread m (horizontally)")
      ->check(non_negative("a number of metres"));
  c->add_option("--episodes", args->episodes, "among recorded people (mpc.people: {replay: ...}): episodes, each from "
                                              "a random frame with the robots' start and goal on opposite sides of the scene")
      ->check(CLI::Range(1, 100000));
  c->callback([args, &exit_code] { exit_code = run_mpc(*args); });
}

}  // namespace gameplan::cli
