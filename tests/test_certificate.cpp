// The Nash certificate, and the paper's unicycle scenarios end to end.
#include <gtest/gtest.h>

#include <random>

#include "gameplan/equilibrium.hpp"
#include "gameplan/io/generate.hpp"
#include "gameplan/io/scenario.hpp"
#include "test_games.hpp"

using namespace gameplan;
using namespace gameplan::test;

namespace {

Scenario example(const std::string& name) {
  return load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + name);
}

// Largest distance of an agent's path from the straight segment start -> goal.
double deviation_from_nominal(const Game& g, const Trajectory& t, int agent) {
  const Trajectory a = agent_trajectory(g, t, agent);
  const Vec p0 = a.X.col(0).head(2);
  const Vec p1 = g.agents[static_cast<size_t>(agent)].cost.reference.col(0).head(2);
  double worst = 0.0;
  for (int k = 0; k < a.X.cols(); ++k) {
    const Vec p = a.X.col(k).head(2);
    const double s = std::clamp((p - p0).dot(p1 - p0) / (p1 - p0).squaredNorm(), 0.0, 1.0);
    worst = std::max(worst, (p - (p0 + s * (p1 - p0))).norm());
  }
  return worst;
}

}  // namespace

TEST(Scenarios, ThreeUnicyclesCautiousAgentYields) {
  const Scenario sc = example("three_unicycles.yaml");
  const EquilibriumResult r = solve_equilibrium(sc.game);
  EXPECT_EQ(r.analysis.structure, PotentialStructure::TreatsOthersAlike);
  ASSERT_EQ(r.status, SolveStatus::Converged);
  ASSERT_TRUE(r.certificate && r.certificate->certified) << r.certificate->reason;
  const double d1 = deviation_from_nominal(sc.game, r.trajectory, 0);
  const double d2 = deviation_from_nominal(sc.game, r.trajectory, 1);
  const double d3 = deviation_from_nominal(sc.game, r.trajectory, 2);
  EXPECT_GT(d1, d2);
  EXPECT_GT(d1, d3);
}

TEST(Scenarios, FourUnicyclesReachGoalsWithoutCollision) {
  const Scenario sc = example("four_unicycles.yaml");
  const EquilibriumResult r = solve_equilibrium(sc.game);
  ASSERT_EQ(r.status, SolveStatus::Converged) << to_string(r.status);
  ASSERT_TRUE(r.certificate && r.certificate->certified) << r.certificate->reason;
  EXPECT_GE(r.min_distance, 0.3 - 1e-6);
  EXPECT_LE(r.max_violation, 1e-6);
  for (int i = 0; i < 4; ++i) {
    const Trajectory a = agent_trajectory(sc.game, r.trajectory, i);
    const Vec goal = sc.game.agents[static_cast<size_t>(i)].cost.reference.col(0).head(2);
    EXPECT_LT((a.X.col(a.X.cols() - 1).head(2) - goal).norm(), 0.1) << "agent " << i;
    EXPECT_LE(a.U.cwiseAbs().maxCoeff(), 3.0 + 1e-6);
  }
}

TEST(Certificate, RejectsATrajectoryThatIsNotAnEquilibrium) {
  const Scenario sc = example("three_unicycles.yaml");
  Trajectory t;
  t.U = Mat::Zero(sc.game.joint_control_dim(), sc.game.horizon);
  make_agent_cost_ocp(sc.game, 0).rollout(t.U, t.X);  // everyone stands still
  const Certificate c = certify(sc.game, t);
  EXPECT_FALSE(c.certified);
  EXPECT_GT(c.max_relative_improvement, 0.1);
  EXPECT_FALSE(c.reason.empty());
}

TEST(Certificate, RejectsNonFiniteTrajectories) {
  const Scenario sc = example("three_unicycles.yaml");
  Trajectory t;
  t.U = Mat::Zero(sc.game.joint_control_dim(), sc.game.horizon);
  make_agent_cost_ocp(sc.game, 0).rollout(t.U, t.X);
  t.X(2, 7) = std::nan("");
  const Certificate c = certify(sc.game, t);
  EXPECT_FALSE(c.certified);
  EXPECT_NE(c.reason.find("non-finite"), std::string::npos);
}

TEST(Certificate, RejectsInfeasibleCandidates) {
  // The unconstrained optimum of the four-unicycle costs drives straight through the centre.
  Scenario sc = example("four_unicycles.yaml");
  Game free = sc.game;
  free.constraints.clear();
  const EquilibriumResult r = solve_equilibrium(free);
  ASSERT_EQ(r.status, SolveStatus::Converged);
  ASSERT_LT(r.min_distance, 0.3);
  const Certificate c = certify(sc.game, r.trajectory);
  EXPECT_FALSE(c.certified);
  EXPECT_GT(c.max_violation, 1e-3);
}

TEST(Equilibrium, InfeasibleStartIsAnError) {
  Scenario sc = example("four_unicycles.yaml");
  sc.game.agents[1].initial_state.head(2) = sc.game.agents[0].initial_state.head(2);
  sc.game.agents[1].initial_state(0) += 0.1;
  try {
    solve_equilibrium(sc.game);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("agent1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("0.3"), std::string::npos) << e.what();
  }
}

TEST(Equilibrium, NotPotentialMeansThePotentialSolverSolvesNothing) {
  Mat C(3, 3);
  C << 0, 2, 1, 1, 0, 3, 1, 1, 0;
  EquilibriumOptions o;
  o.method = EquilibriumMethod::Potential;
  const EquilibriumResult r = solve_equilibrium(integrator_game(C), o);
  EXPECT_FALSE(r.analysis.is_potential);
  EXPECT_TRUE(r.solver.empty());
  EXPECT_FALSE(r.ok());
  // Auto hands it to the direct solver instead.
  EXPECT_EQ(solve_equilibrium(integrator_game(C)).solver, "algames");
}

TEST(Equilibrium, SameSeedSameNumbers) {
  const Scenario sc = example("four_unicycles.yaml");
  EquilibriumOptions o;
  o.certify = false;
  const EquilibriumResult a = solve_equilibrium(sc.game, o), b = solve_equilibrium(sc.game, o);
  EXPECT_EQ((a.trajectory.U - b.trajectory.U).cwiseAbs().maxCoeff(), 0.0);
}

namespace {
// Two integrators swapping places almost head-on; the robot is ten times more cautious.
Game head_on_game() {
  Mat C(2, 2);
  C << 0, 10, 1, 0;
  Game g = integrator_game(C, 40, 1.0);
  g.agents[0].initial_state << 0.0, 0.0;
  g.agents[1].initial_state << 3.0, 0.05;
  g.agents[0].cost.reference = g.agents[1].initial_state;
  g.agents[1].cost.reference = g.agents[0].initial_state;
  for (auto& a : g.agents) a.cost.Q_terminal = 50 * Mat::Identity(2, 2);
  return g;
}
}  // namespace

TEST(Equilibrium, SaddleOfThePotentialIsCaughtAndEscaped) {
  // Gauss-Newton iLQR stops on a saddle of the potential where the agents push through each
  // other; the certificate sees that the robot can gain, and a restart from its best response
  // reaches a certified equilibrium with a lower potential.
  const Game g = head_on_game();
  EquilibriumOptions no_restart;
  no_restart.max_restarts = 0;
  no_restart.fallback_starts = 0;  // nor the search's further starts
  const EquilibriumResult stuck = solve_equilibrium(g, no_restart);
  ASSERT_EQ(stuck.status, SolveStatus::Converged);
  ASSERT_TRUE(stuck.certificate);
  EXPECT_FALSE(stuck.certificate->certified);
  EXPECT_GT(stuck.certificate->max_relative_improvement, 1e-2);
  const EquilibriumResult r = solve_equilibrium(g);
  ASSERT_TRUE(r.certificate);
  EXPECT_TRUE(r.certificate->certified) << r.certificate->reason;
  EXPECT_GE(r.restarts, 1);
  EXPECT_LT(r.potential_value, stuck.potential_value - 1.0);
}

TEST(Scenarios, FourUnicyclesFromRandomStartsAreCertified) {
  // The paper's Monte Carlo setting in small: perturbed corners, default options, every run
  // must converge and be certified.
  const Scenario sc = example("four_unicycles.yaml");
  std::mt19937 rng(11);
  std::normal_distribution<double> n01(0.0, 0.15);
  for (int s = 0; s < 12; ++s) {
    Game g = sc.game;
    for (auto& a : g.agents) {
      a.initial_state(0) += n01(rng);
      a.initial_state(1) += n01(rng);
    }
    const EquilibriumResult r = solve_equilibrium(g);
    EXPECT_EQ(r.status, SolveStatus::Converged) << "start " << s;
    ASSERT_TRUE(r.certificate);
    EXPECT_TRUE(r.certificate->certified) << "start " << s << ": " << r.certificate->reason;
    EXPECT_GE(r.min_distance, 0.3 - 1e-6) << "start " << s;
  }
}

TEST(Scenarios, RodTransportKeepsTheRodAndAvoidsThePeople) {
  const Scenario sc = example("rod_transport.yaml");
  const EquilibriumResult r = solve_equilibrium(sc.game);
  ASSERT_EQ(r.status, SolveStatus::Converged);
  ASSERT_TRUE(r.certificate && r.certificate->certified) << r.certificate->reason;
  const Trajectory q1 = agent_trajectory(sc.game, r.trajectory, 0), q2 = agent_trajectory(sc.game, r.trajectory, 1);
  for (int k = 1; k <= sc.game.horizon; ++k)
    EXPECT_NEAR((q1.X.col(k).head(3) - q2.X.col(k).head(3)).norm(), 0.5, 1e-6) << "k = " << k;
  for (int person = 2; person < 4; ++person) {
    const Trajectory p = agent_trajectory(sc.game, r.trajectory, person);
    for (int k = 0; k <= sc.game.horizon; ++k) {
      EXPECT_GE((q1.X.col(k).head(3) - p.X.col(k)).norm(), 0.63 - 1e-6);
      EXPECT_NEAR(p.X(2, k), 1.0, 1e-9);  // people stay at their height (a velocity bound of 0)
    }
  }
}

TEST(Equilibrium, NonConvergedSolveIsNeverCertified) {
  const Scenario sc = example("four_unicycles.yaml");
  EquilibriumOptions o;
  o.solver.max_outer_iterations = 1;
  o.max_restarts = 0;
  const EquilibriumResult r = solve_equilibrium(sc.game, o);
  EXPECT_NE(r.status, SolveStatus::Converged);
  ASSERT_TRUE(r.certificate);
  EXPECT_FALSE(r.certificate->certified);
  EXPECT_FALSE(r.ok());
}

// Iteration counts are deterministic (times are not): guards on the solver's convergence on the
// scenes the solver-core issue names. Measured (Newton tail, outer target 1e-8, first inner
// tolerance 1e-2 with the schedule's early end): the intersection (DDP steps) 178 inner,
// certified with no restart; the crossing 14 inner; the circle swap N = 8 69 inner (101 while
// the tail kept the costs' Gauss-Newton Hessians). The goals (100 for the
// intersection, N = 32 at most twice N = 8) are not reached yet; these bounds catch
// regressions from today's figures. From every agent's solo optimum (the solo solves'
// iterations counted): the intersection 160 (152 with Newton's model on linear rates), the
// circle N = 8 19.
TEST(Equilibrium, IterationCountsOnTheBenchmarkScenes) {
  struct Case {
    const char* file;
    int max_inner;
    bool certify;
    InitialGuess start = InitialGuess::Zero;
  };
  CircleSwapSpec circle;
  circle.agents = 8;
  const std::string circle8 = circle_swap_scenario(circle);
  for (const Case c : {Case{"intersection.yaml", 188, true}, Case{"four_unicycles.yaml", 15, false},
                       Case{"circle swap N = 8", 75, true},
                       Case{"intersection.yaml", 160, true, InitialGuess::Solo},
                       Case{"circle swap N = 8", 25, true, InitialGuess::Solo}}) {
    const bool generated = std::string(c.file).rfind("circle", 0) == 0;
    const Scenario sc = generated ? parse_scenario(circle8, c.file) : example(c.file);
    EquilibriumOptions o;
    o.certify = c.certify;
    o.max_restarts = 0;
    o.initial_guess = c.start;
    o.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
    o.certificate.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
    const EquilibriumResult r = solve_equilibrium(sc.game, o);
    EXPECT_EQ(r.status, SolveStatus::Converged) << c.file << " from " << to_string(c.start);
    EXPECT_LE(r.inner_iterations, c.max_inner) << c.file << " from " << to_string(c.start);
    if (c.certify) {
      ASSERT_TRUE(r.certificate) << c.file;
      EXPECT_TRUE(r.certificate->certified) << c.file << ": " << r.certificate->reason;
      // The perturbed starts stay in the candidate's neighbourhood (perturbation_cost_growth):
      // drawn at full size, two of car1's started at 200-400 times its cost and took 6468
      // inner iterations to stall at 15 times it; today every agent takes 222-367.
      for (const AgentCertificate& ac : r.certificate->agents)
        EXPECT_LE(ac.inner_iterations, 600) << c.file << ": " << ac.agent;
    }
  }
}

// Gauss-Newton's model converges linearly where the costs' curvature matters (the
// intersection's first outer iteration: ~20 full steps, each cutting the stationarity by
// ~0.76); AltroOptions::newton_on_linear_rate hands such a solve to Newton's model.
TEST(Equilibrium, NewtonModelOnLinearRatesSavesIterations) {
  const Scenario sc = example("intersection.yaml");
  EquilibriumOptions o;
  o.certify = false;
  o.initial_guess = InitialGuess::Solo;
  o.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
  const EquilibriumResult on = solve_equilibrium(sc.game, o);
  o.solver.newton_on_linear_rate = 0;
  const EquilibriumResult off = solve_equilibrium(sc.game, o);
  ASSERT_EQ(on.status, SolveStatus::Converged);
  ASSERT_EQ(off.status, SolveStatus::Converged);
  EXPECT_LT(on.inner_iterations, off.inner_iterations);  // measured 152 against 160
  EXPECT_NEAR(on.potential_value, off.potential_value, 1e-6 * std::abs(off.potential_value));
}

TEST(Certificate, SecondOrderTestTellsALocalMinimumFromASaddle) {
  // At the head-on saddle the agent that can gain passes the first-order test (the solve
  // converged there) but not the second-order one, so its perturbed starts run and find the
  // gain; at the crossing's equilibrium every agent's Lagrangian is positive definite on its
  // active constraints, the perturbed starts are skipped and the verdict is the one they give.
  const Game g = head_on_game();
  EquilibriumOptions no_restart;
  no_restart.max_restarts = 0;
  no_restart.fallback_starts = 0;  // nor the search's further starts
  no_restart.certify = false;
  const EquilibriumResult stuck = solve_equilibrium(g, no_restart);
  ASSERT_EQ(stuck.status, SolveStatus::Converged);
  const Certificate at_saddle = certify(g, stuck.trajectory);
  EXPECT_FALSE(at_saddle.certified);
  int gaining = 0;
  for (const AgentCertificate& a : at_saddle.agents)
    if (a.relative_improvement > 1e-2) {
      ++gaining;
      EXPECT_LE(a.stationarity, CertificateOptions{}.stationarity_tolerance) << a.agent;
      EXPECT_FALSE(a.second_order_sufficient) << a.agent;
      EXPECT_NE(a.best_start.find("perturbed"), std::string::npos) << a.agent << ": " << a.best_start;
    }
  EXPECT_GE(gaining, 1);

  const Scenario sc = example("four_unicycles.yaml");
  EquilibriumOptions o;
  o.certify = false;
  const EquilibriumResult r = solve_equilibrium(sc.game, o);
  const Certificate with = certify(sc.game, r.trajectory);
  CertificateOptions off;
  off.second_order_test = false;
  const Certificate without = certify(sc.game, r.trajectory, off);
  ASSERT_TRUE(with.certified) << with.reason;
  EXPECT_TRUE(without.certified) << without.reason;
  int inner = 0;
  for (const AgentCertificate& a : with.agents) inner += a.inner_iterations;
  EXPECT_LE(inner, 60);  // measured 44 (the solo starts, seeded with the candidate's multipliers)
  for (size_t i = 0; i < with.agents.size(); ++i) {
    EXPECT_TRUE(with.agents[i].second_order_sufficient) << with.agents[i].agent;
    EXPECT_EQ(with.agents[i].starts, 1) << with.agents[i].agent;  // the solo optimum only
    EXPECT_FALSE(without.agents[i].second_order_sufficient);
    EXPECT_EQ(without.agents[i].starts, 4);
  }
}

// A best response's derivatives: its pair terms write only the free agent's entries, and a
// buffer the problem reuses (zeroed only where its terms write) holds exactly what a fresh one
// does; the free agent's entries equal those of its cost with every agent free.
TEST(Certificate, BestResponseDerivativesOnReusedBuffersAreExact) {
  CircleSwapSpec circle;
  circle.agents = 6;
  const Scenario sc = parse_scenario(circle_swap_scenario(circle), "circle swap N = 6");
  const Game& g = sc.game;
  std::mt19937 rng(4);
  std::normal_distribution<double> n01;
  Trajectory joint;
  joint.U = Mat::NullaryExpr(g.joint_control_dim(), g.horizon, [&] { return 0.5 * n01(rng); });
  const int agent = 2;
  const Ocp br = make_best_response_ocp(g, agent, joint);
  Ocp all = make_agent_cost_ocp(g, agent);
  all.set_initial_state(g.joint_initial_state());
  all.rollout(joint.U, joint.X);
  const int x0 = g.state_offsets()[agent], n = g.agents[agent].dynamics->state_dim();
  const int u0 = g.control_offsets()[agent], m = g.agents[agent].dynamics->control_dim();
  StageDerivatives reused;
  reused.resize(br.state_dim(), br.control_dim());
  int compared = 0;
  for (int k : {20, 3, 25, 50, 24, 20}) {  // the crowd meets mid-horizon: pair terms act there
    const Vec u_br = k < g.horizon ? Vec(joint.U.col(k).segment(u0, m)) : Vec(br.no_control());
    const Vec u_all = k < g.horizon ? Vec(joint.U.col(k)) : Vec(all.no_control());
    StageDerivatives fresh, whole;
    fresh.resize(br.state_dim(), br.control_dim());
    whole.resize(all.state_dim(), all.control_dim());
    br.cost_derivatives(k, joint.X.col(k), u_br, HessianMode::Exact, reused);
    br.cost_derivatives(k, joint.X.col(k), u_br, HessianMode::Exact, fresh);
    all.cost_derivatives(k, joint.X.col(k), u_all, HessianMode::Exact, whole);
    EXPECT_EQ(reused.value, fresh.value);
    EXPECT_EQ(reused.lx, fresh.lx);
    EXPECT_EQ(reused.lxx, fresh.lxx);
    EXPECT_EQ(reused.lu, fresh.lu);
    EXPECT_EQ(reused.luu, fresh.luu);
    EXPECT_EQ(reused.lux, fresh.lux);
    EXPECT_NEAR(fresh.value, whole.value, 1e-12 * (1 + std::abs(whole.value)));
    EXPECT_LT((fresh.lx.segment(x0, n) - whole.lx.segment(x0, n)).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((fresh.lxx.block(x0, x0, n, n) - whole.lxx.block(x0, x0, n, n)).cwiseAbs().maxCoeff(), 1e-12);
    // Nothing outside the free agent's block is written.
    Vec outside = fresh.lx;
    outside.segment(x0, n).setZero();
    EXPECT_EQ(outside.cwiseAbs().maxCoeff(), 0.0);
    compared += whole.lxx.block(x0, x0, n, n).cwiseAbs().maxCoeff() > 0;
  }
  EXPECT_GT(compared, 0);
}
