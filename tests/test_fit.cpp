// Fits of a game's parameters to observed trajectories (fit/fit, fit/scenario_fit): recovery
// of known parameters, identifiability, shared values and bounds, the observations' reader.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "gameplan/equilibrium.hpp"
#include "gameplan/fit/fit.hpp"
#include "gameplan/fit/scenario_fit.hpp"
#include "gameplan/fit/sensitivity.hpp"
#include "gameplan/fit/pedestrians.hpp"
#include "gameplan/io/observations.hpp"
#include "gameplan/io/tracks.hpp"
#include "gameplan/io/parameters.hpp"

namespace gameplan {
namespace {

std::string example(const std::string& name) { return std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + name; }

EquilibriumResult tight_solve(const Game& g) {
  EquilibriumOptions o;
  o.method = EquilibriumMethod::Potential;
  o.certify = false;
  o.solver.inner.gradient_tolerance = 1e-11;
  EquilibriumResult r = solve_equilibrium(g, o);
  r.trajectory = refine_equilibrium(g, r.trajectory, 3);
  return r;
}

/// Every agent's planar position at every step of the game's equilibrium.
std::vector<Observation> positions(const Game& g, const Trajectory& t) {
  std::vector<Observation> obs;
  const std::vector<int> off = g.state_offsets();
  for (int i = 0; i < g.num_agents(); ++i)
    for (int k = 0; k <= g.horizon; ++k)
      for (int e : g.agents[static_cast<size_t>(i)].dynamics->position_indices())
        obs.push_back({i, k, e, t.X(off[static_cast<size_t>(i)] + e, k)});
  return obs;
}

}  // namespace
}  // namespace gameplan

namespace gameplan {
namespace {

// The field's test of an inverse game: a game with known parameters solved, its positions
// observed, the parameters fitted from a start away from them.
TEST(Fit, RecoversTheTruthFromExactObservations) {
  const ScenarioDocument doc = ScenarioDocument::load(example("three_unicycles.yaml"));
  const std::vector<std::string> paths = {"agents.agent1.cost.goal.0", "agents.agent2.cost.R.1", "interactions.0.d_m"};
  const ParameterizedGame truth = parameterized_game(doc, paths);
  const Game g = truth.game(truth.values);
  const std::vector<Observation> obs = positions(g, tight_solve(g).trajectory);
  FitOptions o;
  for (const auto& p : paths) o.bounds.push_back(default_bounds(p));
  // From near the truth, and from far enough that a cold solve of the start passes the other
  // way (it stalled at 0.35 m before the fit started from the observations' own branch).
  for (const Vec& from : {Vec((Vec(3) << 0.2, 1.2, 1.9).finished()), Vec((Vec(3) << 0.4, 1.5, 1.7).finished())}) {
    ParameterizedGame start = truth;
    start.values = from;
    const FitResult f = fit_parameters(start, obs, o);
    EXPECT_EQ(f.status, SolveStatus::Converged) << f.message;
    for (int p = 0; p < 3; ++p)
      EXPECT_NEAR(f.values(p), truth.values(p), 1e-6 * std::max(1.0, std::abs(truth.values(p))))
          << paths[static_cast<size_t>(p)];
    EXPECT_LT(f.rms, 1e-7);
  }
}

// Agent 1's whole cost (its own terms and its caution c^1) scaled is the same game: the data
// cannot tell the scale, and the fit says so instead of giving the weights standard errors.
TEST(Fit, NamesParametersTheDataDoNotDetermine) {
  const ScenarioDocument doc = ScenarioDocument::load(example("three_unicycles.yaml"));
  const std::vector<std::string> paths = {"agents.agent1.cost.Q.0", "agents.agent1.cost.Q.1", "agents.agent1.cost.R.0",
                                          "agents.agent1.cost.R.1", "agents.agent1.cost.Q_terminal.0",
                                          "agents.agent1.cost.Q_terminal.1", "agents.agent1.cost.Q_terminal.3",
                                          "interactions.0.coefficients.agent1"};
  const ParameterizedGame family = parameterized_game(doc, paths);
  const Game g = family.game(family.values);
  const std::vector<Observation> obs = positions(g, tight_solve(g).trajectory);
  FitOptions o;
  for (const auto& p : paths) o.bounds.push_back(default_bounds(p));
  o.noise = 0.05;
  const FitResult f = fit_parameters(family, obs, o);
  EXPECT_LT(f.rms, 1e-6);
  for (const FitParameter& p : f.parameters) {
    EXPECT_FALSE(p.identifiable) << p.name;
    EXPECT_TRUE(std::isnan(p.standard_error)) << p.name;
  }
  // The same without the caution: the own terms alone are identified.
  const std::vector<std::string> own(paths.begin(), paths.begin() + 4);
  const ParameterizedGame some = parameterized_game(doc, own);
  FitOptions o2 = o;
  o2.bounds.resize(own.size());
  const FitResult f2 = fit_parameters(some, obs, o2);
  for (const FitParameter& p : f2.parameters) {
    EXPECT_TRUE(p.identifiable) << p.name;
    EXPECT_GT(p.standard_error, 0.0) << p.name;
  }
}

TEST(Fit, SharedValuesAndBoundsFromTheScenario) {
  std::string text = ScenarioDocument::load(example("three_unicycles.yaml")).text();
  text += "fit:\n  shared: [[agents.agent2.cost.R.1, agents.agent3.cost.R.1]]\n"
          "  parameters: [interactions.0.d_m]\n  bounds: {interactions.0.d_m: [0.5, 1.95]}\n";
  const ScenarioDocument doc(text, "shared");
  const Game g = doc.scenario().game;
  const std::vector<Observation> obs = positions(g, tight_solve(g).trajectory);
  ScenarioDocument start = doc;
  start.set("agents.agent2.cost.R.1", 1.3);
  start.set("agents.agent3.cost.R.1", 1.3);
  start.set("interactions.0.d_m", 1.8);
  const ScenarioFit f = fit_scenario(start, obs, {});
  ASSERT_EQ(f.groups.size(), 2u);
  EXPECT_EQ(f.groups[0].size(), 2u);
  // The shared weight is found (the truth 1); d_m stops at its bound below the truth 2.
  EXPECT_NEAR(f.result.values(0), 1.0, 0.05);
  EXPECT_DOUBLE_EQ(f.result.values(1), 1.95);
  EXPECT_TRUE(f.result.parameters[1].at_bound);
  const ScenarioDocument fitted(f.fitted_text, "fitted");
  EXPECT_EQ(fitted.get("agents.agent2.cost.R.1"), fitted.get("agents.agent3.cost.R.1"));
  EXPECT_EQ(fitted.get("interactions.0.d_m"), 1.95);
}

TEST(Observations, ReadsLongFormAndRefusesWhatDoesNotFit) {
  const Game g = load_scenario(example("three_unicycles.yaml")).game;
  const auto obs = read_observations_csv("agent,step,x,y,x3\nagent2,4,1.5,-2,0.7\nagent1,0,0,,\n", "o.csv", g);
  ASSERT_EQ(obs.size(), 4u);  // agent2: x, y, v; agent1: x (y and v empty)
  EXPECT_EQ(obs[0].agent, 1);
  EXPECT_EQ(obs[0].step, 4);
  EXPECT_EQ(obs[2].entry, 3);
  EXPECT_EQ(obs[2].value, 0.7);
  for (const char* bad : {"step,agent,x\n", "agent,step,x,q\nagent1,0,0,0\n", "agent,step,x\nagent1,-1,0\n",
                          "agent,step,x\nagent1,0\n", "agent,step,x9\nagent1,0,1\n", "agent,step,x\n"})
    EXPECT_THROW(read_observations_csv(bad, "o.csv", g), ScenarioError) << bad;
}

// Three walkers over 22 frames; the second misses a frame, the third leaves early: the windows
// hold whoever is present at the last observed step, and score only who is there throughout.
TEST(Tracks, WindowsOfTheProtocol) {
  std::string text;
  for (int f = 0; f < 22; ++f) {
    text += std::to_string(10 * f) + "\t1\t" + std::to_string(0.5 * f) + "\t0\n";
    if (f != 15) text += std::to_string(10 * f) + "\t2\t0\t" + std::to_string(0.4 * f) + "\n";
    if (f < 8) text += std::to_string(10 * f) + "\t3\t5\t5\n";
  }
  const Tracks t = read_eth_ucy(text, "t.txt");
  EXPECT_EQ(t.frame_step, 10);
  const std::vector<TrackWindow> w = track_windows(t, 8, 12);
  ASSERT_EQ(w.size(), 3u);  // windows starting at frames 0, 10, 20 (22 frames, 20 a window)
  EXPECT_EQ(w[0].pedestrians, (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(w[0].scored, (std::vector<bool>{true, false, false}));
  EXPECT_TRUE(std::isnan(w[0].positions[1](0, 15)));
  EXPECT_EQ(w[1].pedestrians, (std::vector<int>{1, 2}));  // the third is gone by frame 80
  EXPECT_THROW(read_eth_ucy("0 1 2\n", "bad.txt"), ScenarioError);
  EXPECT_THROW(read_eth_ucy("0 1 2 3\n0 1 4 5\n", "twice.txt"), ScenarioError);
  EXPECT_THROW(read_eth_ucy("0 1 nan 3\n", "nan.txt"), ScenarioError);

  // The window's game: without interaction its equilibrium is constant velocity; with it the
  // two walkers' paths (which cross) bend, and the game is an exact potential game.
  PedestrianModel m;
  m.coefficient = 0.0;
  EquilibriumOptions o;
  o.certify = false;
  Game g = window_game(m, w[0], 8, 12, 0.4);
  Mat U = Mat::Zero(g.joint_control_dim(), g.horizon);
  U.setConstant(-0.1);
  o.initial_controls = U;
  o.solver.inner.gradient_floor = 1e-6;
  EquilibriumResult r = solve_equilibrium(g, o);
  ASSERT_EQ(r.status, SolveStatus::Converged);
  for (int k = 0; k <= 12; ++k) EXPECT_NEAR(r.trajectory.X(0, k), 3.5 + 0.5 * k, 1e-6);
  m.coefficient = 10.0;
  g = window_game(m, w[0], 8, 12, 0.4);
  EXPECT_EQ(g.interactions.size(), 3u);
  EXPECT_TRUE(analyze_potential(g).is_potential);
}


/// Pedestrians walking at constant velocity before the window's last observed step (observe 8,
/// dt 0.4): per pedestrian its position at that step and its velocity.
TrackWindow walking(const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>& walkers) {
  TrackWindow w;
  for (size_t i = 0; i < walkers.size(); ++i) {
    const auto& [p, v] = walkers[i];
    Mat P(2, 20);
    for (int k = 0; k < 20; ++k) P.col(k) = p + (k - 7) * 0.4 * v;
    w.pedestrians.push_back(static_cast<int>(i));
    w.positions.push_back(P);
    w.scored.push_back(true);
  }
  return w;
}

/// The pedestrian model's numbers at `paths` as a family of window games.
ParameterizedGame window_family(const PedestrianModel& base, const std::vector<std::string>& paths, const TrackWindow& w) {
  ParameterizedGame f;
  f.names = paths;
  f.values.resize(static_cast<Eigen::Index>(paths.size()));
  for (size_t p = 0; p < paths.size(); ++p) f.values(static_cast<Eigen::Index>(p)) = base.get(paths[p]);
  f.game = [base, paths, w](const Vec& theta) {
    PedestrianModel m = base;
    for (size_t p = 0; p < paths.size(); ++p) m.set(paths[p], theta(static_cast<Eigen::Index>(p)));
    return window_game(m, w, 8, 12, 0.4);
  };
  return f;
}

// Double integrators with every position observed: the smoother reproduces the equilibrium
// exactly, so the KKT residual vanishes at the truth and the residual method recovers it.
TEST(Fit, ResidualMethodRecoversAFullyObservedGame) {
  const TrackWindow w = walking({{{0, 0}, {1.2, 0}}, {{6, 0.3}, {-1.2, 0}}});
  PedestrianModel truth;
  truth.path = 0.5;
  truth.coefficient = 8.0;
  truth.range = 1.5;
  const std::vector<std::string> paths = {"pedestrian_model.weights.path", "pedestrian_model.weights.terminal",
                                          "pedestrian_model.interaction.coefficient"};
  const ParameterizedGame family = window_family(truth, paths, w);
  const Game g = family.game(family.values);
  const EquilibriumResult eq = tight_solve(g);
  ASSERT_EQ(eq.status, SolveStatus::Converged);
  ASSERT_LT((eq.trajectory.X.block(0, 0, 2, 13) - eq.trajectory.X.block(4, 0, 2, 13)).colwise().norm().minCoeff(), 1.5)
      << "the walkers must come within the range";
  ParameterizedGame start = family;
  start.values << 0.7, 1.3, 5.0;
  FitOptions o;
  o.method = FitMethod::Residual;
  o.bounds.assign(paths.size(), {0.0, std::nan("")});
  const FitResult f = fit_parameters(start, positions(g, eq.trajectory), o);
  EXPECT_EQ(f.status, SolveStatus::Converged) << f.message;
  for (int p = 0; p < 3; ++p) EXPECT_NEAR(f.values(p), family.values(p), 1e-4 * family.values(p)) << paths[static_cast<size_t>(p)];
  EXPECT_LT(f.rms, 1e-4);  // the equilibrium at the answer against the observations (m)
  EXPECT_EQ(f.solves, 1);

  // Every weight fitted: the whole cost's scale is free, and the method says so.
  const std::vector<std::string> weights(PedestrianModel::paths().begin(), PedestrianModel::paths().begin() + 5);
  const ParameterizedGame every = window_family(truth, weights, w);  // the four weights and c
  FitOptions all = o;
  all.bounds.assign(weights.size(), {0.0, std::nan("")});
  try {
    (void)fit_parameters(every, positions(g, eq.trajectory), all);
    ADD_FAILURE() << "a fit of every cost weight by the KKT residual must be refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("scale"), std::string::npos) << e.what();
  }
}

// A window solved component by component is the whole window's equilibrium: two pairs far
// apart, each pair passing head-on, and a walker alone.
TEST(Predict, ComponentsGiveTheWholeWindowsEquilibrium) {
  const TrackWindow w = walking({{{0, 0}, {1.2, 0}},
                                 {{6, 0.3}, {-1.2, 0}},
                                 {{0, 20}, {1.0, 0}},
                                 {{5, 20.2}, {-1.0, 0}},
                                 {{-30, -30}, {0, 1.3}}});
  PedestrianModel m;
  const WindowPrediction split = predict_window(m, w, 8, 12, 0.4);
  ASSERT_TRUE(split.ok);
  EXPECT_EQ(split.components, 3);
  EXPECT_EQ(split.solves, 2);
  EXPECT_EQ(split.largest, 2);
  const Game g = window_game(m, w, 8, 12, 0.4);
  const EquilibriumResult whole = tight_solve(g);
  ASSERT_EQ(whole.status, SolveStatus::Converged);
  const std::vector<int> off = g.state_offsets();
  for (size_t i = 0; i < 5; ++i)
    EXPECT_LT((split.positions[i] - whole.trajectory.X.block(off[i], 1, 2, 12)).cwiseAbs().maxCoeff(), 1e-4) << i;
  EXPECT_GT((split.positions[0] - w.positions[0].rightCols(12)).cwiseAbs().maxCoeff(), 0.05) << "the pair must bend";

  // The best of several equilibria: the pairs may pass on either side.
  const WindowPrediction several = predict_window(m, w, 8, 12, 0.4, {}, 4);
  ASSERT_TRUE(several.ok);
  EXPECT_GE(several.alternatives[0].size(), 1u);
  EXPECT_TRUE(several.alternatives[4].empty());  // alone: one equilibrium
}

}  // namespace
}  // namespace gameplan
