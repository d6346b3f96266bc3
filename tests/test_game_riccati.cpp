// The stage recursion for the direct solvers' Newton step (game_riccati.hpp) against a general
// sparse LU of the same matrix, on games with unicycles, cars and single integrators; and the
// per-player curvature check of game_newton.hpp.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SparseLU>
#include <random>

#include "gameplan/io/scenario.hpp"
#include "solvers/game_kkt.hpp"
#include "solvers/game_newton.hpp"
#include "solvers/game_riccati.hpp"

using namespace gameplan;

namespace {

Scenario load(const std::string& path) { return load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + path); }

// A point away from any solution: random controls, their rollout, random multipliers.
Vec random_point(detail::GameKkt& q, std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 0.3);
  Mat U(q.nu, q.T);
  for (int i = 0; i < U.size(); ++i) U.data()[i] = n(rng);
  Vec z = Vec::Zero(q.stage_unknowns());
  q.from_controls(U, z);
  for (int k = 0; k < q.T; ++k)
    for (int p = 0; p < q.N; ++p)
      for (int i = 0; i < q.nx; ++i) z(q.mu(p, k) + i) = n(rng);
  return z;
}

}  // namespace

class GameRiccatiStep : public ::testing::TestWithParam<const char*> {};

TEST_P(GameRiccatiStep, EqualsTheSparseLuSolveOfTheSameMatrix) {
  const Scenario sc = load(GetParam());
  detail::GameKkt q(sc.game);
  for (int p = 0; p < q.N; ++p)
    q.objective.push_back(std::make_unique<OcpCostObjective>(*q.player[static_cast<size_t>(p)], HessianMode::Exact));
  std::mt19937 rng(11);
  detail::GameRiccati riccati(q);
  for (int trial = 0; trial < 3; ++trial) {
    const Vec z = random_point(q, rng);
    Vec G = Vec::Zero(q.stage_unknowns());
    q.residual(z, G);
    std::vector<Eigen::Triplet<double>> entries;
    q.linearize(z, 1e-3);
    q.emit_jacobian([&](int r, int c, double v) { entries.emplace_back(r, c, v); });
    Eigen::SparseMatrix<double> J(q.stage_unknowns(), q.stage_unknowns());
    J.setFromTriplets(entries.begin(), entries.end());
    Eigen::SparseLU<Eigen::SparseMatrix<double>> lu(J);
    ASSERT_EQ(lu.info(), Eigen::Success);
    const Vec reference = lu.solve(-G);
    ASSERT_TRUE(riccati.factorize(q)) << "stage " << riccati.failed_stage();
    Vec dz = Vec::Zero(q.stage_unknowns());
    riccati.solve(q, G, dz);
    const double scale = 1.0 + reference.cwiseAbs().maxCoeff();
    EXPECT_LT((dz - reference).cwiseAbs().maxCoeff(), 1e-8 * scale) << "trial " << trial;
    EXPECT_LT((J * dz + G).cwiseAbs().maxCoeff(), 1e-8 * (1.0 + G.cwiseAbs().maxCoeff()));
  }
}

INSTANTIATE_TEST_SUITE_P(Examples, GameRiccatiStep,
                         ::testing::Values("four_unicycles.yaml", "three_unicycles.yaml", "intersection.yaml",
                                           "rod_transport.yaml", "lq_game.yaml"));

// The curvature check: on a convex LQ game nothing is shifted and the step is the recursion's;
// with one player's Hessian made negative definite only that player is shifted, and the step
// solves the shifted system exactly.
TEST(GameNewton, ShiftsOnlyThePlayerWhoseOwnProblemIsNotConvex) {
  const Scenario sc = load("../tests/data/lq_not_potential.yaml");
  detail::GameKkt q(sc.game);
  for (int p = 0; p < q.N; ++p)
    q.objective.push_back(std::make_unique<OcpCostObjective>(*q.player[static_cast<size_t>(p)], HessianMode::Exact));
  std::mt19937 rng(5);
  const Vec z = random_point(q, rng);
  Vec G = Vec::Zero(q.stage_unknowns()), dz = G;
  q.residual(z, G);
  detail::GameNewton newton(q);
  detail::GameNewtonStats stats;
  q.linearize(z, 0.0);
  ASSERT_TRUE(newton.step(G, dz, stats));
  EXPECT_EQ(stats.shifted_players, 0);
  EXPECT_FALSE(stats.sparse_fallback);

  q.linearize(z, 0.0);
  for (int k = 0; k <= q.T; ++k) {  // player 1 (index 0) now maximises: its own Hessian negated
    auto& st = q.stages[static_cast<size_t>(k)];
    if (k < q.T) st.Quu.row(0) = -st.Quu.row(0), st.Qux.row(0) = -st.Qux.row(0);
    if (k >= 1) st.Qxx[0] = -st.Qxx[0], st.Qxu[0] = -st.Qxu[0];
  }
  ASSERT_TRUE(newton.step(G, dz, stats));
  EXPECT_EQ(stats.shifted_players, 1);
  EXPECT_GT(stats.largest_shift, 0.0);
  // The shifted blocks are left in q: the step must solve exactly that matrix.
  std::vector<Eigen::Triplet<double>> entries;
  q.emit_jacobian([&](int r, int c, double v) { entries.emplace_back(r, c, v); });
  Eigen::SparseMatrix<double> J(q.stage_unknowns(), q.stage_unknowns());
  J.setFromTriplets(entries.begin(), entries.end());
  EXPECT_LT((J * dz + G).cwiseAbs().maxCoeff(), 1e-8 * (1.0 + G.cwiseAbs().maxCoeff()));
}

// The curvature check against the definition: player p's reduced Hessian (its controls only,
// the others' held, the linearised dynamics substituted) built densely, its smallest eigenvalue
// against whether step() shifted p. Some players' Hessians negated at random, so both verdicts
// occur; on three unicycles (the proximity cost is indefinite) and on cars.
TEST(GameNewton, CurvatureCheckAgreesWithTheDenseReducedHessian) {
  for (const char* file : {"three_unicycles.yaml", "intersection.yaml"}) {
    const Scenario sc = load(file);
    detail::GameKkt q(sc.game);
    for (int p = 0; p < q.N; ++p)
      q.objective.push_back(std::make_unique<OcpCostObjective>(*q.player[static_cast<size_t>(p)], HessianMode::Exact));
    detail::GameNewton newton(q);
    std::mt19937 rng(3);
    int shifted_seen = 0, kept_seen = 0;
    for (int trial = 0; trial < 10; ++trial) {
      const Vec z = random_point(q, rng);
      Vec G = Vec::Zero(q.stage_unknowns()), dz = G;
      q.residual(z, G);
      q.linearize(z, 0.0);
      int expected = 0;
      for (int p = 0; p < q.N; ++p) {
        const size_t pi = static_cast<size_t>(p);
        // The state part of p's Hessian scaled by -0.01 .. -100 (its control part kept): whether
        // p's problem stays convex then depends on how the dynamics carry controls into states.
        const double scale = (rng() & 1u) != 0u ? 1.0 : -std::pow(10.0, static_cast<double>(rng() % 5) - 2.0);
        for (int k = 0; k <= q.T; ++k) {
          auto& st = q.stages[static_cast<size_t>(k)];
          if (k < q.T) st.Qux.middleRows(q.uoff[pi], q.m[pi]) *= std::abs(scale);
          if (k >= 1) st.Qxx[pi] *= scale, st.Qxu[pi] *= std::abs(scale);
        }
        // Columns: du_p at each stage; dX rolled out through the joint linearised dynamics.
        const int mp = q.m[pi], uo = q.uoff[pi], cols = q.T * mp;
        std::vector<Mat> dX(static_cast<size_t>(q.T + 1), Mat::Zero(q.nx, cols));
        Mat dU = Mat::Identity(cols, cols);
        for (int k = 0; k < q.T; ++k) {
          const auto& st = q.stages[static_cast<size_t>(k)];
          dX[static_cast<size_t>(k + 1)] =
              st.A * dX[static_cast<size_t>(k)] + st.B.middleCols(uo, mp) * dU.middleRows(k * mp, mp);
        }
        Mat R = Mat::Zero(cols, cols);
        for (int k = 0; k <= q.T; ++k) {
          const auto& st = q.stages[static_cast<size_t>(k)];
          const Mat& x = dX[static_cast<size_t>(k)];
          if (k >= 1) R += x.transpose() * st.Qxx[pi] * x;
          if (k < q.T) {
            const auto u = dU.middleRows(k * mp, mp);
            R += u.transpose() * st.Quu.block(uo, uo, mp, mp) * u;
            const Mat cross = u.transpose() * st.Qux.middleRows(uo, mp) * x;
            R += cross + cross.transpose();
          }
        }
        const double smallest = Eigen::SelfAdjointEigenSolver<Mat>(0.5 * (R + R.transpose())).eigenvalues()(0);
        ASSERT_GT(std::abs(smallest), 1e-9) << file << " trial " << trial << " player " << p;
        expected += smallest < 0;
      }
      detail::GameNewtonStats stats;
      newton.step(G, dz, stats);
      EXPECT_EQ(stats.shifted_players, expected) << file << " trial " << trial;
      shifted_seen += expected;
      kept_seen += q.N - expected;
    }
    EXPECT_GT(shifted_seen, 0) << file;
    EXPECT_GT(kept_seen, 0) << file;
  }
}
