// The equilibrium search: the mode labels on constructed passings, the crossing's mirror
// equilibria, every answer certified and none twice.
#include <gtest/gtest.h>

#include <cmath>

#include "gameplan/io/scenario.hpp"
#include "gameplan/search.hpp"
#include "test_games.hpp"

using namespace gameplan;

namespace {

// Two planar integrators joined by a proximity term: a drives east along y = 0 and reaches the
// origin at step 10; b drives along x = 0, northward (from the south) or southward, and
// reaches the origin at step `b_at`.
Trajectory crossing(bool b_from_south, int b_at) {
  Trajectory t;
  t.X = Mat::Zero(4, 21);
  t.U = Mat::Zero(4, 20);
  for (int k = 0; k <= 20; ++k) {
    t.X(0, k) = -1.0 + 0.1 * k;
    t.X(3, k) = (b_from_south ? 0.1 : -0.1) * (k - b_at);
  }
  return t;
}

}  // namespace

// Who went first is the order of the crossing times; the side, the sign of the cross product of
// a's motion with b's relative position at the closest approach (computed by hand in each case).
TEST(Modes, TheLabelsOfATwoAgentCrossingAreRightInAllFourCases) {
  const Game g = test::integrator_game(Mat::Constant(2, 2, 1.0), 20, 0.5);
  struct Case {
    bool south;
    int b_at;
    int side, first;
  };
  for (const Case c : {Case{true, 8, +1, 1}, Case{true, 12, -1, 0}, Case{false, 8, -1, 1}, Case{false, 12, +1, 0}}) {
    const InteractionMode m = interaction_mode(g, crossing(c.south, c.b_at), 0.0);
    ASSERT_EQ(m.pairs.size(), 1u);
    const PairPassing& p = m.pairs[0];
    EXPECT_EQ(p.side, c.side) << (c.south ? "from the south" : "from the north") << ", b at the origin at " << c.b_at;
    EXPECT_EQ(p.first, c.first) << (c.south ? "from the south" : "from the north") << ", b at the origin at " << c.b_at;
    EXPECT_EQ(p.closest_step, (10 + c.b_at) / 2);
    EXPECT_NEAR(p.closest_distance, 0.1 * std::sqrt(2.0), 1e-12);
  }
  // Head-on, b 0.2 m to a's left: the paths never cross.
  Trajectory t = crossing(true, 8);
  for (int k = 0; k <= 20; ++k) {
    t.X(2, k) = 1.0 - 0.1 * k;
    t.X(3, k) = 0.2;
  }
  const InteractionMode head_on = interaction_mode(g, t, 0.0);
  ASSERT_EQ(head_on.pairs.size(), 1u);
  EXPECT_EQ(head_on.pairs[0].side, 1);
  EXPECT_EQ(head_on.pairs[0].first, -1);
  EXPECT_NE(head_on.describe(g).find("a1 on a0's left, paths do not cross"), std::string::npos) << head_on.describe(g);
  // Farther apart than the range plus the margin: no pair to label.
  for (int k = 0; k <= 20; ++k) t.X(3, k) = 2.0;
  EXPECT_TRUE(interaction_mode(g, t, 0.5).pairs.empty());
}

// The crossing is symmetric under the reflection across its diagonal (x <-> y, agent2 <->
// agent4): everyone turning left and everyone turning right are mirror equilibria of equal
// potential. The search finds both; every answer is certified on its own and none twice.
TEST(Search, TheCrossingsMirrorEquilibriaAreFoundCertifiedAndDistinct) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/four_unicycles.yaml");
  const Game& g = sc.game;
  SearchOptions o;
  o.starts = 16;
  o.jobs = 2;
  int calls = 0;
  o.progress = [&](const SearchProgress& p) {
    ++calls;
    EXPECT_LE(p.solved, 16);
  };
  const SearchResult r = search_equilibria(g, o);
  EXPECT_GT(calls, 0);
  ASSERT_GE(r.equilibria.size(), 2u);
  EXPECT_LE(r.solved, 16);
  EXPECT_EQ(static_cast<int>(r.starts.size()), r.solved + r.pruned);
  auto mirrored = [&](const Trajectory& t) {
    Mat X = t.X;
    const int swap[4] = {0, 3, 2, 1};
    for (int i = 0; i < 4; ++i) {
      X.row(4 * i + 0) = t.X.row(4 * swap[i] + 1);
      X.row(4 * i + 1) = t.X.row(4 * swap[i] + 0);
      X.row(4 * i + 2) = M_PI / 2 - t.X.row(4 * swap[i] + 2).array();
      X.row(4 * i + 3) = t.X.row(4 * swap[i] + 3);
    }
    return X;
  };
  bool mirror_pair = false;
  for (size_t a = 0; a < r.equilibria.size(); ++a) {
    const EquilibriumResult& ea = r.equilibria[a].result;
    EXPECT_TRUE(ea.ok());
    if (a > 0) {
      EXPECT_LE(r.equilibria[a - 1].result.potential_value, ea.potential_value) << "not ranked";
    }
    // Certified again, from its trajectory alone.
    const Certificate c = certify(g, ea.trajectory);
    EXPECT_TRUE(c.certified) << "equilibrium " << a << ": " << c.reason;
    for (size_t b = a + 1; b < r.equilibria.size(); ++b) {
      const EquilibriumResult& eb = r.equilibria[b].result;
      const Mat m = mirrored(eb.trajectory);
      double gap = 0, mirror_gap = 0;
      for (int i = 0; i < 4; ++i)
        for (int p = 0; p < 2; ++p) {
          gap = std::max(gap, (ea.trajectory.X.row(4 * i + p) - eb.trajectory.X.row(4 * i + p)).cwiseAbs().maxCoeff());
          mirror_gap = std::max(mirror_gap, (ea.trajectory.X.row(4 * i + p) - m.row(4 * i + p)).cwiseAbs().maxCoeff());
        }
      EXPECT_GT(gap, o.duplicate_tolerance) << "equilibria " << a << " and " << b << " are one";
      if (mirror_gap < 1e-3 && std::abs(ea.potential_value - eb.potential_value) <= 1e-6 * std::abs(ea.potential_value))
        mirror_pair = true;
    }
  }
  EXPECT_TRUE(mirror_pair) << r.equilibria.size() << " equilibria, no two mirror images of equal potential";
  for (const SearchStart& s : r.starts) {
    if (s.equilibrium >= 0) {
      EXPECT_TRUE(s.certified);
      EXPECT_LT(s.equilibrium, static_cast<int>(r.equilibria.size()));
    }
  }
}

TEST(Search, OptionsAreChecked) {
  const Game g = test::integrator_game(Mat::Constant(2, 2, 1.0), 10, 0.5);
  SearchOptions o;
  o.starts = 0;
  EXPECT_THROW(search_equilibria(g, o), std::invalid_argument);
  o = SearchOptions{};
  o.duplicate_tolerance = std::nan("");
  EXPECT_THROW(search_equilibria(g, o), std::invalid_argument);
  o = SearchOptions{};
  o.jobs = -1;
  EXPECT_THROW(search_equilibria(g, o), std::invalid_argument);
}

// Head-on and exactly symmetric (no tie-breaking), without restarts: the solve ends at the
// saddle where both push straight at each other, which the certificate rejects. The search's
// further starts (the pairs' ways of passing) give a certified equilibrium instead; asked to
// search, the solve returns the lowest potential among what its starts found.
TEST(Search, ASolveThatIsNotCertifiedGoesOnWithTheSearchsStarts) {
  const Game g = test::integrator_game((Mat(2, 2) << 0, 1, 1, 0).finished(), 20, 1.5);
  EquilibriumOptions o;
  o.perturbation = 0.0;
  o.max_restarts = 0;
  o.fallback_starts = 0;
  const EquilibriumResult stalled = solve_equilibrium(g, o);
  ASSERT_EQ(stalled.status, SolveStatus::Converged);
  ASSERT_FALSE(stalled.ok()) << "the symmetric start no longer ends at the saddle";
  EXPECT_EQ(stalled.search_starts, 0);
  o.fallback_starts = 8;
  const EquilibriumResult r = solve_equilibrium(g, o);
  EXPECT_TRUE(r.ok()) << r.initial_guess;
  EXPECT_GT(r.search_starts, 0);
  EXPECT_LE(r.search_starts, 8);
  EXPECT_NE(r.initial_guess.find("the search's"), std::string::npos) << r.initial_guess;
  EXPECT_LT(r.potential_value, stalled.potential_value);
  EXPECT_TRUE(certify(g, r.trajectory).certified);
  o.fallback_starts = 0;
  o.search_starts = 8;
  const EquilibriumResult best = solve_equilibrium(g, o);
  EXPECT_TRUE(best.ok());
  EXPECT_LE(best.potential_value, r.potential_value * (1 + 1e-9));
  EXPECT_GE(best.search_found, 2) << "passing left and passing right";
  o.search_starts = -1;
  EXPECT_THROW(solve_equilibrium(g, o), std::invalid_argument);
}
