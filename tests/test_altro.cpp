// The constrained solver against problems with known solutions.
#include <gtest/gtest.h>

#include <algorithm>

#include "gameplan/solvers/altro.hpp"
#include "gameplan/verify/stationarity.hpp"
#include "gameplan/verify/certificate.hpp"
#include "solvers/augmented_lagrangian.hpp"

using namespace gameplan;

namespace {

// One scalar integrator x_{k+1} = x_k + u_k pulled towards a far goal.
Ocp scalar_problem(int T, double goal) {
  Ocp ocp(T, 1.0);
  ocp.add_free_block(std::make_shared<SingleIntegratorDynamics>(1, 1.0, 1));
  QuadraticCostSpec s;
  s.state_indices = {0};
  s.Q = Mat::Zero(1, 1);
  s.Q_terminal = Mat::Constant(1, 1, 100.0);
  s.reference = Mat::Constant(1, 1, goal);
  s.control_indices = {0};
  s.R = Mat::Constant(1, 1, 1.0);
  ocp.add_cost(std::make_shared<QuadraticCost>(s));
  return ocp;
}

// The same with |u| <= 0.5, which saturates every control (unconstrained u_k ~ 1.0).
Ocp saturated_problem() {
  Ocp ocp = scalar_problem(10, 10.0);
  ocp.add_constraint(std::make_shared<BoxConstraint>(true, std::vector<int>{0}, Vec::Constant(1, -0.5),
                                                     Vec::Constant(1, 0.5), "bound"));
  return ocp;
}

}  // namespace

TEST(Altro, SaturatedControlBoundIsExact) {
  // Unconstrained, u_k = 100 g / (1 + 100 T) ~ 1.0 per step; with |u| <= 0.5 every control
  // saturates at the bound.
  const Ocp ocp = saturated_problem();
  AltroSolver s(ocp);
  Trajectory t;
  t.U = Mat::Zero(1, 10);
  const AltroResult r = s.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  EXPECT_LT((t.U.array() - 0.5).abs().maxCoeff(), 1e-6);
  EXPECT_LT(r.max_violation, 1e-6);
  // Multipliers: the bound's multiplier equals -dJ/du = 100 (g - x_T) - u at the solution.
  const double xT = t.X(0, 10), expected = 100.0 * (10.0 - xT) - 0.5;
  EXPECT_NEAR(s.multipliers(0)(0, 3) * s.cost_scale(), expected, 1e-3 * expected);
}

TEST(Altro, StateBoundHoldsAlongTheTrajectory) {
  Ocp ocp = scalar_problem(12, 10.0);
  ocp.add_constraint(std::make_shared<BoxConstraint>(false, std::vector<int>{0}, Vec::Constant(1, -INFINITY),
                                                     Vec::Constant(1, 4.0), "wall"));
  AltroSolver s(ocp);
  Trajectory t;
  t.U = Mat::Zero(1, 12);
  const AltroResult r = s.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  EXPECT_LE(t.X.maxCoeff(), 4.0 + 1e-6);
  EXPECT_NEAR(t.X(0, 12), 4.0, 1e-6);  // pressed against the wall at the end
  EXPECT_LT(stationarity(ocp, t).relative, 1e-6);
}

TEST(Altro, RodEqualityBetweenTwoAgents) {
  // Two planar integrators holding a rod of length 0.5 move their midpoint to (2, 1).
  const int T = 20;
  Ocp ocp(T, 0.1);
  ocp.add_free_block(std::make_shared<SingleIntegratorDynamics>(2, 0.1, 2));
  ocp.add_free_block(std::make_shared<SingleIntegratorDynamics>(2, 0.1, 2));
  Vec x0(4);
  x0 << 0, 0, 0.5, 0;
  ocp.set_initial_state(x0);
  for (int a = 0; a < 2; ++a) {
    QuadraticCostSpec s;
    s.state_indices = {2 * a, 2 * a + 1};
    s.Q = Mat::Zero(2, 2);
    s.Q_terminal = 50 * Mat::Identity(2, 2);
    s.reference = (Vec(2) << 2.0 + 0.5 * a, 1.0 + 0.3 * a).finished();  // asks for 0.58 apart
    s.control_indices = {2 * a, 2 * a + 1};
    s.R = Mat::Identity(2, 2);
    ocp.add_cost(std::make_shared<QuadraticCost>(s));
  }
  ocp.add_constraint(std::make_shared<DistanceEqualityConstraint>(std::vector<int>{0, 1},
                                                                  std::vector<int>{2, 3}, 0.5, "rod"));
  AltroSolver s(ocp);
  Trajectory t;
  t.U = Mat::Zero(4, T);
  const AltroResult r = s.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  for (int k = 1; k <= T; ++k)
    EXPECT_NEAR((t.X.col(k).head(2) - t.X.col(k).tail(2)).norm(), 0.5, 1e-7) << "k = " << k;
  EXPECT_LT(stationarity(ocp, t).relative, 1e-6);
}

TEST(Altro, ReportsAnUnreachableConstraint) {
  // x <= -1 at every step from x_0 = 0 with |u| <= 0.1: impossible at k = 1.
  Ocp ocp = scalar_problem(5, 0.0);
  ocp.add_constraint(std::make_shared<BoxConstraint>(false, std::vector<int>{0}, Vec::Constant(1, -INFINITY),
                                                     Vec::Constant(1, -1.0), "wall"));
  ocp.add_constraint(std::make_shared<BoxConstraint>(true, std::vector<int>{0}, Vec::Constant(1, -0.1),
                                                     Vec::Constant(1, 0.1), "bound"));
  AltroOptions o;
  o.max_outer_iterations = 8;
  AltroSolver s(ocp, o);
  Trajectory t;
  t.U = Mat::Zero(1, 5);
  const AltroResult r = s.solve(t);
  EXPECT_EQ(r.status, SolveStatus::ConstraintsNotSatisfied);
  // x_1 <= -1 needs u_0 <= -1 against |u_0| <= 0.1: the two violations add up to 0.9.
  EXPECT_GT(r.max_violation, 0.4);
}

TEST(Altro, UnconstrainedProblemIsPlainIlqr) {
  const Ocp ocp = scalar_problem(10, 3.0);
  AltroSolver s(ocp);
  Trajectory t;
  t.U = Mat::Zero(1, 10);
  const AltroResult r = s.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  EXPECT_EQ(r.outer_iterations, 1);
  // u_k = 100 g / (1 + 100 T) for this problem.
  EXPECT_LT((t.U.array() - 300.0 / 1001.0).abs().maxCoeff(), 1e-9);
}

// The outer loop's stopping test: a slack inequality that the augmented Lagrangian still
// prices (lambda + mu c > 0 with c < 0) is not complementary; an active one, or a slack one
// with no price, is.
TEST(Altro, ComplementarityViolationOfTheAugmentedLagrangian) {
  Ocp ocp = scalar_problem(2, 10.0);
  ocp.add_constraint(std::make_shared<BoxConstraint>(true, std::vector<int>{0}, Vec::Constant(1, -INFINITY),
                                                     Vec::Constant(1, 1.0), "bound"));
  Trajectory t;
  t.U = Mat::Constant(1, 2, 0.5);  // c = u - 1 = -0.5: slack
  ocp.rollout(t.U, t.X);
  std::vector<Mat> lambda{Mat::Zero(1, 3)}, mu{Mat::Constant(1, 3, 1.0)};
  Vec scratch(1);
  EXPECT_EQ(detail::complementarity_violation(ocp, t, lambda, mu, scratch), 0.0);
  lambda[0].setConstant(0.8);  // priced: max(0, 0.8 - 0.5) / 1 = 0.3 -> min(0.5, 0.3)
  EXPECT_NEAR(detail::complementarity_violation(ocp, t, lambda, mu, scratch), 0.3, 1e-15);
  t.U.setConstant(1.0);  // active (c = 0): complementary whatever its price
  ocp.rollout(t.U, t.X);
  EXPECT_EQ(detail::complementarity_violation(ocp, t, lambda, mu, scratch), 0.0);
}

// The Newton tail (exact Hessian of the augmented Lagrangian after the first outer iteration)
// reaches the Gauss-Newton run's solution, and the outer loop goes on to its 1e-8 target.
TEST(Altro, NewtonTailReachesTheGaussNewtonSolution) {
  Ocp ocp = scalar_problem(12, 10.0);
  ocp.add_constraint(std::make_shared<BoxConstraint>(false, std::vector<int>{0}, Vec::Constant(1, -INFINITY),
                                                     Vec::Constant(1, 4.0), "wall"));
  AltroOptions gn;
  gn.newton_tail = false;
  AltroSolver a(ocp, gn), b(ocp);
  Trajectory ta, tb;
  ta.U = tb.U = Mat::Zero(1, 12);
  const AltroResult ra = a.solve(ta), rb = b.solve(tb);
  EXPECT_EQ(ra.status, SolveStatus::Converged);
  EXPECT_EQ(rb.status, SolveStatus::Converged);
  EXPECT_LT((ta.U - tb.U).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT(rb.max_violation, 1e-8);
}

TEST(Altro, StartsFromGivenMultipliers) {
  const Ocp ocp = saturated_problem();
  AltroSolver s(ocp);
  Trajectory cold;
  cold.U = Mat::Zero(1, 10);
  const AltroResult from_zero = s.solve(cold);
  ASSERT_EQ(from_zero.status, SolveStatus::Converged);
  // The first-order test's least-squares multipliers at the solution are the known ones,
  // 100 (g - x_T) - u on every saturated step, in the problem's own units.
  const Stationarity st = stationarity(ocp, cold);
  ASSERT_EQ(st.multipliers.size(), 1u);
  const double expected = 100.0 * (10.0 - cold.X(0, 10)) - 0.5;
  for (int k = 0; k < 10; ++k)
    EXPECT_NEAR(st.multipliers[0].col(k).maxCoeff(), expected, 1e-6 * expected) << "step " << k;
  // Started from them (and zero controls) it reaches the same solution in fewer outer
  // iterations than from zero multipliers.
  Trajectory warm;
  warm.U = Mat::Zero(1, 10);
  const AltroResult seeded = s.solve(warm, st.multipliers);
  EXPECT_EQ(seeded.status, SolveStatus::Converged);
  EXPECT_LT((warm.U - cold.U).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT(seeded.outer_iterations, from_zero.outer_iterations);
  // Multipliers of the wrong shape are refused, naming the term.
  std::vector<Mat> wrong{Mat::Zero(1, 3)};
  try {
    s.solve(warm, wrong);
    FAIL() << "accepted multipliers of the wrong shape";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bound"), std::string::npos) << e.what();
  }
}

// A soft constraint is the exact penalty rho max(0, c): with x_1 = u, J = u^2 / 2 + 50 (x_1 - 2)^2
// and x_1 <= 1 soft at price rho, the hard solution x_1 = 1 has multiplier 99. Above that price
// the soft problem keeps x_1 = 1; below it the answer is where u + 100 (u - 2) + rho = 0.
TEST(Altro, ASoftConstraintIsAnExactPenalty) {
  for (double price : {1000.0, 50.0}) {
    Ocp ocp = scalar_problem(1, 2.0);
    ocp.add_constraint(std::make_shared<BoxConstraint>(false, std::vector<int>{0}, Vec::Constant(1, -INFINITY),
                                                       Vec::Constant(1, 1.0), "soft wall"));
    ocp.set_soft(0, price);
    AltroSolver s(ocp);
    Trajectory t;
    t.U = Mat::Zero(1, 1);
    const AltroResult r = s.solve(t);
    EXPECT_EQ(r.status, SolveStatus::Converged) << "price " << price;
    const double expected = price > 99.0 ? 1.0 : (200.0 - price) / 101.0;
    EXPECT_NEAR(t.X(0, 1), expected, 1e-6) << "price " << price;
    EXPECT_EQ(r.max_violation, 0.0) << "a soft term is not a constraint";
    EXPECT_LE(s.multipliers(0)(0, 1) * s.cost_scale(), price * (1 + 1e-12));
  }
  // A hard x_1 >= 1.5 beside the soft x_1 <= 1 (price 1000): the hard one holds, the soft one
  // pays; the solve converges instead of reporting the pair infeasible.
  Ocp ocp = scalar_problem(1, 2.0);
  ocp.add_constraint(std::make_shared<BoxConstraint>(false, std::vector<int>{0}, Vec::Constant(1, -INFINITY),
                                                     Vec::Constant(1, 1.0), "soft wall"));
  ocp.add_constraint(std::make_shared<BoxConstraint>(false, std::vector<int>{0}, Vec::Constant(1, 1.5),
                                                     Vec::Constant(1, INFINITY), "hard floor"));
  ocp.set_soft(0, 1000.0);
  AltroSolver s(ocp);
  Trajectory t;
  t.U = Mat::Zero(1, 1);
  const AltroResult r = s.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  EXPECT_NEAR(t.X(0, 1), 1.5, 1e-6);
  EXPECT_LE(r.max_violation, 1e-6);
  EXPECT_THROW(ocp.set_soft(2, 1.0), std::invalid_argument);
  EXPECT_THROW(ocp.set_soft(0, -1.0), std::invalid_argument);
}

// The soft row's augmented term: the PHR term inside the multiplier's box, linear with slope
// rho beyond it, continuous with its derivative at the faces (finite differences).
TEST(Altro, TheSoftAugmentedTermIsContinuouslyDifferentiable) {
  const double lambda = 3.0, mu = 10.0, cap = 5.0;
  for (ConstraintKind kind : {ConstraintKind::Inequality, ConstraintKind::Equality})
    for (double c : {-1.0, -0.8, -0.3, 0.0, 0.1, 0.2, 0.5}) {
      const detail::AugmentedRow r = detail::augmented_row(kind, c, lambda, mu, cap);
      const double h = 1e-6;
      const double fd = (detail::augmented_row(kind, c + h, lambda, mu, cap).value -
                         detail::augmented_row(kind, c - h, lambda, mu, cap).value) / (2 * h);
      EXPECT_NEAR(r.gradient, fd, 1e-5) << "c " << c;
      const double s = lambda + mu * c;
      const double lower = kind == ConstraintKind::Equality ? -cap : 0.0;
      EXPECT_NEAR(r.gradient, std::clamp(s, lower, cap), 1e-12) << "c " << c;
      EXPECT_EQ(detail::updated_multiplier(kind, c, lambda, mu, cap), std::clamp(s, lower, cap));
      if (s < cap && s > lower) {  // inside the box: the hard row's term
        EXPECT_EQ(r.value, detail::augmented_row(kind, c, lambda, mu).value);
      }
    }
}
