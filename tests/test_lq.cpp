// The paper's LQ result: potential minimisation equals the exact open-loop Nash equilibrium.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "gameplan/games/lq_nash.hpp"
#include "gameplan/verify/certificate.hpp"
#include "gameplan/verify/lq_check.hpp"
#include "test_games.hpp"

using namespace gameplan;
using namespace gameplan::test;

TEST(LqCheck, PaperGameMatchesToMachinePrecision) {
  const Game g = paper_lq_game(30);
  LqCheckOptions o;
  o.samples = 200;
  const LqCheckResult r = run_lq_check(g, o);
  ASSERT_TRUE(r.analysis.is_potential);
  EXPECT_EQ(r.analysis.structure, PotentialStructure::LinearQuadratic);
  EXPECT_NEAR(r.analysis.weights(0, 0), r.analysis.weights(1, 0), 1e-12);  // w1 = w2
  EXPECT_EQ(r.samples, 200);
  EXPECT_EQ(r.potential_not_converged, 0);
  EXPECT_LT(r.max_state_difference, 1e-9);
  EXPECT_LT(r.max_control_difference, 1e-9);
  EXPECT_GT(r.nash_std_X.maxCoeff(), 0.1);  // the samples really differ
}

TEST(LqCheck, RandomPotentialGamesOfThreeToFivePlayers) {
  for (int N = 3; N <= 5; ++N) {
    Vec w(N);
    for (int i = 0; i < N; ++i) w(i) = 0.5 + 0.7 * i;
    const Game g = random_potential_lq_game(N, w, 100 + static_cast<unsigned>(N));
    LqCheckOptions o;
    o.samples = 20;
    const LqCheckResult r = run_lq_check(g, o);
    ASSERT_TRUE(r.analysis.is_potential) << r.analysis.diagnosis;
    for (int i = 1; i < N; ++i)
      EXPECT_NEAR(r.analysis.weights(i, 0) / r.analysis.weights(0, 0), w(i) / w(0), 1e-9);
    EXPECT_LT(r.max_state_difference, 1e-9) << N << " players";
    EXPECT_LT(r.max_control_difference, 1e-9) << N << " players";
  }
}

TEST(LqCheck, NonPotentialGameIsReportedNotSolved) {
  Game g = random_potential_lq_game(3, Vec::Ones(3), 7);
  // Break agent 0's coupling with agent 2 in agent 0's cost only.
  const auto off = g.state_offsets();
  const int n0 = g.agents[0].dynamics->state_dim(), n2 = g.agents[2].dynamics->state_dim();
  g.joint_costs[0].Q.block(off[0], off[2], n0, n2).array() += 0.7;
  g.joint_costs[0].Q.block(off[2], off[0], n2, n0).array() += 0.7;
  const LqCheckResult r = run_lq_check(g, {});
  EXPECT_FALSE(r.analysis.is_potential);
  EXPECT_EQ(r.samples, 0);
  EXPECT_NE(r.analysis.diagnosis.find("p0"), std::string::npos) << r.analysis.diagnosis;
  EXPECT_NE(r.analysis.diagnosis.find("p2"), std::string::npos) << r.analysis.diagnosis;
}

TEST(LqNash, SatisfiesEveryPlayersBestResponse) {
  // The exact equilibrium must pass the certificate (each player's own LQ problem, others fixed).
  const Game g = random_potential_lq_game(3, (Vec(3) << 1, 2, 0.5).finished(), 21);
  const Trajectory t = LqNashSolver(lq_game_from(g)).solve(g.joint_initial_state());
  const Certificate c = certify(g, t);
  EXPECT_TRUE(c.certified) << c.reason;
  EXPECT_LT(c.max_kkt_residual, 1e-8);
}

TEST(LqNash, StackedSystemIsAccurateForUnstableDynamics) {
  // Spectral radius well above 1 and T = 30: the stacked form keeps full precision.
  Game g = random_potential_lq_game(2, Vec::Ones(2), 5, 30);
  for (auto& a : g.agents) {  // fully actuated, so the equilibrium stays bounded
    const int n = a.dynamics->state_dim();
    a.dynamics = std::make_shared<LinearDynamics>(1.7 * Mat::Identity(n, n), Mat::Identity(n, n));
    a.cost.R = Mat::Identity(n, n);
  }
  const LqNashSolver s(lq_game_from(g));
  s.solve(g.joint_initial_state());
  EXPECT_LT(s.last_relative_residual(), 1e-14);
  LqCheckOptions o;
  o.samples = 5;
  const LqCheckResult r = run_lq_check(g, o);
  // A control at k = 0 moves x_T by 1.7^30 ~ 8e6; iLQR converged on stationarity (not on a
  // tiny predicted decrease) still agrees with the stacked solve to 1e-9.
  EXPECT_LT(r.max_state_difference, 1e-9 * (1.0 + r.nash_mean_X.cwiseAbs().maxCoeff()));
}

TEST(LqNash, RejectsGamesThatAreNotLinearQuadratic) {
  Mat C(2, 2);
  C << 0, 1, 1, 0;
  EXPECT_THROW(lq_game_from(integrator_game(C)), std::invalid_argument);
}

namespace {
// The random potential game with every agent's A rescaled to spectral radius rho.
Game unstable_game(int N, unsigned seed, double rho) {
  Vec w(N);
  for (int i = 0; i < N; ++i) w(i) = 0.5 + 0.7 * i;
  Game g = random_potential_lq_game(N, w, seed, 30);
  for (auto& a : g.agents) {
    const auto& lin = dynamic_cast<const LinearDynamics&>(*a.dynamics);
    const double r = lin.A().eigenvalues().cwiseAbs().maxCoeff();
    a.dynamics = std::make_shared<LinearDynamics>(lin.A() * (rho / r), lin.B());
  }
  return g;
}
}  // namespace

TEST(LqCheck, UnstableGamesWithSpectralRadiusUpToTwoMatch) {
  // Spectral radius 1.7 to 2 and T = 30: a decrease test used to stop one Newton step short
  // (converged with the gradient at 4e-2, 1e-8 away from the equilibrium).
  for (int N = 3; N <= 5; ++N)
    for (double rho : {1.7, 2.0})
      for (unsigned seed = 0; seed < 4; ++seed) {
        const Game g = unstable_game(N, 1000 + 10 * seed + static_cast<unsigned>(N), rho);
        LqCheckOptions o;
        o.samples = 5;
        const LqCheckResult r = run_lq_check(g, o);
        ASSERT_TRUE(r.analysis.is_potential) << r.analysis.diagnosis;
        EXPECT_EQ(r.potential_not_converged, 0) << N << " players, rho " << rho << ", seed " << seed;
        EXPECT_LT(r.max_state_difference, 1e-9) << N << " players, rho " << rho << ", seed " << seed;
        EXPECT_LT(r.max_control_difference, 1e-9) << N << " players, rho " << rho << ", seed " << seed;
      }
}
