// Sensitivities of an equilibrium (fit/sensitivity): the implicit-function derivative against
// central differences of equilibria re-solved at theta +- h, on the examples and random crowds.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "gameplan/equilibrium.hpp"
#include "gameplan/fit/fit.hpp"
#include "gameplan/fit/sensitivity.hpp"
#include "gameplan/io/generate.hpp"
#include "gameplan/io/parameters.hpp"
#include "gameplan/verify/stationarity.hpp"

namespace gameplan {
namespace {

std::string example(const std::string& name) { return std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + name; }

/// The potential's equilibrium at tight tolerances, from `warm` when given, refined by Newton
/// steps on the KKT conditions; the refined point is checked with verify's own stationarity
/// (an independent computation of the multipliers), so a wrong KKT system cannot pass.
EquilibriumResult tight_solve(const Game& g, const Mat& warm = Mat()) {
  EquilibriumOptions o;
  o.method = EquilibriumMethod::Potential;
  o.certify = false;
  o.fallback_starts = 0;
  o.max_restarts = 0;
  o.decompose = false;
  o.solver.inner.gradient_tolerance = 1e-11;
  o.solver.constraint_tolerance = 1e-11;
  o.solver.outer_violation_target = 1e-12;
  o.solver.projection_tolerance = 1e-12;
  o.solver.max_outer_iterations = 60;
  o.initial_controls = warm;
  EquilibriumResult r = solve_equilibrium(g, o);
  EXPECT_TRUE(r.status == SolveStatus::Converged || r.status == SolveStatus::Stalled) << to_string(r.status);
  r.trajectory = refine_equilibrium(g, r.trajectory, 3);
  const Ocp ocp = make_potential_ocp(g, analyze_potential(g));
  const Stationarity st = stationarity(ocp, r.trajectory, 1e-6);
  EXPECT_LT(st.relative, 1e-12) << g.name;
  EXPECT_LT(ocp.max_violation(r.trajectory), 1e-12) << g.name;
  return r;
}

/// The largest |IFT - FD| / max|FD| over the parameters, the states and the controls; the FD is
/// of equilibria re-solved (warm, refined) at theta +- h.
double check_against_differences(const ScenarioDocument& doc, const std::vector<std::string>& paths,
                                 double rel_step = 1e-4) {
  const ParameterizedGame family = parameterized_game(doc, paths);
  const Game g0 = family.game(family.values);
  const EquilibriumResult r0 = tight_solve(g0);
  const EquilibriumSensitivity s(family, r0.trajectory);
  double worst = 0.0;
  for (int p = 0; p < s.num_parameters(); ++p) {
    const double v = family.values(p), h = rel_step * std::max(std::abs(v), 1.0);
    // Central differences; at a weight's bound 0, the one-sided second-order formula.
    const bool at_zero = v == 0.0;
    Vec tp = family.values, tm = family.values;
    tp(p) += at_zero ? 2 * h : h;
    tm(p) += at_zero ? h : -h;
    const EquilibriumResult rp = tight_solve(family.game(tp), r0.trajectory.U);
    const EquilibriumResult rm = tight_solve(family.game(tm), r0.trajectory.U);
    const Mat fdx = at_zero ? Mat((4 * rm.trajectory.X - rp.trajectory.X - 3 * r0.trajectory.X) / (2 * h))
                            : Mat((rp.trajectory.X - rm.trajectory.X) / (2 * h));
    const Mat fdu = at_zero ? Mat((4 * rm.trajectory.U - rp.trajectory.U - 3 * r0.trajectory.U) / (2 * h))
                            : Mat((rp.trajectory.U - rm.trajectory.U) / (2 * h));
    const TrajectoryDerivative d = s.derivative(p);
    // Relative to the derivative's size, with a floor for a parameter that barely moves the
    // trajectory (there the differences' round-off, ~1e-11, is what is compared: it was 3e-11
    // under the sanitizer build's arithmetic for a crowd's coefficient that moves it by 1e-11).
    const double size = std::max({fdx.lpNorm<Eigen::Infinity>(), fdu.lpNorm<Eigen::Infinity>(), 1e-3});
    const double err = std::max((d.dX - fdx).lpNorm<Eigen::Infinity>(), (d.dU - fdu).lpNorm<Eigen::Infinity>()) / size;
    EXPECT_LT(err, 1e-5) << doc.source() << " " << paths[static_cast<size_t>(p)] << " (|d| " << size << ")";
    worst = std::max(worst, err);
  }
  return worst;
}

/// The paths of `candidates` that name a number of the document.
std::vector<std::string> present(const ScenarioDocument& doc, const std::vector<std::string>& candidates) {
  std::vector<std::string> out;
  for (const auto& c : candidates) {
    try {
      (void)doc.locate(c);
      out.push_back(c);
    } catch (const ScenarioError&) {
    }
  }
  return out;
}

TEST(Sensitivity, ThreeUnicyclesEveryKindOfParameter) {
  const ScenarioDocument doc = ScenarioDocument::load(example("three_unicycles.yaml"));
  check_against_differences(doc, {"agents.agent1.cost.goal.0", "agents.agent2.cost.R.1", "interactions.0.d_m",
                                  "interactions.0.coefficients.agent3", "agents.agent1.initial_state.2",
                                  "agents.agent3.cost.Q_terminal.0", "agents.agent2.cost.Q.1"});
}

// The intersection is left out: its lanes' distance is not smooth where the closest point of a
// bend switches segments, and Newton's refinement stalls there at a relative KKT residual of
// 8e-8 (measured; with the lanes' weights 0 it reaches 1e-13), so no reference is exact enough.
TEST(Sensitivity, EveryWcpdgExample) {
  for (const char* name : {"four_unicycles.yaml", "lq_game.yaml", "rod_transport.yaml",
                           "quadrotors_rod_three_people.yaml"}) {
    const ScenarioDocument doc = ScenarioDocument::load(example(name));
    const Game g = doc.scenario().game;
    const std::string a0 = g.agents[0].name, a1 = g.agents[g.agents.size() > 1 ? 1 : 0].name;
    std::vector<std::string> paths = present(
        doc, {"agents." + a0 + ".cost.goal.0", "agents." + a1 + ".cost.goal.1", "agents." + a0 + ".initial_state.0",
              "agents." + a1 + ".cost.R.0", "agents." + a0 + ".cost.Q_terminal.0", "agents." + a0 + ".cost.lanes.0.weight",
              "interactions.0.d_m", "constraints.0.distance", "agents." + a0 + ".cost.R.0.0",
              "agents." + a1 + ".initial_state.1", "agents." + a0 + ".dynamics.A.1.0", "constraints.1.distance"});
    // A rod's length and its ends' initial positions cannot move alone (the initial states must
    // keep the rod's length): the library refuses them.
    if (std::string(name).find("rod") != std::string::npos)
      std::erase_if(paths, [](const std::string& p) {
        return p == "constraints.0.distance" || p.find("initial_state") != std::string::npos;
      });
    ASSERT_GE(paths.size(), 2u) << name;
    SCOPED_TRACE(name);
    check_against_differences(doc, paths);
  }
}

TEST(Sensitivity, RandomCrowds) {
  for (unsigned seed : {3u, 4u}) {
    CrowdSpec spec;
    spec.agents = 6;
    spec.seed = seed;
    const ScenarioDocument doc(crowd_scenario(spec), "crowd " + std::to_string(seed));
    SCOPED_TRACE(doc.source());
    check_against_differences(doc, {"agents.p0.cost.goal.0", "agents.p2.initial_state.1", "interactions.0.d_m",
                                    "interactions.0.coefficients.p1", "constraints.0.distance", "agents.p3.cost.R.0"});
  }
}

TEST(Sensitivity, VjpIsTheJacobianTransposed) {
  const ScenarioDocument doc = ScenarioDocument::load(example("four_unicycles.yaml"));
  const ParameterizedGame family =
      parameterized_game(doc, {"agents.agent1.cost.goal.0", "constraints.0.distance", "agents.agent2.cost.R.1"});
  const EquilibriumResult r = tight_solve(family.game(family.values));
  const EquilibriumSensitivity s(family, r.trajectory);
  const Mat wx = Mat::Random(r.trajectory.X.rows(), r.trajectory.X.cols());
  const Mat wu = Mat::Random(r.trajectory.U.rows(), r.trajectory.U.cols());
  const Vec g = s.vjp(wx, wu);
  for (int p = 0; p < s.num_parameters(); ++p) {
    const TrajectoryDerivative d = s.derivative(p);
    const double direct = (d.dX.array() * wx.array()).sum() + (d.dU.array() * wu.array()).sum();
    EXPECT_NEAR(g(p), direct, 1e-9 * std::max(1.0, std::abs(direct)));
  }
}

// A goal placed where the unconstrained optimum just touches a bound: the row's slack and
// multiplier are both zero, and it is reported as weakly active (the derivative is one-sided).
TEST(Sensitivity, BoundTouchedWithoutForceIsWeaklyActive) {
  const std::string yaml = R"(name: one integrator at its bound
horizon: 10
dt: 0.1
agents:
  - name: a
    dynamics: {type: single_integrator, dimension: 1}
    initial_state: [0.0]
    cost: {goal: [1.0], Q: [0.0], R: [1.0], Q_terminal: [10.0]}
constraints:
  - {type: state_bounds, agents: [a], lower: [-5.0], upper: [0.5]}
)";
  ScenarioDocument doc(yaml, "touch");
  // First the free optimum's end point, then the bound moved exactly onto it.
  const Game free_game = doc.scenario().game;
  EquilibriumResult r = tight_solve(free_game);
  const double end = r.trajectory.X(0, free_game.horizon);
  ASSERT_LT(end, 0.5);
  doc.set("constraints.0.upper.0", end);
  const Game touching = doc.scenario().game;
  r = tight_solve(touching, r.trajectory.U);
  const EquilibriumSensitivity s(parameterized_game(doc, {"agents.a.cost.goal.0"}), r.trajectory);
  ASSERT_EQ(s.weakly_active().size(), 1u);
  EXPECT_EQ(s.weakly_active()[0].step, free_game.horizon);
  EXPECT_NEAR(s.weakly_active()[0].slack, 0.0, 1e-9);
}

TEST(Sensitivity, RefusesAGameThatIsNotAWcpdgAndBadTrajectories) {
  const ScenarioDocument doc = ScenarioDocument::load(example("crossing_not_potential.yaml"));
  const Game g = doc.scenario().game;
  Trajectory t{Mat::Zero(g.joint_state_dim(), g.horizon + 1), Mat::Zero(g.joint_control_dim(), g.horizon)};
  EXPECT_THROW(EquilibriumSensitivity(parameterized_game(doc, {"interactions.0.d_m"}), t), std::invalid_argument);
  const ScenarioDocument ok = ScenarioDocument::load(example("three_unicycles.yaml"));
  const Game g3 = ok.scenario().game;
  Trajectory bad{Mat::Zero(g3.joint_state_dim(), g3.horizon + 1), Mat::Zero(g3.joint_control_dim(), g3.horizon)};
  bad.X(0, 3) = std::nan("");
  EXPECT_THROW(EquilibriumSensitivity(parameterized_game(ok, {"interactions.0.d_m"}), bad), std::invalid_argument);
  bad.X(0, 3) = 0.0;
  bad.U.resize(1, 1);
  EXPECT_THROW(EquilibriumSensitivity(parameterized_game(ok, {"interactions.0.d_m"}), bad), std::invalid_argument);
}

TEST(ScenarioParameters, PathsNameNumbersAndKeepTheText) {
  ScenarioDocument doc = ScenarioDocument::load(example("three_unicycles.yaml"));
  EXPECT_EQ(doc.get("agents.agent1.cost.Q_terminal.0"), 50.0);
  EXPECT_EQ(doc.get("agents.1.initial_state.0"), -2.598);
  EXPECT_EQ(doc.get("interactions.0.coefficients.agent1"), 20.0);
  doc.set("interactions.0.d_m", 1.25);
  EXPECT_EQ(doc.get("interactions.0.d_m"), 1.25);
  EXPECT_EQ(doc.scenario().game.interactions[0].d_m, 1.25);
  EXPECT_NE(doc.text().find("# Three unicycles"), std::string::npos);  // comments kept
  EXPECT_NE(doc.text().find("d_m: 1.25"), std::string::npos);
  for (const char* bad : {"agents.agent9.cost.goal.0", "agents.agent1.cost.goal.7", "agents.agent1.cost",
                          "agents.agent1.name", "agents..cost", "horizon.x", "agents.agent1.cost.S.0"})
    EXPECT_THROW((void)doc.get(bad), ScenarioError) << bad;
  try {
    (void)doc.get("agents.agent9.cost.goal.0");
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("agent9"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("agent1, agent2, agent3"), std::string::npos);
  }
  EXPECT_THROW(doc.set("interactions.0.d_m", std::nan("")), ScenarioError);
  doc.set("interactions.0.d_m", -1.0);  // written, but the scenario refuses it
  EXPECT_THROW((void)doc.scenario(), ScenarioError);
}

}  // namespace
}  // namespace gameplan

