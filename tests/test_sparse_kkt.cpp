// The sparse Newton step (one Cholesky of the whole-horizon KKT system) against the Riccati
// recursion and against subproblems with a known answer; crowds, their groups, the workspace
// bound per group, and processes that share a solve.
#include <gtest/gtest.h>

#include <Eigen/LU>

#include <cmath>
#include <condition_variable>
#include <mutex>
#include <random>
#include <thread>

#include "gameplan/equilibrium.hpp"
#include "gameplan/game/decompose.hpp"
#include "gameplan/io/generate.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/solvers/altro.hpp"
#include "gameplan/verify/certificate.hpp"
#include "distributed.hpp"
#include "restart.hpp"
#include "solvers/sparse_kkt.hpp"

using namespace gameplan;

namespace {

std::string example(const std::string& name) { return std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + name; }

struct Solved {
  AltroResult result;
  Trajectory traj;
};

Solved solve_potential(const Game& g, LinearSolver ls) {
  const PotentialAnalysis a = analyze_potential(g);
  const Ocp ocp = make_potential_ocp(g, a);
  AltroOptions o;
  o.inner.linear_solver = ls;
  AltroSolver s(ocp, o);
  Solved out;
  out.traj.U = Mat::Zero(ocp.control_dim(), ocp.horizon());
  // The examples' own tie-breaking start (a seeded perturbation of zero controls).
  for (int k = 0; k < out.traj.U.cols(); ++k)
    for (int r = 0; r < out.traj.U.rows(); ++r) out.traj.U(r, k) = 1e-3 * std::sin(1.0 + 7.0 * r + 3.0 * k);
  out.result = s.solve(out.traj);
  return out;
}

}  // namespace

// One stage, one scalar integrator x_1 = 2 u_0: the reduced Hessian in u_0 is
// luu + B' lxx_1 B, the step -(lu + B' lx_1) / that. A negative one must be refused (the
// inertia), as the Riccati refuses a Quu that is not positive definite.
TEST(SparseKkt, NewtonStepAndInertiaOfAScalarSubproblem) {
  std::vector<FreeBlock> blocks = {FreeBlock{0, 0, 1, 0, 1, 0}};
  detail::SparseKkt kkt(1, blocks, 1, 1);
  std::vector<StageDerivatives> l(2);
  for (auto& d : l) d.resize(1, 1);
  std::vector<Mat> A = {Mat::Constant(1, 1, 1.0)}, B = {Mat::Constant(1, 1, 2.0)};
  l[0].lu(0) = 0.3;
  l[0].luu(0, 0) = -1.0;
  l[1].lx(0) = 0.2;
  l[1].lxx(0, 0) = 0.5;  // reduced Hessian -1 + 4 * 0.5 = 1
  kkt.update_pattern(l, A, B);
  Mat du = Mat::Zero(1, 1), dx = Mat::Zero(1, 2);
  double dV1 = 0;
  ASSERT_TRUE(kkt.solve(0.0, false, du, dx, dV1));
  EXPECT_NEAR(du(0, 0), -0.7, 1e-13);
  EXPECT_NEAR(dx(0, 1), -1.4, 1e-13);
  EXPECT_NEAR(dV1, (0.3 + 2 * 0.2) * -0.7, 1e-13);
  l[0].luu(0, 0) = -3.0;  // reduced Hessian -1: not a descent model
  EXPECT_FALSE(kkt.solve(0.0, false, du, dx, dV1));
  ASSERT_TRUE(kkt.solve(2.0, false, du, dx, dV1));  // regularised back to 1
  EXPECT_NEAR(du(0, 0), -0.7, 1e-13);
  l[0].lu(0) = std::nan("");
  EXPECT_FALSE(kkt.solve(2.0, false, du, dx, dV1));
}

// The multipliers eliminated (S = H + G'G / delta) and refined against the unregularised system
// give the KKT system's own solution: a random convex subproblem of three coupled agents against
// a dense solve of its KKT matrix, by CHOLMOD's simplicial and by its supernodal factorisation;
// and both refuse it once one agent's control curvature is negative enough.
TEST(SparseKkt, StepIsTheDenseKktSolutionWithEitherFactorisation) {
  const int T = 6, N = 3, n = 2, m = 1, nx = N * n, nu = N * m;
  std::vector<FreeBlock> blocks;
  for (int b = 0; b < N; ++b) blocks.push_back(FreeBlock{b * n, b * n, n, b * m, m, b});
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  auto random = [&](int r, int c) {
    Mat M(r, c);
    for (int j = 0; j < c; ++j)
      for (int i = 0; i < r; ++i) M(i, j) = normal(rng);
    return M;
  };
  std::vector<StageDerivatives> l(T + 1);
  std::vector<Mat> A(T, Mat::Zero(nx, nx)), B(T, Mat::Zero(nx, nu));
  for (int k = 0; k <= T; ++k) {
    l[k].resize(nx, nu);
    const Mat P = random(nx + nu, nx + nu);
    const Mat H = P * P.transpose() + Mat::Identity(nx + nu, nx + nu);  // couples every pair
    l[k].lxx = H.topLeftCorner(nx, nx);
    l[k].luu = H.bottomRightCorner(nu, nu);
    l[k].lux = H.bottomLeftCorner(nu, nx);
    l[k].lx = random(nx, 1);
    l[k].lu = random(nu, 1);
    if (k == T) break;
    for (const FreeBlock& b : blocks) {
      A[k].block(b.x, b.x, n, n) = Mat::Identity(n, n) + 0.1 * random(n, n);
      B[k].block(b.x, b.u, n, m) = random(n, m);
    }
  }
  // The dense KKT system over z = (u_0, x_1, u_1, ..., x_T) and the multipliers.
  const int stride = nu + nx, nz = T * stride, nc = T * nx;
  auto u_at = [&](int k) { return k * stride; };
  auto x_at = [&](int k) { return (k - 1) * stride + nu; };
  Mat K = Mat::Zero(nz + nc, nz + nc);
  Vec rhs = Vec::Zero(nz + nc);
  for (int k = 0; k <= T; ++k) {
    if (k < T) {
      K.block(u_at(k), u_at(k), nu, nu) = l[k].luu;
      rhs.segment(u_at(k), nu) = -l[k].lu;
    }
    if (k == 0) continue;
    K.block(x_at(k), x_at(k), nx, nx) = l[k].lxx;
    rhs.segment(x_at(k), nx) = -l[k].lx;
    if (k < T) {
      K.block(u_at(k), x_at(k), nu, nx) = l[k].lux;
      K.block(x_at(k), u_at(k), nx, nu) = l[k].lux.transpose();
    }
  }
  for (int k = 0; k < T; ++k) {
    Mat G = Mat::Zero(nx, nz);
    G.block(0, x_at(k + 1), nx, nx) = Mat::Identity(nx, nx);
    G.block(0, u_at(k), nx, nu) = -B[k];
    if (k > 0) G.block(0, x_at(k), nx, nx) = -A[k];
    K.block(nz + k * nx, 0, nx, nz) = G;
    K.block(0, nz + k * nx, nz, nx) = G.transpose();
  }
  const Vec z = K.fullPivLu().solve(rhs);
  for (detail::Factorization f : {detail::Factorization::Simplicial, detail::Factorization::Supernodal}) {
    detail::SparseKkt kkt(T, blocks, nx, nu, f);
    kkt.update_pattern(l, A, B);
    Mat du = Mat::Zero(nu, T), dx = Mat::Zero(nx, T + 1);
    double dV1 = 0;
    ASSERT_TRUE(kkt.solve(0.0, false, du, dx, dV1));
    double dv = 0.0;
    for (int k = 0; k < T; ++k) {
      EXPECT_LT((du.col(k) - z.segment(u_at(k), nu)).cwiseAbs().maxCoeff(), 1e-10 * z.cwiseAbs().maxCoeff());
      EXPECT_LT((dx.col(k + 1) - z.segment(x_at(k + 1), nx)).cwiseAbs().maxCoeff(), 1e-10 * z.cwiseAbs().maxCoeff());
      dv -= rhs.segment(u_at(k), nu).dot(z.segment(u_at(k), nu)) + rhs.segment(x_at(k + 1), nx).dot(z.segment(x_at(k + 1), nx));
    }
    EXPECT_NEAR(dV1, dv, 1e-10 * std::abs(dv));
    EXPECT_STREQ(kkt.stats().factorization, f == detail::Factorization::Supernodal ? "supernodal" : "simplicial");
    std::vector<StageDerivatives> bad = l;
    bad[2].luu(1, 1) = -1e3;
    kkt.update_pattern(bad, A, B);
    EXPECT_FALSE(kkt.solve(0.0, false, du, dx, dV1));
    EXPECT_GT(kkt.stats().refused, 0);
  }
}

// Linear dynamics (the rod transport: 6-DOF single integrators, a rod of fixed length and
// collision constraints): the sparse step's trial points are the Riccati's, so the whole
// augmented-Lagrangian solve takes the same iterations to the same trajectory.
TEST(SparseKkt, SameIteratesAsTheRiccatiWithLinearDynamics) {
  const Game g = load_scenario(example("rod_transport.yaml")).game;
  const Solved riccati = solve_potential(g, LinearSolver::Riccati);
  const Solved sparse = solve_potential(g, LinearSolver::Sparse);
  ASSERT_EQ(riccati.result.status, SolveStatus::Converged);
  ASSERT_EQ(sparse.result.status, SolveStatus::Converged);
  EXPECT_EQ(sparse.result.linear_solve.used, LinearSolver::Sparse);
  EXPECT_EQ(riccati.result.linear_solve.used, LinearSolver::Riccati);
  EXPECT_EQ(sparse.result.inner_iterations, riccati.result.inner_iterations);
  EXPECT_EQ(sparse.result.outer_iterations, riccati.result.outer_iterations);
  EXPECT_LT((sparse.traj.U - riccati.traj.U).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_NEAR(sparse.result.cost, riccati.result.cost, 1e-9 * std::abs(riccati.result.cost));
  EXPECT_GT(sparse.result.linear_solve.factor_nonzeros, 0);
}

// The LQ game (joint-state costs: every agent's states coupled at every stage): one Newton
// step is the exact minimiser, so iLQR converges after one step with either linear solver.
TEST(SparseKkt, OneNewtonStepSolvesTheLqGame) {
  const Game g = load_scenario(example("lq_game.yaml")).game;
  const Solved riccati = solve_potential(g, LinearSolver::Riccati);
  const Solved sparse = solve_potential(g, LinearSolver::Sparse);
  ASSERT_EQ(sparse.result.status, SolveStatus::Converged);
  EXPECT_LE(sparse.result.inner_iterations, 2);
  EXPECT_EQ(sparse.result.inner_iterations, riccati.result.inner_iterations);
  EXPECT_LT((sparse.traj.U - riccati.traj.U).cwiseAbs().maxCoeff(), 1e-9);
}

// Nonlinear dynamics: the sparse step's line search differs from the Riccati's (its feedback is
// each agent's own), so the iterates differ, but the crossing still converges to a certified
// equilibrium at the same potential.
TEST(SparseKkt, CrossingConvergesAndIsCertifiedWithTheSparseStep) {
  const Scenario sc = load_scenario(example("four_unicycles.yaml"));
  EquilibriumOptions o;
  o.solver.inner.linear_solver = LinearSolver::Sparse;
  const EquilibriumResult sparse = solve_equilibrium(sc.game, o);
  o.solver.inner.linear_solver = LinearSolver::Riccati;
  const EquilibriumResult riccati = solve_equilibrium(sc.game, o);
  ASSERT_TRUE(sparse.ok()) << (sparse.certificate ? sparse.certificate->reason : "");
  EXPECT_EQ(sparse.linear_solve.used, LinearSolver::Sparse);
  EXPECT_NEAR(sparse.potential_value, riccati.potential_value, 1e-6 * std::abs(riccati.potential_value));
}

// auto keeps the Riccati recursion on small scenes (its flops are far fewer than the sparse
// factor's, weighted by their measured rates).
TEST(SparseKkt, AutoKeepsTheRiccatiOnTheCrossing) {
  const Scenario sc = load_scenario(example("four_unicycles.yaml"));
  const EquilibriumResult r = solve_equilibrium(sc.game, EquilibriumOptions{});
  EXPECT_EQ(r.linear_solve.used, LinearSolver::Riccati);
  EXPECT_GT(r.linear_solve.riccati_flops, 0);
}

TEST(Crowd, GeneratedScenesAreSeededSeparatedAndLoad) {
  CrowdSpec spec;
  spec.agents = 12;
  spec.seed = 3;
  const std::string a = crowd_scenario(spec), b = crowd_scenario(spec);
  EXPECT_EQ(a, b);
  spec.seed = 4;
  EXPECT_NE(a, crowd_scenario(spec));
  const Game g = parse_scenario(a, "crowd").game;
  ASSERT_EQ(g.num_agents(), 12);
  const double side = std::sqrt(12 * 9.0);
  for (int i = 0; i < 12; ++i) {
    const Vec& x = g.agents[static_cast<size_t>(i)].initial_state;
    EXPECT_GE(x(0), 0.0);
    EXPECT_LE(x(0), side);
    for (int j = 0; j < i; ++j) {
      const Vec& y = g.agents[static_cast<size_t>(j)].initial_state;
      EXPECT_GE(std::hypot(x(0) - y(0), x(1) - y(1)), 0.5);
      const Mat& gi = g.agents[static_cast<size_t>(i)].cost.reference;
      const Mat& gj = g.agents[static_cast<size_t>(j)].cost.reference;
      EXPECT_GE(std::hypot(gi(0, gi.cols() - 1) - gj(0, gj.cols() - 1), gi(1, gi.cols() - 1) - gj(1, gj.cols() - 1)), 0.5);
    }
  }
  spec.density = 100.0;  // 0.5 m apart in a 0.35 m square: impossible
  EXPECT_THROW(crowd_scenario(spec), std::invalid_argument);
}

// Two agents whose straight paths cross the same point 2 s apart: their boxes overlap, but they
// never come within range at the same step, so they are two groups; the answer shows no
// contact between them.
TEST(Crowd, PathsThatCrossAtDifferentTimesAreSeparateGroups) {
  const Game g = parse_scenario(R"(
name: crossing at different times
horizon: 50
dt: 0.1
agents:
  - {name: A, dynamics: {type: unicycle}, initial_state: [0, 0, 0, 0],
     cost: {goal: [10, 0, 0, 0], Q: [0.1, 0.1, 0, 0], R: [1, 1], Q_terminal: [50, 50, 0, 5]}}
  - {name: B, dynamics: {type: unicycle}, initial_state: [5, -1, 1.5708, 0],
     cost: {goal: [5, 9, 1.5708, 0], Q: [0.1, 0.1, 0, 0], R: [1, 1], Q_terminal: [50, 50, 0, 5]}}
constraints:
  - {type: min_distance, distance: 0.3}
)", "times").game;
  Trajectory rest;
  rest.U = Mat::Zero(g.joint_control_dim(), g.horizon);
  rest.X = g.joint_initial_state().replicate(1, g.horizon + 1);
  EXPECT_EQ(interaction_groups(g, rest, 1.0).size(), 2u);
  EXPECT_EQ(interaction_groups(g, rest, 3.0).size(), 1u);  // within 2.83 m + 0.3 m at s = 0.3
  const EquilibriumResult r = solve_equilibrium(g, EquilibriumOptions{});
  EXPECT_TRUE(r.ok());
  EXPECT_EQ(r.groups.size(), 2u);
  EXPECT_EQ(r.group_merges, 0);
}

// 256 agents in 64 crossings load (the dense workspace of all of them together would be ~5 GB);
// solved together the solver refuses with the figure, before allocating anything.
TEST(Crowd, TheWorkspaceBoundIsPerGroup) {
  CrossingGridSpec spec;
  spec.groups = 64;
  const Scenario sc = parse_scenario(crossing_grid_scenario(spec), "grid");
  EXPECT_EQ(sc.game.num_agents(), 256);
  EquilibriumOptions o;
  o.decompose = false;
  try {
    solve_equilibrium(sc.game, o);
    ADD_FAILURE() << "256 agents solved as one game without the workspace check";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("GB for 256 agents"), std::string::npos) << e.what();
  }
}

// Two crossings 10 m apart, every agent at rest at its start: each agent gains by driving to its
// goal. A restart re-seeds the agents that gain and that no pair term joins (at least one per
// crossing), not just the one that gains most; the re-seeded ones keep out of each other's range.
TEST(Crowd, ARestartReseedsEveryIndependentGainer) {
  CrossingGridSpec spec;
  spec.groups = 2;
  const Game g = parse_scenario(crossing_grid_scenario(spec), "grid").game;
  const Ocp ocp = make_potential_ocp(g, analyze_potential(g));
  Trajectory rest;
  rest.U = Mat::Zero(g.joint_control_dim(), g.horizon);
  ocp.rollout(rest.U, rest.X);
  const Certificate c = certify(g, rest);
  ASSERT_FALSE(c.certified);
  Trajectory t = rest;
  const int n = detail::reseed_gainers(g, &ocp, c, t);
  EXPECT_GE(n, 2);
  // The re-seeded agents are the ones whose controls changed; no two of them meet.
  const auto uoff = g.control_offsets();
  std::vector<std::vector<int>> moved;
  for (int i = 0; i < g.num_agents(); ++i)
    if (t.U.middleRows(uoff[static_cast<size_t>(i)], 2).cwiseAbs().maxCoeff() > 0) moved.push_back({i});
  EXPECT_EQ(static_cast<int>(moved.size()), n);
  ocp.rollout(t.U, t.X);
  std::vector<std::vector<int>> singles;
  for (int i = 0; i < g.num_agents(); ++i) singles.push_back({i});
  for (const auto& [i, j] : cross_group_contacts(g, singles, t)) {
    const bool both = t.U.middleRows(uoff[static_cast<size_t>(i)], 2).cwiseAbs().maxCoeff() > 0 &&
                      t.U.middleRows(uoff[static_cast<size_t>(j)], 2).cwiseAbs().maxCoeff() > 0;
    EXPECT_FALSE(both) << "re-seeded agents " << i << " and " << j << " meet";
  }
  // Without the potential's problem (a direct solver) one agent per restart, as before.
  Trajectory single = rest;
  EXPECT_EQ(detail::reseed_gainers(g, nullptr, c, single), 1);
}

// Random crowds of 8 (gameplan generate crowd --agents 8, seeds 1-3) from the default start:
// converged and certified, in as many inner iterations on every run (deterministic), and few
// (measured 9, 7 and 9 from zero controls when this test was written; 9, 13 (seed 2 is one
// group of 8: the solo start) and 9 with the auto start; the bound leaves room for another
// instruction set's round-off, not for a solver that wanders).
TEST(Crowd, SmallCrowdsAreCertifiedInFewDeterministicIterations) {
  for (unsigned seed = 1; seed <= 3; ++seed) {
    CrowdSpec spec;
    spec.agents = 8;
    spec.seed = seed;
    const Game g = parse_scenario(crowd_scenario(spec), "crowd").game;
    const EquilibriumResult a = solve_equilibrium(g, EquilibriumOptions{});
    const EquilibriumResult b = solve_equilibrium(g, EquilibriumOptions{});
    EXPECT_TRUE(a.ok()) << "seed " << seed << ": " << (a.certificate ? a.certificate->reason : "");
    EXPECT_EQ(a.inner_iterations, b.inner_iterations) << "seed " << seed;
    EXPECT_LE(a.inner_iterations, 30) << "seed " << seed;
    EXPECT_EQ(a.trajectory.U, b.trajectory.U) << "seed " << seed;
  }
}

// Four unicycles crossing 100 m away from everything else (for scenes built around them).
const std::string kFarCrossing = R"(
  - name: c1
    dynamics: {type: unicycle}
    initial_state: [100.0, 0.0, 0.7854, 0.0]
    cost: {goal: [103.0, 3.0, 0.7854, 0.0], Q: [0.1, 0.1, 0.0, 0.0], R: [1.0, 1.0], Q_terminal: [50.0, 50.0, 0.0, 5.0]}
  - name: c2
    dynamics: {type: unicycle}
    initial_state: [103.0, 0.0, 2.3562, 0.0]
    cost: {goal: [100.0, 3.0, 2.3562, 0.0], Q: [0.1, 0.1, 0.0, 0.0], R: [1.0, 1.0], Q_terminal: [50.0, 50.0, 0.0, 5.0]}
  - name: c3
    dynamics: {type: unicycle}
    initial_state: [103.0, 3.0, -2.3562, 0.0]
    cost: {goal: [100.0, 0.0, -2.3562, 0.0], Q: [0.1, 0.1, 0.0, 0.0], R: [1.0, 1.0], Q_terminal: [50.0, 50.0, 0.0, 5.0]}
  - name: c4
    dynamics: {type: unicycle}
    initial_state: [100.0, 3.0, -0.7854, 0.0]
    cost: {goal: [103.0, 0.0, -0.7854, 0.0], Q: [0.1, 0.1, 0.0, 0.0], R: [1.0, 1.0], Q_terminal: [50.0, 50.0, 0.0, 5.0]})";

// A crowd of 16 (seed 1) and the far crossing: a solo start for 16 agents, zero controls for 4,
// two interaction groups.
Game crowd_and_crossing() {
  CrowdSpec spec;
  spec.agents = 16;
  std::string yaml = crowd_scenario(spec);
  const size_t at = yaml.find("\nagents:") + std::string("\nagents:").size();
  yaml.insert(at, kFarCrossing);
  const std::string last = "p15: 1}";  // the crowd's proximity coefficients: the crossing's too
  yaml.replace(yaml.find(last), last.size(), "p15: 1, c1: 1, c2: 1, c3: 1, c4: 1}");
  return parse_scenario(yaml, "crowd and crossing").game;
}

// The default start (auto) per interaction group: a crowd of 16 from its agents' solo optima, a
// crossing of 4 far away from zero controls (its solo paths meet head-on: twice the iterations).
TEST(Crowd, TheAutoStartIsSoloForACrowdAndZeroForASmallGroup) {
  CrowdSpec spec;
  spec.agents = 16;
  const Game g = crowd_and_crossing();
  ASSERT_EQ(g.num_agents(), 20);
  EquilibriumOptions o;
  const EquilibriumResult r = solve_equilibrium(g, o);
  EXPECT_TRUE(r.ok()) << (r.certificate ? r.certificate->reason : "");
  EXPECT_EQ(r.initial_guess.rfind("the solo optima of the 16 agents in interaction groups of 8 or more", 0), 0u)
      << r.initial_guess;
  EXPECT_NE(r.initial_guess.find("zero controls for the other 4"), std::string::npos) << r.initial_guess;
  // The crossing alone (4 agents) and the crowd alone (16) read as zero and solo starts.
  o.certify = false;
  EXPECT_EQ(solve_equilibrium(parse_scenario(crowd_scenario(spec), "crowd").game, o).initial_guess.rfind(
                "every agent's solo optimum", 0),
            0u);
  const Game four = parse_scenario(R"(
horizon: 50
dt: 0.1
agents:)" + kFarCrossing + R"(
constraints:
  - {type: min_distance, distance: 0.3}
)", "crossing").game;
  EXPECT_EQ(solve_equilibrium(four, o).initial_guess.rfind("zero controls", 0), 0u);
  o.initial_guess = InitialGuess::Solo;
  EXPECT_EQ(solve_equilibrium(four, o).initial_guess.rfind("every agent's solo optimum", 0), 0u);
}

// An unconstrained crowd of 32 (proximity costs only) from zero controls: its last steps'
// decrease falls below the cost's round-off at a relative stationarity of ~3e-7, above the
// 1e-7 tolerance. Within the acceptable level (100x) that is convergence, said as such; with the
// acceptable level at the tolerance itself the same solve says it stalled.
TEST(Crowd, ASolveAtTheCostsRoundoffConvergesWithinTheAcceptableLevel) {
  CrowdSpec spec;
  spec.agents = 32;
  std::string yaml = crowd_scenario(spec);
  yaml.erase(yaml.find("\nconstraints:"));
  Game g = parse_scenario(yaml, "free crowd").game;
  ASSERT_TRUE(g.constraints.empty());
  EquilibriumOptions o;
  o.certify = false;
  o.initial_guess = InitialGuess::Zero;
  const EquilibriumResult r = solve_equilibrium(g, o);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  EXPECT_TRUE(r.roundoff_limited);
  EXPECT_GT(r.stationarity, o.solver.inner.gradient_tolerance);
  EXPECT_LE(r.stationarity, 100 * o.solver.inner.gradient_tolerance);
  o.solver.inner.roundoff_acceptable = 1.0;
  const EquilibriumResult strict = solve_equilibrium(g, o);
  EXPECT_EQ(strict.status, SolveStatus::Stalled);
  EXPECT_TRUE(strict.roundoff_limited);
  EXPECT_FALSE(strict.ok());
}

// Processes sharing one solve (ProcessGroup), played by threads: all_gather waits until every
// rank has given its bytes and hands each the whole list.
class ThreadProcesses {
 public:
  explicit ThreadProcesses(int size) : slots_(static_cast<size_t>(size)) {}
  int size() const { return static_cast<int>(slots_.size()); }
  std::vector<std::string> exchange(int rank, const std::string& mine) {
    std::unique_lock<std::mutex> lock(mutex_);
    const long round = round_;
    slots_[static_cast<size_t>(rank)] = mine;
    if (++arrived_ == size()) {
      gathered_ = slots_;
      arrived_ = 0;
      ++round_;
      changed_.notify_all();
    } else {
      changed_.wait(lock, [&] { return round_ != round; });
    }
    return gathered_;  // (the next round cannot end before this rank has come back to it)
  }

 private:
  std::mutex mutex_;
  std::condition_variable changed_;
  std::vector<std::string> slots_, gathered_;
  int arrived_ = 0;
  long round_ = 0;
};

class ThreadRank : public ProcessGroup {
 public:
  ThreadRank(ThreadProcesses& all, int rank) : all_(all), rank_(rank) {}
  int rank() const override { return rank_; }
  int size() const override { return all_.size(); }
  int threads() const override { return 1; }
  std::vector<std::string> all_gather(const std::string& mine) const override { return all_.exchange(rank_, mine); }

 private:
  ThreadProcesses& all_;
  int rank_;
};

// Issue 21, item 5: the interaction groups, the solo optima of the start and the certificate's
// agents shared by two processes give every process the answer of one, to the last bit.
TEST(Processes, TwoProcessesGiveEachTheAnswerOfOne) {
  const Game g = crowd_and_crossing();
  const EquilibriumResult one = solve_equilibrium(g, EquilibriumOptions{});
  ASSERT_TRUE(one.ok());
  ASSERT_EQ(one.groups.size(), 2u);
  ThreadProcesses shared(2);
  std::vector<EquilibriumResult> results(2);
  std::vector<std::thread> ranks;
  for (int r = 0; r < 2; ++r)
    ranks.emplace_back([&, r] {
      const ThreadRank me(shared, r);
      EquilibriumOptions o;
      o.processes = &me;
      results[static_cast<size_t>(r)] = solve_equilibrium(g, o);
    });
  for (auto& t : ranks) t.join();
  for (const EquilibriumResult& r : results) {
    EXPECT_EQ(r.trajectory.U, one.trajectory.U);
    EXPECT_EQ(r.trajectory.X, one.trajectory.X);
    EXPECT_EQ(r.inner_iterations, one.inner_iterations);
    EXPECT_EQ(r.groups, one.groups);
    EXPECT_EQ(r.initial_guess, one.initial_guess);
    ASSERT_TRUE(r.certificate.has_value());
    EXPECT_TRUE(r.certificate->certified);
    ASSERT_EQ(r.certificate->agents.size(), one.certificate->agents.size());
    for (size_t i = 0; i < r.certificate->agents.size(); ++i) {
      const AgentCertificate &a = r.certificate->agents[i], &b = one.certificate->agents[i];
      EXPECT_EQ(a.agent, b.agent);
      EXPECT_EQ(a.best_response_cost, b.best_response_cost) << a.agent;
      EXPECT_EQ(a.stationarity, b.stationarity) << a.agent;
      EXPECT_EQ(a.inner_iterations, b.inner_iterations) << a.agent;
      EXPECT_EQ(a.second_order_sufficient, b.second_order_sufficient) << a.agent;
    }
  }
}

// A job that fails on one process fails on every process, with its error: none is left waiting
// for an exchange the other never reaches.
TEST(Processes, AJobThatThrowsOnOneProcessThrowsOnAll) {
  ThreadProcesses shared(2);
  std::vector<std::string> errors(2);
  std::vector<std::thread> ranks;
  for (int r = 0; r < 2; ++r)
    ranks.emplace_back([&, r] {
      const ThreadRank me(shared, r);
      std::vector<double> out(4, 0.0);
      try {
        detail::run_distributed(
            &me, 4,
            [&](int i) {
              if (i == 3) throw std::invalid_argument("job 3: bad input");
              out[static_cast<size_t>(i)] = i;
            },
            [&](int i, detail::ByteWriter& w) { w.put(out[static_cast<size_t>(i)]); },
            [&](int i, detail::ByteReader& rd) { out[static_cast<size_t>(i)] = rd.real(); });
      } catch (const std::invalid_argument& e) {
        errors[static_cast<size_t>(r)] = e.what();
      }
    });
  for (auto& t : ranks) t.join();
  EXPECT_EQ(errors[0], "job 3: bad input");
  EXPECT_EQ(errors[1], "job 3: bad input");
  // Without a failure every process gets every result.
  ThreadProcesses again(2);
  std::vector<std::vector<double>> outs(2, std::vector<double>(5, -1.0));
  ranks.clear();
  for (int r = 0; r < 2; ++r)
    ranks.emplace_back([&, r] {
      const ThreadRank me(again, r);
      auto& out = outs[static_cast<size_t>(r)];
      detail::run_distributed(
          &me, 5, [&](int i) { out[static_cast<size_t>(i)] = 10.0 * i + r; },
          [&](int i, detail::ByteWriter& w) { w.put(out[static_cast<size_t>(i)]); },
          [&](int i, detail::ByteReader& rd) { out[static_cast<size_t>(i)] = rd.real(); });
    });
  for (auto& t : ranks) t.join();
  EXPECT_EQ(outs[0], outs[1]);
  EXPECT_EQ(outs[0], (std::vector<double>{0.0, 11.0, 20.0, 31.0, 40.0}));  // job i on process i mod 2
}

// The progress a long solve reports (EquilibriumOptions::progress): the start, the potential
// solver's outer iterations, then every agent the certificate judged; and the answer is the one
// a solve without a display gives.
TEST(Crowd, ASolveReportsItsProgressAndTheAnswerIsTheSame) {
  const Game g = crowd_and_crossing();
  const EquilibriumResult quiet = solve_equilibrium(g, EquilibriumOptions{});
  std::vector<SolveProgress> seen;
  EquilibriumOptions o;
  o.progress = [&seen](const SolveProgress& p) { seen.push_back(p); };
  const EquilibriumResult r = solve_equilibrium(g, o);
  EXPECT_EQ(r.trajectory.U, quiet.trajectory.U);
  EXPECT_EQ(r.inner_iterations, quiet.inner_iterations);
  ASSERT_GE(seen.size(), 3u);
  EXPECT_EQ(seen.front().phase, SolveProgress::Phase::Start);
  int solving = 0, judged = 0;
  for (const SolveProgress& p : seen) {
    if (p.phase == SolveProgress::Phase::Solve) {
      ++solving;
      EXPECT_GE(p.solver.outer_iterations, 1);
      if (judged > 0) {  // solving again after a certificate: only a restart does
        EXPECT_GT(p.restarts, 0);
        judged = 0;
      }
    }
    if (p.phase == SolveProgress::Phase::Certificate) {
      EXPECT_EQ(p.judged, judged + 1);  // one agent at a time, counted over the whole game
      judged = p.judged;
      EXPECT_EQ(p.agents, g.num_agents());
    }
  }
  EXPECT_GE(solving, r.iterations);  // every outer iteration of every group
  EXPECT_EQ(judged, g.num_agents());
  EXPECT_EQ(seen.back().restarts, r.restarts);
}
