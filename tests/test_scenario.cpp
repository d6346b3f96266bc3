// Scenario files: the shipped examples load, and bad input gets a message naming the key.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "gameplan/io/result.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/verify/lq_check.hpp"

using namespace gameplan;

namespace {

const char* kBase = R"(
horizon: 10
dt: 0.1
agents:
  - name: a
    dynamics: {type: unicycle}
    initial_state: [0, 0, 0, 0]
    cost: {goal: [1, 0, 0, 0], Q: [1, 1, 0, 0], R: [1, 1]}
  - name: b
    dynamics: {type: unicycle}
    initial_state: [1, 1, 0, 0]
    cost: {goal: [0, 1, 0, 0], R: 2}
)";

std::string error_of(const std::string& text) {
  try {
    parse_scenario(text, "test.yaml");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}

void expect_error(const std::string& text, std::initializer_list<const char*> words) {
  const std::string e = error_of(text);
  ASSERT_FALSE(e.empty()) << "expected an error for:\n" << text;
  EXPECT_NE(e.find("test.yaml"), std::string::npos) << e;
  for (const char* w : words) EXPECT_NE(e.find(w), std::string::npos) << "'" << w << "' not in: " << e;
}

}  // namespace

TEST(Scenario, ShippedExamplesLoad) {
  for (const char* f : {"lq_game.yaml", "three_unicycles.yaml", "four_unicycles.yaml", "rod_transport.yaml",
                        "intersection.yaml", "crossing_not_potential.yaml", "intersection_not_potential.yaml",
                        "quadrotors_rod_humans.yaml", "quadrotors_rod_three_people.yaml"}) {
    const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + f);
    EXPECT_GT(sc.game.num_agents(), 1) << f;
  }
}

TEST(Scenario, LqExampleIsThePapersGame) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/lq_game.yaml");
  const Game paper = paper_lq_game(30);
  ASSERT_EQ(sc.game.joint_costs.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(sc.game.joint_costs[static_cast<size_t>(i)].Q, paper.joint_costs[static_cast<size_t>(i)].Q);
    EXPECT_EQ(sc.game.agents[static_cast<size_t>(i)].cost.R, paper.agents[static_cast<size_t>(i)].cost.R);
    EXPECT_EQ(sc.game.agents[static_cast<size_t>(i)].initial_state, paper.agents[static_cast<size_t>(i)].initial_state);
  }
}

TEST(Scenario, DiagonalShorthandsAndCoefficientForms) {
  const Scenario sc = parse_scenario(std::string(kBase) + R"(
interactions:
  - type: proximity
    d_m: 2
    form: treated_alike
    coefficients: {a: 3, b: 0.5}
)", "test.yaml");
  EXPECT_EQ(sc.game.agents[1].cost.R, 2.0 * Mat::Identity(2, 2));
  EXPECT_EQ(sc.game.agents[0].cost.Q.diagonal(), (Vec(4) << 1, 1, 0, 0).finished());
  ASSERT_EQ(sc.game.interactions.size(), 1u);
  EXPECT_EQ(sc.game.interactions[0].c_ij[0], 0.5);  // c^ab = c^b
  EXPECT_EQ(sc.game.interactions[0].c_ji[0], 3.0);
}

TEST(Scenario, CoefficientSchedule) {
  const Scenario sc = parse_scenario(std::string(kBase) + R"(
interactions:
  - type: proximity
    d_m: 2
    schedule:
      - {from_step: 0, coefficients: [[0, 1], [1, 0]]}
      - {from_step: 4, coefficients: [[0, 5], [1, 0]]}
)", "test.yaml");
  EXPECT_EQ(sc.game.interactions[0].c_ij[3], 1.0);
  EXPECT_EQ(sc.game.interactions[0].c_ij[4], 5.0);
  EXPECT_EQ(sc.game.interactions[0].c_ij[10], 5.0);
}

TEST(Scenario, ErrorsNameTheKey) {
  expect_error("horizon: [1", {"not valid YAML"});
  expect_error(std::string(kBase) + "speed: 3\n", {"speed", "unknown key"});
  expect_error(std::string(kBase) + "interactions:\n  - {type: proximity, d_m: 2, coefficients: [[0, 1], [-1, 0]]}\n",
               {"coefficients", "c[b][a]", "must be >= 0"});
  expect_error(std::string(kBase) + "interactions:\n  - {type: proximity, d_m: 2, coefficients: [[0, 1, 1], [1, 0, 1]]}\n",
               {"coefficients", "2x2"});
  expect_error(std::string(kBase) + "constraints:\n  - {type: min_distance, distance: .nan}\n",
               {"constraints[0].distance", "finite"});
  expect_error(std::string(kBase) + "constraints:\n  - {type: wall}\n", {"constraints[0].type", "unknown constraint"});
  expect_error(std::string(kBase) + "constraints:\n  - {type: min_distance, distance: 1e308}\n",
               {"constraints[0].distance", "too large"});
  expect_error(R"(
horizon: 10
dt: 0.1
agents:
  - name: a
    dynamics: {type: linear, A: [[1, 0], [0, 1]], B: [[1], [0], [0]]}
    initial_state: [0, 0]
    cost: {R: 1}
)", {"agents[0].dynamics.B", "2x?"});
  expect_error(R"(
horizon: 10
dt: 0.1
agents:
  - name: a
    dynamics: {type: unicycle}
    initial_state: [0, 0, 0]
    cost: {R: 1}
)", {"agents[0].initial_state", "4 entries"});
  expect_error(R"(
horizon: 10
dt: 0.1
agents:
  - name: a
    dynamics: {type: unicycle}
    initial_state: [0, 0, 0, 0]
    cost: {R: [[1, 0], [0, -1]]}
)", {"positive definite"});
  expect_error(R"(
horizon: 10
dt: 0.1
agents:
  - name: a
    dynamics: {type: rocket}
    initial_state: [0]
    cost: {R: 1}
)", {"agents[0].dynamics.type", "rocket"});
  expect_error("dt: 0.1\nagents: []\n", {"horizon", "required"});
  expect_error(std::string(kBase) + "solve: {initial_guess: random}\n", {"solve.initial_guess", "expected auto, zero or solo"});
  for (const char* start : {"auto", "zero", "solo"})
    EXPECT_EQ(parse_scenario(std::string(kBase) + "solve: {initial_guess: " + start + "}\n", "start").solve.initial_guess, start);
  EXPECT_EQ(parse_scenario(kBase, "default").solve.initial_guess, "auto");
  expect_error(std::string(kBase) + "interactions:\n  - {type: proximity, d_m: 2, coefficients: {a: 1, b: 2}}\n",
               {"form"});
}

TEST(Scenario, LineNumbersPointAtTheProblem) {
  const std::string e = error_of(std::string(kBase) + "constraints:\n  - {type: min_distance, distance: -1}\n");
  EXPECT_NE(e.find("test.yaml:14"), std::string::npos) << e;
}

TEST(Result, RoundTripsTheTrajectory) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/three_unicycles.yaml");
  EquilibriumOptions o;
  o.certify = false;
  const EquilibriumResult r = solve_equilibrium(sc.game, o);
  const std::string text = result_json(sc, r);
  const Trajectory t = read_result_trajectory(text, "r.json", sc.game);
  EXPECT_LT((t.X - r.trajectory.X).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((t.U - r.trajectory.U).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_THROW(read_result_trajectory("{\"agents\": []}", "r.json", sc.game), ScenarioError);
  EXPECT_THROW(read_result_trajectory("not json", "r.json", sc.game), ScenarioError);
  // A number out of double range is bad input naming the file, not a library message.
  std::string huge = text;
  const size_t at = huge.find("\"controls\": [");
  ASSERT_NE(at, std::string::npos);
  const size_t num = huge.find_first_of("-0123456789", huge.find('[', huge.find('[', at) + 1));
  huge.replace(num, huge.find_first_of(",]", num) - num, "1e999");
  try {
    read_result_trajectory(huge, "r.json", sc.game);
    ADD_FAILURE() << "1e999 was accepted";
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("r.json"), std::string::npos) << e.what();
  }
}

TEST(Scenario, OddYamlShapesAreInputErrors) {
  expect_error("? [a, b]\n: 1\nhorizon: 3\n", {});
  expect_error(std::string(kBase) + "solve: [1, 2]\n", {"solve", "mapping"});
  expect_error(std::string(kBase) + "interactions: {type: proximity}\n", {"interactions", "list"});
}

TEST(Scenario, KeysThatDoNotApplyAreRejected) {
  // distance on control_bounds used to be ignored: the robots then passed 0.05 m apart.
  expect_error(std::string(kBase) + "constraints:\n  - {type: control_bounds, distance: 0.3, lower: -1, upper: 1}\n",
               {"constraints[0].distance", "unknown key"});
  expect_error(std::string(kBase) + "constraints:\n  - {type: min_distance, distance: 0.3, lower: -1}\n",
               {"constraints[0].lower", "unknown key"});
  expect_error(std::string(kBase) + R"(interactions:
  - type: proximity
    d_m: 2
    form: treated_alike
    schedule:
      - {from_step: 0, coefficients: [[0, 1], [1, 0]]}
)", {"interactions[0].form", "schedule"});
}

TEST(Scenario, DuplicateKeysAreRejected) {
  expect_error(std::string(kBase) + "horizon: 20\n", {"horizon", "duplicate key", "test.yaml:"});
  expect_error(std::string(kBase) + "interactions:\n  - {type: proximity, d_m: 2, d_m: 3, coefficients: [[0, 1], [1, 0]]}\n",
               {"interactions[0].d_m", "duplicate"});
  expect_error(std::string(kBase) + "interactions:\n  - {type: proximity, d_m: 2, form: treated_alike, coefficients: {a: 1, a: 2, b: 1}}\n",
               {"duplicate"});
}

TEST(Scenario, CoefficientsAreCheckedNotRepaired) {
  // A non-zero diagonal used to be zeroed silently.
  expect_error(std::string(kBase) + "interactions:\n  - {type: proximity, d_m: 2, coefficients: [[1, 1], [1, 0]]}\n",
               {"c[a][a]", "diagonal"});
  // One-sided caring is a well-formed game (that is not a WCPDG): it loads.
  const Scenario one_sided = parse_scenario(
      std::string(kBase) + "interactions:\n  - {type: proximity, d_m: 2, coefficients: [[0, 2], [0, 0]]}\n", "t.yaml");
  ASSERT_EQ(one_sided.game.interactions.size(), 1u);
  EXPECT_FALSE(analyze_potential(one_sided.game).is_potential);
  // A per-agent map on a two-agent interaction of a three-agent game names only those two.
  const std::string three = R"(
horizon: 10
dt: 0.1
agents:
  - {name: a, dynamics: {type: single_integrator, dimension: 2}, initial_state: [0, 0], cost: {goal: [1, 0], R: 1, Q_terminal: 1}}
  - {name: b, dynamics: {type: single_integrator, dimension: 2}, initial_state: [0, 2], cost: {goal: [1, 2], R: 1, Q_terminal: 1}}
  - {name: c, dynamics: {type: single_integrator, dimension: 2}, initial_state: [0, 4], cost: {goal: [1, 4], R: 1, Q_terminal: 1}}
interactions:
)";
  const Scenario pair = parse_scenario(
      three + "  - {type: proximity, d_m: 1, agents: [a, b], form: treats_others_alike, coefficients: {a: 2, b: 1}}\n",
      "t.yaml");
  ASSERT_EQ(pair.game.interactions.size(), 1u);
  EXPECT_EQ(pair.game.interactions[0].c_ij[0], 2.0);
  expect_error(three + "  - {type: proximity, d_m: 1, agents: [a, b], form: treats_others_alike, coefficients: {a: 2, b: 1, c: -5}}\n",
               {"'c' is not one of this interaction's agents"});
  expect_error(three + "  - {type: proximity, d_m: 1, agents: [a, b], form: treats_others_alike, coefficients: {a: 2, b: -1}}\n",
               {"coefficients.b", "must be > 0"});
  // A matrix is indexed like the interaction's agents.
  const Scenario matrix = parse_scenario(
      three + "  - {type: proximity, d_m: 1, agents: [c, a], coefficients: [[0, 3], [1, 0]]}\n", "t.yaml");
  ASSERT_EQ(matrix.game.interactions.size(), 1u);
  EXPECT_EQ(matrix.game.interactions[0].i, 0);      // a
  EXPECT_EQ(matrix.game.interactions[0].c_ij[0], 1.0);  // c^ac
  EXPECT_EQ(matrix.game.interactions[0].c_ji[0], 3.0);  // c^ca
}

TEST(Scenario, NamesSeedsGoalsAndLimits) {
  const std::string one = R"(
horizon: 10
dt: 0.1
agents:
  - name: NAME
    dynamics: DYN
    initial_state: [0, 0]
    cost: COST
)";
  auto make = [&](const std::string& name, const std::string& dyn, const std::string& cost) {
    std::string t = one;
    t.replace(t.find("NAME"), 4, name);
    t.replace(t.find("DYN"), 3, dyn);
    t.replace(t.find("COST"), 4, cost);
    return t;
  };
  const std::string si = "{type: single_integrator, dimension: 2}";
  expect_error(make("\"\"", si, "{goal: [1, 1], R: 1, Q_terminal: 1}"), {"agents[0].name", "empty"});
  expect_error(make("\"a\\nb\"", si, "{goal: [1, 1], R: 1, Q_terminal: 1}"), {"agents[0].name", "control characters"});
  expect_error(make("a", si, "{R: 1, Q_terminal: 1}"), {"agents[0].cost.goal", "required"});
  expect_error(make("a", "{type: linear, A: [[1, 0], [0, 1]], B: [[1], [1]], position: [0, 0]}", "{R: 1}"),
               {"agents[0].dynamics.position", "twice"});
  expect_error(make("a", si, "{goal: [1, 1], R: 1, Q_terminal: [[1, 0], [0, -1]]}"),
               {"agents[0].cost.Q_terminal", "semidefinite", "test.yaml:"});
  expect_error(make("a", "{type: linear, A: [[1, 0], [0, 1]], B: [[1], []]}", "{R: 1}"),
               {"agents[0].dynamics.B[1]", "1 entries, got 0"});
  expect_error(make("a", si, "{R: 1, joint_Q: [[1, 0], [0, -1]]}"), {"agents[0].cost.joint_Q", "semidefinite on the agent's own state"});
  const std::string good = make("a", si, "{goal: [1, 1], R: 1, Q_terminal: 1}");
  expect_error(good + "solve: {seed: -1}\n", {"solve.seed", "0..4294967295"});
  expect_error(good + "solve: {max_iterations: 1000000000}\n", {"solve.max_iterations", "1..1000"});
  std::string long_horizon = good;
  long_horizon.replace(long_horizon.find("horizon: 10"), 11, "horizon: 1000000000");
  expect_error(long_horizon, {"horizon", "1..20000"});
  expect_error(good + "constraints:\n  - {type: control_bounds, lower: [none, none], upper: [none, none]}\n",
               {"constraints[0]", "bounds nothing"});
}

TEST(Scenario, InfeasibleStartNamesTheFile) {
  expect_error(std::string(kBase) + "constraints:\n  - {type: min_distance, distance: 2}\n",
               {"test.yaml", "infeasible start", "min_distance(a, b)"});
}

TEST(Scenario, CarsLanesReferencesAndIntegrators) {
  const Scenario sc = parse_scenario(R"(
horizon: 4
dt: 0.5
integrator: rk4
agents:
  - name: car
    dynamics: {type: car, wheelbase: 2.5}
    initial_state: [0, 0, 0, 0, 1]
    cost:
      reference: {from: [0, 0, 0, 0, 1], to: [4, 0, 0, 0, 1]}
      Q: [1, 1, 0, 0, 1]
      R: 0.1
      lanes: [{points: [[0, 0], [10, 0]], weight: 5}]
  - name: walker
    dynamics: {type: unicycle, integrator: euler}
    initial_state: [0, 5, 0, 1]
    cost:
      reference: [[0, 5, 0, 1], [1, 5, 0, 1], [2, 5, 0, 1], [3, 5, 0, 1], [4, 5, 0, 1]]
      Q: [1, 1, 0, 0]
      R: 1
)", "t.yaml");
  const auto* car = dynamic_cast<const CarDynamics*>(sc.game.agents[0].dynamics.get());
  ASSERT_NE(car, nullptr);
  EXPECT_EQ(car->integrator(), Integrator::RK4);
  EXPECT_EQ(car->wheelbase(), 2.5);
  EXPECT_EQ(dynamic_cast<const UnicycleDynamics&>(*sc.game.agents[1].dynamics).integrator(), Integrator::Euler);
  EXPECT_EQ(sc.game.agents[0].cost.reference.cols(), 5);
  EXPECT_NEAR(sc.game.agents[0].cost.reference(0, 2), 2.0, 1e-12);
  EXPECT_EQ(sc.game.agents[1].cost.reference(0, 3), 3.0);
  ASSERT_EQ(sc.game.agents[0].cost.lanes.size(), 1u);
  expect_error(std::string(kBase) + "integrator: midpoint\n", {"integrator", "euler or rk4"});
}

// Input the solver can use but that will not mean what was meant: each warning names its entries,
// and the examples give none.
TEST(Scenario, WarnsOfWeightsFarApartLanesTurningBackAndGoalsOutsideTheirBounds) {
  const std::string base = R"(
horizon: 20
dt: 0.1
agents:
  - name: a
    dynamics: {type: unicycle}
    initial_state: [0, 0, 0, 0]
    cost: {goal: [3, 0, 0, SPEED], Q: [1, 1, 0, 1], R: [RWEIGHT, 1], Q_terminal: [10, 10, 0, 1], LANES}
constraints:
  - {type: state_bounds, lower: [none, none, none, -1], upper: [none, none, none, 2]}
)";
  const auto warnings = [&](const std::string& speed, const std::string& r, const std::string& lanes) {
    std::string t = base;
    t.replace(t.find("SPEED"), 5, speed);
    t.replace(t.find("RWEIGHT"), 7, r);
    t.replace(t.find("LANES"), 5, lanes);
    return scenario_warnings(parse_scenario(t, "made up"));
  };
  const std::string straight = "lanes: [{points: [[0, 0], [5, 0], [9, 1]], weight: 1}]";
  EXPECT_TRUE(warnings("1", "1", straight).empty());
  auto w = warnings("1", "1e-13", straight);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("agents[0] ('a') cost.R[0] = 1e-13"), std::string::npos) << w[0];
  EXPECT_NE(w[0].find("cost.Q_terminal["), std::string::npos) << w[0];
  EXPECT_NE(w[0].find("] = 10 against"), std::string::npos) << w[0];
  w = warnings("1", "1", "lanes: [{points: [[0, 0], [5, 0], [1, 0.2]], weight: 1}]");
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("lanes[0] turns back on itself at points[1]"), std::string::npos) << w[0];
  w = warnings("3", "1", straight);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("goal[3] = 3 is outside its state bounds [-1, 2]"), std::string::npos) << w[0];
  for (const char* f : {"four_unicycles.yaml", "intersection.yaml", "quadrotors_rod_humans.yaml", "rod_transport.yaml"})
    EXPECT_TRUE(scenario_warnings(load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + f)).empty()) << f;
}

// mpc.people_share is the share of the people of the planner's game: with another prediction it
// would be silently ignored, so it is an error naming the key.
TEST(Scenario, PeopleShareNeedsGamePredictions) {
  std::ifstream in(std::string(GAMEPLAN_EXAMPLES_DIR) + "/replay/hotel.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  const std::string cv = "prediction: constant_velocity";
  text.replace(text.find(cv), cv.size(), cv + "\n  people_share: 0.5");
  try {
    parse_scenario(text, "hotel copy");
    FAIL() << "people_share with constant_velocity predictions was accepted";
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("mpc.people_share"), std::string::npos) << e.what();
  }
}
