// iLQR against problems with known solutions.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <random>

#include "gameplan/games/lq_nash.hpp"
#include "gameplan/solvers/ilqr.hpp"

using namespace gameplan;

namespace {

// A single-player LQ problem: its open-loop Nash equilibrium is the optimal control, so the
// stacked KKT solve is an exact reference for iLQR.
Game single_lq(int T) {
  Game g;
  g.horizon = T;
  g.dt = 0.1;
  Mat A(2, 2), B(2, 1);
  A << 1, 0.1, -0.2, 1.05;
  B << 0, 0.1;
  Agent a;
  a.name = "solo";
  a.dynamics = std::make_shared<LinearDynamics>(A, B);
  a.initial_state = (Vec(2) << 1.0, -0.5).finished();
  a.cost.Q = (Mat(2, 2) << 2, 0.3, 0.3, 1).finished();
  a.cost.Q_terminal = 10 * Mat::Identity(2, 2);
  a.cost.R = Mat::Constant(1, 1, 0.5);
  a.cost.reference = (Vec(2) << 0.5, 0.2).finished();
  g.agents.push_back(a);
  return g;
}

// One unicycle from the origin to `goal` over 5 s (T = 50).
Game solo_unicycle(const Vec& goal, const Mat& Q, const Mat& Q_terminal) {
  Game g;
  g.horizon = 50;
  g.dt = 0.1;
  Agent a;
  a.name = "car";
  a.dynamics = std::make_shared<UnicycleDynamics>(0.1);
  a.initial_state = Vec::Zero(4);
  a.cost.reference = goal;
  a.cost.Q = Q;
  a.cost.Q_terminal = Q_terminal;
  a.cost.R = Mat::Identity(2, 2);
  g.agents.push_back(a);
  return g;
}

}  // namespace

TEST(Ilqr, SolvesLqrExactly) {
  const Game g = single_lq(40);
  const Ocp ocp = make_agent_cost_ocp(g, 0);
  IlqrSolver s(ocp);
  Trajectory t;
  t.U = Mat::Zero(1, 40);
  const IlqrResult r = s.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  EXPECT_LE(r.iterations, 2);  // one Newton step is exact for an LQ problem
  const Trajectory ref = LqNashSolver(lq_game_from(g)).solve(g.joint_initial_state());
  EXPECT_LT((t.U - ref.U).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((t.X - ref.X).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT(r.gradient_norm, 1e-8);
  // Its step statistics: one full step, the model's decrease the actual one (a quadratic).
  EXPECT_EQ(r.steps.accepted, 1);
  EXPECT_EQ(r.steps.full, 1);
  EXPECT_EQ(r.steps.refused + r.steps.not_factored + r.steps.short_steps, 0);
  EXPECT_NEAR(r.steps.mean_alpha(), 1.0, 1e-15);
  EXPECT_NEAR(r.steps.mean_ratio(), 1.0, 1e-6);
}

TEST(Ilqr, SolvesALargeLqrExactly) {
  // 24 states and 20 controls: the Riccati recursion's blocked path (Eigen's factorisation and
  // triangular solves above 16 controls) against the stacked KKT solve.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  const int n = 24, m = 20, T = 20;
  Mat A = Mat::Identity(n, n), B(n, m);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) A(r, c) += 0.05 * uni(rng);
    for (int c = 0; c < m; ++c) B(r, c) = 0.1 * uni(rng);
  }
  Game g;
  g.horizon = T;
  g.dt = 0.1;
  Agent a;
  a.name = "big";
  a.dynamics = std::make_shared<LinearDynamics>(A, B);
  a.initial_state = Vec::LinSpaced(n, -1.0, 1.0);
  a.cost.Q = Mat::Identity(n, n);
  a.cost.Q_terminal = 10 * Mat::Identity(n, n);
  a.cost.R = 0.5 * Mat::Identity(m, m);
  a.cost.reference = Vec::Constant(n, 0.3);
  g.agents.push_back(a);
  const Ocp ocp = make_agent_cost_ocp(g, 0);
  IlqrSolver s(ocp);
  Trajectory t;
  t.U = Mat::Zero(m, T);
  const IlqrResult r = s.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  EXPECT_LE(r.iterations, 2);
  const Trajectory ref = LqNashSolver(lq_game_from(g)).solve(g.joint_initial_state());
  EXPECT_LT((t.U - ref.U).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((t.X - ref.X).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Ilqr, DrivesAUnicycleToItsGoal) {
  const Game g = solo_unicycle((Vec(4) << 2, 1, 0, 0).finished(),
                               Vec((Vec(4) << 0.1, 0.1, 0, 0).finished()).asDiagonal(),
                               Vec((Vec(4) << 100, 100, 0, 10).finished()).asDiagonal());
  const Ocp ocp = make_agent_cost_ocp(g, 0);
  IlqrSolver s(ocp);
  Trajectory t;
  t.U = Mat::Constant(2, 50, 0.01);
  const IlqrResult r = s.solve(t);
  ASSERT_EQ(r.status, SolveStatus::Converged);
  EXPECT_LT((t.X.col(50).head(2) - Vec((Vec(2) << 2, 1).finished())).norm(), 0.05);
  // Every iteration either took a step or raised the regularisation; the lengths are in (0, 1].
  const StepStats& st = r.steps;
  EXPECT_EQ(st.accepted + st.refused + st.not_factored, r.iterations);
  EXPECT_GT(st.accepted, 1);
  EXPECT_LE(st.full, st.accepted);
  EXPECT_GT(st.mean_alpha(), 0.0);
  EXPECT_LE(st.mean_alpha(), 1.0);
  // The adjoint gradient is a real gradient: compare with finite differences of the cost.
  const double J0 = ocp.total_cost(t);
  Trajectory p = t;
  p.U(0, 10) += 1e-6;
  ocp.rollout(p.U, p.X);
  EXPECT_NEAR((ocp.total_cost(p) - J0) / 1e-6, s.last_gradient()(0, 10), 1e-4);
}

TEST(Ilqr, ReportsNonFiniteStarts) {
  const Game g = single_lq(10);
  const Ocp ocp = make_agent_cost_ocp(g, 0);
  IlqrSolver s(ocp);
  Trajectory t;
  t.U = Mat::Zero(1, 10);
  t.U(0, 3) = std::nan("");
  EXPECT_EQ(s.solve(t).status, SolveStatus::NonFinite);
}

TEST(Ilqr, StopsAtTheIterationLimitAndSaysSo) {
  const Game g = solo_unicycle((Vec(4) << -3, 2, 0, 0).finished(), Mat(), 100 * Mat::Identity(4, 4));
  const Ocp ocp = make_agent_cost_ocp(g, 0);
  IlqrOptions o;
  o.max_iterations = 2;
  IlqrSolver s(ocp, o);
  Trajectory t;
  t.U = Mat::Constant(2, 50, 0.01);
  const IlqrResult r = s.solve(t);
  EXPECT_EQ(r.status, SolveStatus::MaxIterations);
  EXPECT_GT(r.gradient_norm, o.gradient_tolerance);
}

TEST(Ilqr, OptionsAreValidated) {
  IlqrOptions o;
  o.armijo = 0.7;
  EXPECT_THROW(o.validate(), std::invalid_argument);
  o = IlqrOptions{};
  o.max_iterations = 0;
  EXPECT_THROW(o.validate(), std::invalid_argument);
}

// With the dynamics' curvature (second_order_dynamics) and exact cost Hessians, the sparse step
// is Newton's step on the cost as a function of the controls, its dynamics curvature weighted by
// the trajectory's costates: from controls 1e-3 off the optimum one step lands within O(1e-6)
// of it. Without the curvature (Gauss-Newton in the dynamics) it lands much farther off.
TEST(Ilqr, TheSparseStepWithDynamicsCurvatureIsNewtons) {
  const Game g = solo_unicycle((Vec(4) << 2, 1, 0, 0).finished(),
                               Vec((Vec(4) << 0.1, 0.1, 0, 0).finished()).asDiagonal(),
                               Vec((Vec(4) << 100, 100, 0, 10).finished()).asDiagonal());
  const Ocp ocp = make_agent_cost_ocp(g, 0);
  const OcpCostObjective exact(ocp, HessianMode::Exact);
  IlqrOptions o;
  o.linear_solver = LinearSolver::Sparse;
  o.hessian = HessianMode::Exact;
  o.second_order_dynamics = true;
  o.gradient_tolerance = 1e-12;
  Trajectory star;
  star.U = Mat::Constant(2, 50, 0.01);
  IlqrSolver full(ocp, o);
  ASSERT_EQ(full.solve(exact, star).status, SolveStatus::Converged);
  Mat pattern(2, 50);
  for (int k = 0; k < 50; ++k) pattern.col(k) << std::sin(0.3 * k), std::cos(0.7 * k);
  auto one_step_error = [&](bool curvature) {
    IlqrOptions one = o;
    one.max_iterations = 1;
    one.second_order_dynamics = curvature;
    IlqrSolver s(ocp, one);
    Trajectory t = star;
    t.U += 1e-3 * pattern;
    const IlqrResult r = s.solve(exact, t);
    EXPECT_EQ(r.linear_solve.used, LinearSolver::Sparse);
    EXPECT_EQ(r.steps.full, 1);
    return (t.U - star.U).cwiseAbs().maxCoeff() / (1e-3 * pattern.cwiseAbs().maxCoeff());
  };
  const double newton = one_step_error(true), gauss_newton = one_step_error(false);
  EXPECT_LT(newton, 1e-2);
  EXPECT_GT(gauss_newton, 10 * newton);
}

TEST(Ilqr, PositiveDefiniteAgreesWithTheHessiansEigenvalues) {
  // Linear dynamics and a quadratic cost with an indefinite state weight: the Hessian in the
  // controls is R + S' Q S exactly (S the rollout's sensitivities), and the backward pass's test
  // must agree with its smallest eigenvalue, on both sides of the boundary.
  const int T = 20;
  Mat A(2, 2), B(2, 1);
  A << 1, 0.1, 0, 1;
  B << 0.005, 0.1;
  int definite = 0, indefinite = 0;
  for (const double r : {1.0, 0.3, 0.1, 0.03, 0.01, 0.003, 1e-3}) {
    Ocp ocp(T, 0.1);
    ocp.add_free_block(std::make_shared<LinearDynamics>(A, B));
    ocp.set_initial_state((Vec(2) << 1.0, 0.0).finished());
    QuadraticCostSpec spec;
    spec.state_indices = {0, 1};
    spec.Q = (Mat(2, 2) << -0.02, 0.0, 0.0, 0.01).finished();
    spec.Q_terminal = spec.Q;
    spec.control_indices = {0};
    spec.R = Mat::Constant(1, 1, r);
    ocp.add_cost(std::make_shared<QuadraticCost>(spec));
    Trajectory t;
    t.U = Mat::Constant(1, T, 0.3);
    ocp.rollout(t.U, t.X);
    Mat S, As, Bs;
    rollout_sensitivities(ocp, t, S, As, Bs);
    Mat Qbig = Mat::Zero(2 * (T + 1), 2 * (T + 1));
    for (int k = 0; k <= T; ++k) Qbig.block(2 * k, 2 * k, 2, 2) = spec.Q;
    const Mat H = r * Mat::Identity(T, T) + S.transpose() * Qbig * S;
    const double lowest = Eigen::SelfAdjointEigenSolver<Mat>(H).eigenvalues().minCoeff();
    ASSERT_GT(std::abs(lowest), 1e-6 * H.norm()) << "r = " << r << ": too close to the boundary to test";
    IlqrSolver s(ocp);
    const OcpCostObjective exact(ocp, HessianMode::Exact);
    EXPECT_EQ(s.positive_definite(exact, t, 1e-12), lowest > 0) << "r = " << r << ", lowest " << lowest;
    (lowest > 0 ? definite : indefinite) += 1;
  }
  EXPECT_GT(definite, 0);
  EXPECT_GT(indefinite, 0);
}
