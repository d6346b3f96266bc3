// The broad phase over pair terms (src/ocp/pair_culling.hpp): it keeps every pair term that can
// be non-zero, and a problem that skips the others evaluates, differentiates and solves to the
// same numbers, bit for bit, as the whole one.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gameplan/game/potential.hpp"
#include "gameplan/io/generate.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/solvers/altro.hpp"
#include "ocp/pair_culling.hpp"

using namespace gameplan;

namespace {

Game crowd(int agents, unsigned seed) {
  CrowdSpec spec;
  spec.agents = agents;
  spec.seed = seed;
  return parse_scenario(crowd_scenario(spec), "crowd").game;
}

// A trajectory from small smooth controls: the crowd's agents start 0.5 m or more apart, so some
// pairs are within the proximity cost's 1 m and most are not.
Trajectory wiggle(const Ocp& ocp, double amplitude) {
  Trajectory t;
  t.U.resize(ocp.control_dim(), ocp.horizon());
  for (int k = 0; k < t.U.cols(); ++k)
    for (int r = 0; r < t.U.rows(); ++r) t.U(r, k) = amplitude * std::sin(1.0 + 7.0 * r + 3.0 * k);
  ocp.rollout(t.U, t.X);
  return t;
}

void expect_same_model(const StageDerivatives& a, const StageDerivatives& b, int k) {
  EXPECT_EQ(a.value, b.value) << "stage " << k;
  EXPECT_EQ(a.lx, b.lx) << "stage " << k;
  EXPECT_EQ(a.lu, b.lu) << "stage " << k;
  EXPECT_EQ(a.lxx, b.lxx) << "stage " << k;
  EXPECT_EQ(a.luu, b.luu) << "stage " << k;
  EXPECT_EQ(a.lux, b.lux) << "stage " << k;
}

}  // namespace

TEST(PairCulling, OnlyProblemsWithManyAgentsCullAndOffMeansOff) {
  const Game four = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/four_unicycles.yaml").game;
  EXPECT_EQ(make_potential_ocp(four, analyze_potential(four)).pair_culling(), nullptr);
  const Game g = crowd(16, 1);
  Ocp ocp = make_potential_ocp(g, analyze_potential(g));
  const detail::PairCulling* pc = ocp.pair_culling();
  ASSERT_NE(pc, nullptr);
  EXPECT_EQ(pc->pair_constraints().size(), 16u * 15u / 2u);  // one minimum distance per pair
  EXPECT_TRUE(pc->static_pairs_known());
  ocp.set_pair_culling(false);
  EXPECT_EQ(ocp.pair_culling(), nullptr);
}

// Against brute force: every pair term closer than its range is kept, and nothing far beyond
// it, for positions spread over many scales (the grid's cells are the largest range).
TEST(PairCulling, TheBroadPhaseKeepsExactlyThePairTermsInRange) {
  const Game g = crowd(32, 3);
  const Ocp ocp = make_potential_ocp(g, analyze_potential(g));
  const detail::PairCulling* pc = ocp.pair_culling();
  ASSERT_NE(pc, nullptr);
  std::mt19937_64 rng(5);
  std::vector<int> terms;
  for (double spread : {0.2, 1.0, 3.0, 17.0, -40.0}) {
    std::uniform_real_distribution<double> pos(std::min(0.0, spread), std::max(0.0, spread));
    Vec x = Vec::Zero(ocp.state_dim());
    for (const DynamicsBlock& b : ocp.blocks()) {
      x(b.state_offset) = pos(rng);
      x(b.state_offset + 1) = pos(rng);
    }
    for (int kind = 0; kind < 2; ++kind) {
      ASSERT_TRUE(kind == 0 ? pc->costs_at(x, terms) : pc->constraints_at(x, nullptr, terms));
      ASSERT_TRUE(std::is_sorted(terms.begin(), terms.end()));
      const size_t n = kind == 0 ? ocp.costs().size() : ocp.constraints().size();
      size_t kept_pairs = 0, in_range = 0;
      for (size_t t = 0; t < n; ++t) {
        PairReach r;
        const bool pair = kind == 0 ? ocp.costs()[t]->pair_reach(r) : ocp.constraints()[t]->pair_reach(r);
        const bool kept = std::binary_search(terms.begin(), terms.end(), static_cast<int>(t));
        if (!pair) {
          EXPECT_TRUE(kept) << "term " << t << ": not a pair term, always evaluated";
          continue;
        }
        const double d = position_distance(x, *r.a, *r.b);
        in_range += d < r.range;
        kept_pairs += kept;
        if (d < r.range) {
          EXPECT_TRUE(kept) << "term " << t << " at " << d << " m, range " << r.range;
        }
        if (d > r.range * (1 + 1e-6)) {
          EXPECT_FALSE(kept) << "term " << t << " at " << d << " m";
        }
      }
      EXPECT_EQ(kept_pairs, in_range) << "spread " << spread;
    }
  }
  // A position the grid cannot place (NaN, beyond 1e15 cells) is not culled: the whole list.
  Vec x = Vec::Zero(ocp.state_dim());
  x(0) = std::nan("");
  EXPECT_FALSE(pc->costs_at(x, terms));
  x(0) = 1e308;
  EXPECT_FALSE(pc->constraints_at(x, nullptr, terms));
}

// Values, stage models and violations of a crowd, culled and whole: equal bit for bit, in and
// out of range, with NaN and 1e308 positions included.
TEST(PairCulling, TheCulledStageModelsAreTheWholeOnesBitForBit) {
  const Game g = crowd(16, 2);
  const Ocp on = make_potential_ocp(g, analyze_potential(g));
  Ocp off = on;
  off.set_pair_culling(false);
  ASSERT_NE(on.pair_culling(), nullptr);
  for (double amplitude : {1e-3, 0.5, 3.0}) {
    const Trajectory t = wiggle(on, amplitude);
    StageDerivatives a, b;
    a.resize(on.state_dim(), on.control_dim());
    b.resize(on.state_dim(), on.control_dim());
    for (int k = 0; k <= on.horizon(); ++k) {
      const CVecRef u = k < on.horizon() ? CVecRef(t.U.col(k)) : CVecRef(on.no_control());
      if (k < on.horizon()) EXPECT_EQ(on.stage_cost(k, t.X.col(k), u), off.stage_cost(k, t.X.col(k), u));
      else EXPECT_EQ(on.terminal_cost(t.X.col(k)), off.terminal_cost(t.X.col(k)));
      for (HessianMode mode : {HessianMode::Exact, HessianMode::GaussNewton}) {
        on.cost_derivatives(k, t.X.col(k), u, mode, a);
        off.cost_derivatives(k, t.X.col(k), u, mode, b);
        expect_same_model(a, b, k);
        EXPECT_TRUE(a.pairs_known);
        EXPECT_FALSE(b.pairs_known);
      }
    }
    EXPECT_EQ(on.total_cost(t), off.total_cost(t));
    EXPECT_EQ(on.max_violation(t), off.max_violation(t));
  }
  Trajectory bad = wiggle(on, 0.5);
  for (double v : {std::nan(""), 1e308}) {
    bad.X(0, 7) = v;
    const double c_on = on.stage_cost(7, bad.X.col(7), bad.U.col(7)), c_off = off.stage_cost(7, bad.X.col(7), bad.U.col(7));
    EXPECT_TRUE(c_on == c_off || (std::isnan(c_on) && std::isnan(c_off))) << v;
  }
}

// The augmented-Lagrangian solve of a crowd whose minimum distances become active (so pair terms
// are priced, and some priced ones move out of range): the same iterates culled or not, with
// either Newton step.
TEST(PairCulling, ACrowdTakesTheSameIteratesCulledOrNot) {
  const Game g = crowd(16, 1);
  const Ocp on = make_potential_ocp(g, analyze_potential(g));
  Ocp off = on;
  off.set_pair_culling(false);
  for (LinearSolver ls : {LinearSolver::Riccati, LinearSolver::Sparse}) {
    AltroOptions o;
    o.inner.linear_solver = ls;
    AltroSolver s_on(on, o), s_off(off, o);
    Trajectory a = wiggle(on, 1e-3), b = a;
    const AltroResult r_on = s_on.solve(a), r_off = s_off.solve(b);
    EXPECT_EQ(r_on.status, SolveStatus::Converged) << to_string(ls);
    EXPECT_EQ(r_on.status, r_off.status) << to_string(ls);
    EXPECT_EQ(r_on.outer_iterations, r_off.outer_iterations) << to_string(ls);
    EXPECT_EQ(r_on.inner_iterations, r_off.inner_iterations) << to_string(ls);
    EXPECT_EQ(a.U, b.U) << to_string(ls);
    EXPECT_EQ(a.X, b.X) << to_string(ls);
    // The constraints were active (else the priced lists were never exercised).
    double priced = 0.0;
    for (size_t t = 0; t < on.constraints().size(); ++t) priced = std::max(priced, s_on.multipliers(t).maxCoeff());
    EXPECT_GT(priced, 0.0) << to_string(ls);
  }
}
