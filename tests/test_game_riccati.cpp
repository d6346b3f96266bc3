// The stage recursion for the direct solvers' Newton step (game_riccati.hpp) against a general
// sparse LU of the same matrix, on games with unicycles, cars and single integrators; and the
// per-player curvature check of game_newton.hpp.
#include <gtest/gtest.h>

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
