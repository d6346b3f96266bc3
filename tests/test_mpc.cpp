// Receding-horizon planning: the paper's experiment run end to end with both backends, goal
// changes, time budgets, and decentralised copies of the problem.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "gameplan/io/scenario.hpp"
#include "gameplan/mpc/receding_horizon.hpp"

using namespace gameplan;

namespace {

Scenario experiment() {
  return load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/quadrotors_rod_humans.yaml");
}

// The example's options without its time budget: what a test asserts must not depend on how
// fast (or loaded) the machine is.
MpcRunOptions untimed(const Scenario& sc) {
  MpcRunOptions o = mpc_run_options(sc);
  o.planner.time_budget_ms = 0.0;
  o.planner.ipopt_time_budget_ms = 0.0;  // IPOPT's own budget (the examples': 100 ms) too
  return o;
}

void expect_safe_and_arrived(const Scenario& sc, const MpcRun& run) {
  EXPECT_GE(run.min_clearance, -1e-6) << "a robot collided";
  EXPECT_GE(run.min_clearance_between, -1e-6) << "a robot collided between two steps";
  EXPECT_LE(run.min_clearance_between, run.min_clearance);
  EXPECT_LE(run.max_violation, 1e-6);
  EXPECT_LE(run.max_rod_error, 1e-6);
  for (int i = 0; i < 2; ++i)
    EXPECT_TRUE(run.reached_goal[static_cast<size_t>(i)])
        << sc.game.agents[static_cast<size_t>(i)].name << " is " << run.goal_distance[static_cast<size_t>(i)] << " m from its goal";
  // A step is flagged exactly when its solve did not converge to a feasible plan.
  for (const auto& s : run.steps) {
    const bool good = s.plan.status == SolveStatus::Converged && s.plan.max_violation <= 1e-6;
    if (!s.plan.used_previous_plan) {
      EXPECT_EQ(s.plan.flagged, !good) << "step " << s.step;
    } else {
      EXPECT_TRUE(s.plan.flagged);
    }
  }
}

}  // namespace

TEST(Mpc, TheExperimentIsSafeAndBothDronesArriveWithEitherBackend) {
  const Scenario sc = experiment();
  for (OcpBackend b : {OcpBackend::Altro, OcpBackend::Ipopt}) {
    MpcRunOptions o = untimed(sc);
    o.planner.backend = b;
    const MpcRun run = run_receding_horizon(sc.game, o);
    SCOPED_TRACE(to_string(b));
    ASSERT_EQ(static_cast<int>(run.steps.size()), o.steps);
    expect_safe_and_arrived(sc, run);
    EXPECT_GE(run.converged_steps, o.steps * 9 / 10) << run.flagged_steps << " flagged";
    // The plans were warm-started after the first step.
    EXPECT_FALSE(run.steps[0].plan.warm_started);
    EXPECT_TRUE(run.steps[1].plan.warm_started);
    // The people moved by their own model, not by the plan: the world differs from prediction.
    double surprise = 0.0;
    const int p = sc.game.state_offsets()[2];
    for (size_t s = 0; s + 1 < run.steps.size(); ++s)
      surprise = std::max(surprise, std::abs(run.steps[s].plan_positions(p, 1) - run.executed.X(p, static_cast<int>(s) + 1)));
    EXPECT_GT(surprise, 1e-3);
  }
}

TEST(Mpc, AGoalChangedMidRunIsReachedWithoutRebuildingTheProblem) {
  const Scenario sc = experiment();
  MpcRunOptions o = untimed(sc);
  o.steps = 150;
  Vec g1(6), g2(6);
  g1 << 1.5, 1.25, 1.2, 0, 0, 0;  // the pair turns north and climbs: the rod stays 0.5 m
  g2 << 1.5, 1.75, 1.2, 0, 0, 0;
  o.goal_changes = {{40, 0, g1}, {40, 1, g2}};
  const MpcRun run = run_receding_horizon(sc.game, o);
  expect_safe_and_arrived(sc, run);
  const Vec end = run.executed.X.col(o.steps);
  EXPECT_NEAR(end(0), 1.5, 0.1);
  EXPECT_NEAR(end(7), 1.75, 0.1);
  EXPECT_NEAR(end(2), 1.2, 0.1);
}

TEST(Mpc, ABudgetTooSmallIsFlaggedNeverSilent) {
  const Scenario sc = experiment();
  MpcRunOptions o = mpc_run_options(sc);
  o.steps = 10;
  o.planner.time_budget_ms = 1e-3;
  std::vector<int> reported;  // the progress display's calls: one per step, in order
  o.on_step = [&](int done, int steps) {
    EXPECT_EQ(steps, 10);
    reported.push_back(done);
  };
  const MpcRun run = run_receding_horizon(sc.game, o);
  EXPECT_EQ(reported, (std::vector<int>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10}));
  int limited = 0;
  for (const auto& s : run.steps) {
    limited += s.plan.status == SolveStatus::TimeLimit;
    if (s.plan.status != SolveStatus::Converged) {
      EXPECT_TRUE(s.plan.flagged) << "step " << s.step;
    }
  }
  EXPECT_GT(limited, 0);
  EXPECT_EQ(run.flagged_steps, static_cast<int>(std::count_if(run.steps.begin(), run.steps.end(),
                                                              [](const auto& s) { return s.plan.flagged; })));
}

// Issue 22, item 3: the random scene (people's starts and goals within +-1 m, seed 23758) with
// the people's own constraints hard in the prediction, where one step ends with its constraints
// not satisfied; the executed rod was then 1.8e-6 m off (before the projection). The flagged
// plan projected onto the rod's equality keeps it within 1e-8 (measured 9.5e-9 at worst: the
// converged steps' own tolerance).
TEST(Mpc, AFlaggedStepStillKeepsTheRod) {
  const Scenario sc = experiment();
  MpcRunOptions o = untimed(sc);
  o.planner.predicted_agents.assign(static_cast<size_t>(sc.game.num_agents()), false);
  const MpcRun run = run_receding_horizon(perturbed_people(sc.game, o, 1.0, 23758), o);
  int projected = 0;
  for (const auto& s : run.steps) {
    projected += s.plan.projected;
    if (s.plan.projected) {
      EXPECT_TRUE(s.plan.flagged) << "step " << s.step << ": only a flagged plan is projected";
    }
    EXPECT_LE(s.max_rod_error, 1e-8) << "step " << s.step << " (" << to_string(s.plan.status) << ")";
  }
  EXPECT_GE(projected, 1);
  EXPECT_GE(run.min_clearance, 0.0);
}

// Issue 22, item 4: two agents that cross the same point in the middle of one step are 1.41 m
// apart at both ends of it; along the interpolated motion they meet.
TEST(Mpc, TheClearanceBetweenStepsSeesAMeetingInsideAStep) {
  const Game g = parse_scenario(R"(
horizon: 5
dt: 0.1
agents:
  - {name: a, dynamics: {type: single_integrator, dimension: 2}, initial_state: [-1, 0], cost: {goal: [1, 0], R: 1, Q_terminal: 1}}
  - {name: b, dynamics: {type: single_integrator, dimension: 2}, initial_state: [0, -1], cost: {goal: [0, 1], R: 1, Q_terminal: 1}}
constraints:
  - {type: min_distance, distance: 0.3}
)", "crossing inside a step").game;
  Vec x0(4), x1(4);
  x0 << -1, 0, 0, -1;
  x1 << 1, 0, 0, 1;
  EXPECT_NEAR(min_clearance(g, x0), std::sqrt(2.0) - 0.3, 1e-12);
  EXPECT_NEAR(min_clearance(g, x1), std::sqrt(2.0) - 0.3, 1e-12);
  EXPECT_NEAR(min_clearance_between(g, x0, x1), -0.3, 1e-6);
  // b half as fast: the closest approach, inside the step, stays clear.
  x1 << 1, 0, 0, 0;
  const double closest = std::sqrt(0.2) - 0.3;  // |(-1 + 2t, 0) - (0, -1 + t)|^2 = 5t^2 - 6t + 2: least at t = 0.6
  EXPECT_NEAR(min_clearance_between(g, x0, x1), closest, 1e-6);
  EXPECT_LT(min_clearance_between(g, x0, x1), std::min(min_clearance(g, x0), min_clearance(g, x1)));
  // The people's cylinders in the quadrotor scene: a drone that flies through one inside a step.
  const Scenario sc = experiment();
  Vec y0 = sc.game.joint_initial_state(), y1 = y0;
  const auto off = sc.game.state_offsets();
  const double px = y0(off[2]), py = y0(off[2] + 1);
  y0(off[0]) = px - 1.0;
  y1(off[0]) = px + 1.0;
  y0(off[0] + 1) = y1(off[0] + 1) = py;
  y0(off[0] + 2) = y1(off[0] + 2) = y0(off[2] + 2);  // at the person's height
  std::vector<bool> robots = {true, true, false, false};
  EXPECT_GT(min_clearance(sc.game, y0, robots), -1e-9);
  EXPECT_NEAR(min_clearance_between(sc.game, y0, y1, robots), -0.6324555, 1e-6);
}

// Every robot holding its own copy of the problem, started from the same information, makes the
// same plan as the others and as one central planner; with noisy observations the copies drift.
TEST(Mpc, DecentralisedCopiesAgreeExactlyAndDriftWithNoise) {
  const Scenario sc = experiment();
  MpcRunOptions central = untimed(sc);
  central.steps = 40;
  MpcRunOptions copies = central;
  copies.decentralized = true;
  const MpcRun a = run_receding_horizon(sc.game, central);
  const MpcRun b = run_receding_horizon(sc.game, copies);
  EXPECT_EQ(b.max_plan_drift, 0.0);
  EXPECT_EQ((a.executed.X - b.executed.X).cwiseAbs().maxCoeff(), 0.0);
  copies.observation_noise = 0.02;
  const MpcRun c = run_receding_horizon(sc.game, copies);
  EXPECT_GT(c.max_plan_drift, 0.0);
  EXPECT_TRUE(std::isfinite(c.max_plan_drift));
  // Each drone executes its own copy's plan: the rod is no longer held exactly.
  EXPECT_GT(c.max_rod_error, 0.0);
}

TEST(Mpc, PlannerChecksItsInputs) {
  const Scenario sc = experiment();
  // Each backend its budget: the example gives IPOPT one control period.
  EXPECT_EQ(mpc_run_options(sc).planner.time_budget_ms, 20.0);
  EXPECT_EQ(mpc_run_options(sc).planner.ipopt_time_budget_ms, 100.0);
  MpcOptions o;
  EXPECT_THROW(RecedingHorizonPlanner(sc.game, [] { MpcOptions m; m.reference_speed = {1.0}; return m; }()),
               std::invalid_argument);
  RecedingHorizonPlanner p(sc.game, o);
  EXPECT_THROW(p.solve(Vec::Zero(3), 0), std::invalid_argument);
  Vec bad = sc.game.joint_initial_state();
  bad(0) = NAN;
  EXPECT_THROW(p.solve(bad, 0), std::invalid_argument);
  EXPECT_THROW(p.set_goal(0, Vec::Zero(2), sc.game.joint_initial_state(), 0), std::invalid_argument);
  const std::string head = "horizon: 3\ndt: 0.1\nagents:\n"
                           "  - {name: a, dynamics: {type: single_integrator, dimension: 2}, initial_state: [0, 0], cost: {goal: [1, 0], Q: 1, R: 1}}\n";
  for (const auto& [bad_mpc, key] : std::vector<std::pair<std::string, std::string>>{
           {"mpc: {people: [{agent: nobody}]}\n", "mpc.people[0].agent"},
           {"mpc: {steps: 0}\n", "mpc.steps"},
           {"mpc: {backend: cplex}\n", "mpc.backend"},
           {"mpc: {reference_speed: {a: -1}}\n", "mpc.reference_speed.a"},
           {"mpc: {goal_changes: [{step: 2, agent: a, goal: [1]}]}\n", "mpc.goal_changes[0].goal"},
           {"mpc: {ipopt_time_budget_ms: -5}\n", "mpc.ipopt_time_budget_ms"},
           {"mpc: {stepz: 3}\n", "stepz"}}) {
    try {
      parse_scenario(head + bad_mpc, "t.yaml");
      ADD_FAILURE() << "accepted: " << bad_mpc;
    } catch (const ScenarioError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
}

// Issue 22, item 2: the people's constraints among themselves are predictions, soft in the plan.
// In the three-walker scene with the people moved (seed 55434) the world's people come closer
// than the 0.6 m the prediction keeps between them: with those constraints hard the plans end
// with their constraints not satisfied; soft, every step converges and the drones keep clear,
// with either backend.
// Where the prediction can keep them (the rod scene as shipped) the plans are the hard ones.
TEST(Mpc, ThePeoplesOwnConstraintsAreSoftPredictions) {
  const Scenario three = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/quadrotors_rod_three_people.yaml");
  MpcRunOptions o = untimed(three);
  const Game scene = perturbed_people(three.game, o, 1.0, 55434);
  MpcRunOptions hard = o;
  hard.planner.predicted_agents.assign(static_cast<size_t>(scene.num_agents()), false);
  auto unsatisfied = [](const MpcRun& run) {
    return std::count_if(run.steps.begin(), run.steps.end(),
                         [](const MpcStepRecord& s) { return s.plan.status == SolveStatus::ConstraintsNotSatisfied; });
  };
  const MpcRun soft_run = run_receding_horizon(scene, o), hard_run = run_receding_horizon(scene, hard);
  EXPECT_GT(unsatisfied(hard_run), 0) << "the scene no longer tests what it should";
  EXPECT_EQ(unsatisfied(soft_run), 0);
  EXPECT_EQ(soft_run.flagged_steps, 0);
  expect_safe_and_arrived(three, soft_run);

  // IPOPT on the same scene, up to the people's meeting (hard: steps 26-35 not satisfied), where
  // the soft rows are slack variables.
  MpcRunOptions ipopt = o, ipopt_hard = hard;
  ipopt.planner.backend = ipopt_hard.planner.backend = OcpBackend::Ipopt;
  ipopt.steps = ipopt_hard.steps = 45;
  const MpcRun ipopt_soft_run = run_receding_horizon(scene, ipopt), ipopt_hard_run = run_receding_horizon(scene, ipopt_hard);
  EXPECT_GT(unsatisfied(ipopt_hard_run), 0) << "the scene no longer tests IPOPT's soft predictions";
  EXPECT_EQ(unsatisfied(ipopt_soft_run), 0);
  EXPECT_EQ(ipopt_soft_run.flagged_steps, 0);
  EXPECT_GE(ipopt_soft_run.min_clearance_between, -1e-6);
  EXPECT_LE(ipopt_soft_run.max_rod_error, 1e-6);

  const Scenario sc = experiment();
  MpcRunOptions nominal = untimed(sc), nominal_hard = nominal;
  nominal_hard.planner.predicted_agents.assign(static_cast<size_t>(sc.game.num_agents()), false);
  const MpcRun a = run_receding_horizon(sc.game, nominal), b = run_receding_horizon(sc.game, nominal_hard);
  EXPECT_LT((a.executed.X - b.executed.X).cwiseAbs().maxCoeff(), 1e-6);
}
