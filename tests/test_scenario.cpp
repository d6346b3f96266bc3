// Scenario files: the shipped examples load, and bad input gets a message naming the key.
#include <gtest/gtest.h>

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
  for (const char* f : {"lq_game.yaml", "three_unicycles.yaml", "four_unicycles.yaml", "rod_transport.yaml"}) {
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
               {"coefficients", "must be > 0"});
  expect_error(std::string(kBase) + "interactions:\n  - {type: proximity, d_m: 2, coefficients: [[0, 1, 1], [1, 0, 1]]}\n",
               {"coefficients", "2x2"});
  expect_error(std::string(kBase) + "constraints:\n  - {type: min_distance, distance: .nan}\n",
               {"constraints[0].distance", "finite"});
  expect_error(std::string(kBase) + "constraints:\n  - {type: wall}\n", {"constraints[0].type", "unknown constraint"});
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
}

TEST(Scenario, OddYamlShapesAreInputErrors) {
  expect_error("? [a, b]\n: 1\nhorizon: 3\n", {});
  expect_error(std::string(kBase) + "solve: [1, 2]\n", {"solve", "mapping"});
  expect_error(std::string(kBase) + "interactions: {type: proximity}\n", {"interactions", "list"});
}
