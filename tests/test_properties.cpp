// Properties of the verdicts on random small games: a certified equilibrium moved by a relative
// 1e-4 is not certified, and the same game with its costs scaled by 1e-12 or 1e12 gets the same
// solution and the same verdict.
#include <gtest/gtest.h>

#include <random>

#include "gameplan/equilibrium.hpp"
#include "test_games.hpp"

using namespace gameplan;
using namespace gameplan::test;

namespace {

// Two or three unicycles crossing with proximity costs (Lemma 4 coefficients), input bounds and
// a minimum distance: random starts, goals and coefficients.
Game random_unicycle_game(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const int N = 2 + static_cast<int>(seed % 2);
  Game g;
  g.name = "random unicycles";
  g.horizon = 30;
  g.dt = 0.1;
  for (int i = 0; i < N; ++i) {
    const double a = 2 * M_PI * (i + 0.3 * u01(rng)) / N;
    Agent ag;
    ag.name = "u";
    ag.name += std::to_string(i);
    ag.dynamics = std::make_shared<UnicycleDynamics>(g.dt);
    ag.initial_state = (Vec(4) << 2 * std::cos(a), 2 * std::sin(a), a + M_PI, 0.1).finished();
    ag.cost.reference = (Vec(4) << -2 * std::cos(a), -2 * std::sin(a), a + M_PI, 0).finished();
    ag.cost.Q = Vec((Vec(4) << 0.1, 0.1, 0, 0).finished()).asDiagonal();
    ag.cost.R = (0.5 + u01(rng)) * Mat::Identity(2, 2);
    ag.cost.Q_terminal = Vec((Vec(4) << 20, 20, 0, 2).finished()).asDiagonal();
    g.agents.push_back(ag);
  }
  std::vector<double> c(static_cast<size_t>(N));
  for (auto& v : c) v = 0.5 + 5 * u01(rng);
  for (int i = 0; i < N; ++i)
    for (int j = i + 1; j < N; ++j) {
      Interaction in;
      in.i = i;
      in.j = j;
      in.d_m = 1.0;
      in.c_ij.assign(static_cast<size_t>(g.horizon + 1), c[static_cast<size_t>(i)]);
      in.c_ji.assign(static_cast<size_t>(g.horizon + 1), c[static_cast<size_t>(j)]);
      g.interactions.push_back(in);
      SharedConstraint md;
      md.kind = SharedConstraint::Kind::MinDistance;
      md.agents = {i, j};
      md.distance = 0.4;
      g.constraints.push_back(md);
    }
  for (int i = 0; i < N; ++i) {
    SharedConstraint b;
    b.kind = SharedConstraint::Kind::ControlBounds;
    b.agents = {i};
    b.lower = Vec::Constant(2, -2.0);
    b.upper = Vec::Constant(2, 2.0);
    g.constraints.push_back(b);
  }
  return g;
}

Game scaled(Game g, double s) {
  for (auto& a : g.agents) {
    a.cost.Q *= s;
    a.cost.R *= s;
    a.cost.Q_terminal *= s;
  }
  for (auto& jc : g.joint_costs) {
    jc.Q *= s;
    jc.Q_terminal *= s;
  }
  for (auto& in : g.interactions)
    for (auto* c : {&in.c_ij, &in.c_ji})
      for (double& v : *c) v *= s;
  return g;
}

std::vector<Game> random_games() {
  std::vector<Game> games;
  for (unsigned seed = 0; seed < 4; ++seed) games.push_back(random_unicycle_game(seed));
  for (unsigned seed = 0; seed < 3; ++seed)
    games.push_back(random_potential_lq_game(3, (Vec(3) << 1, 2.5, 0.4).finished(), 50 + seed, 20));
  return games;
}

}  // namespace

TEST(Properties, AnEquilibriumMovedByARelative1e4IsNotCertified) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n01(0.0, 1.0);
  int checked = 0;
  for (const Game& g : random_games()) {
    const EquilibriumResult r = solve_equilibrium(g);
    ASSERT_TRUE(r.ok()) << g.name << ": " << (r.certificate ? r.certificate->reason : to_string(r.status));
    const auto uoff = g.control_offsets();
    for (int i = 0; i < g.num_agents(); ++i) {
      Trajectory moved = r.trajectory;
      const int m = g.agents[static_cast<size_t>(i)].dynamics->control_dim();
      auto Ui = moved.U.middleRows(uoff[static_cast<size_t>(i)], m);
      const double size = Ui.cwiseAbs().maxCoeff();
      for (int row = 0; row < Ui.rows(); ++row)
        for (int k = 0; k < Ui.cols(); ++k) Ui(row, k) += 1e-4 * size * n01(rng);
      make_agent_cost_ocp(g, 0).rollout(moved.U, moved.X);
      const Certificate c = certify(g, moved);
      EXPECT_FALSE(c.certified) << g.name << ", agent " << i << " moved: max relative gain "
                                << c.max_relative_improvement << ", stationarity " << c.max_stationarity;
      ++checked;
    }
  }
  EXPECT_GE(checked, 15);
}

TEST(Properties, CostsScaledBy1e12Or1eMinus12GiveTheSameSolutionAndVerdict) {
  int strict = 0;  // agents whose second-order test passed (so that its comparison means something)
  for (const Game& g : random_games()) {
    const EquilibriumResult base = solve_equilibrium(g);
    if (base.certificate)
      for (const AgentCertificate& a : base.certificate->agents) strict += a.second_order_sufficient;
    for (double s : {1e-12, 1e12}) {
      const EquilibriumResult r = solve_equilibrium(scaled(g, s));
      EXPECT_EQ(r.status, base.status) << g.name << " x " << s;
      ASSERT_TRUE(r.certificate && base.certificate);
      EXPECT_EQ(r.certificate->certified, base.certificate->certified) << g.name << " x " << s << ": "
                                                                       << r.certificate->reason;
      for (size_t i = 0; i < r.certificate->agents.size(); ++i)  // the second-order test too
        EXPECT_EQ(r.certificate->agents[i].second_order_sufficient,
                  base.certificate->agents[i].second_order_sufficient) << g.name << " x " << s << ", agent " << i;
      const double dx = (r.trajectory.X - base.trajectory.X).cwiseAbs().maxCoeff();
      EXPECT_LT(dx, 1e-6 * (1.0 + base.trajectory.X.cwiseAbs().maxCoeff())) << g.name << " x " << s;
      for (size_t i = 0; i < r.agent_costs.size(); ++i)
        EXPECT_NEAR(r.agent_costs[i] / s, base.agent_costs[i], 1e-6 * std::abs(base.agent_costs[i]));
    }
  }
  EXPECT_GT(strict, 0);
}
