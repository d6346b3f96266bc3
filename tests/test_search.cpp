// The equilibrium search: the mode labels on constructed passings, the crossing's mirror
// equilibria, every answer certified and none twice.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "gameplan/io/generate.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/io/solve_options.hpp"
#include "gameplan/search.hpp"
#include "search/starts.hpp"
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
    EXPECT_NEAR(p.crossing_i, 10.0, 1e-9);  // a reaches the origin at step 10, b at b_at
    EXPECT_NEAR(p.crossing_j, c.b_at, 1e-9);
    EXPECT_NEAR(p.closest_distance, 0.1 * std::sqrt(2.0), 1e-12);
  }
  // What changed between two modes, in the same words.
  const InteractionMode b_first = interaction_mode(g, crossing(true, 8), 0.0), a_first = interaction_mode(g, crossing(true, 12), 0.0);
  EXPECT_EQ(a_first.difference(g, b_first), "a0-a1: a1 on a0's right, a0 first");
  EXPECT_EQ(a_first.difference(g, a_first), "the same passings");
  EXPECT_EQ(InteractionMode{}.difference(g, a_first), "a0-a1: not close");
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
  // The fallback's starts run side by side, but its answer is the first certified start's
  // whichever finished first: the same bits every time.
  o.search_starts = 0;
  o.fallback_starts = 8;
  for (int run = 0; run < 3; ++run) {
    const EquilibriumResult again = solve_equilibrium(g, o);
    EXPECT_EQ(again.trajectory.X, r.trajectory.X) << "run " << run;
    EXPECT_EQ(again.initial_guess, r.initial_guess);
    EXPECT_EQ(again.search_starts, r.search_starts);
  }
}

// One job: the search is reproducible bit for bit.
TEST(Search, OneJobIsReproducible) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/four_unicycles.yaml");
  SearchOptions o;
  o.starts = 8;
  o.jobs = 1;
  const SearchResult a = search_equilibria(sc.game, o), b = search_equilibria(sc.game, o);
  ASSERT_EQ(a.equilibria.size(), b.equilibria.size());
  for (size_t e = 0; e < a.equilibria.size(); ++e) EXPECT_EQ(a.equilibria[e].result.trajectory.X, b.equilibria[e].result.trajectory.X);
  ASSERT_EQ(a.starts.size(), b.starts.size());
  for (size_t s = 0; s < a.starts.size(); ++s) {
    EXPECT_EQ(a.starts[s].description, b.starts[s].description);
    EXPECT_EQ(a.starts[s].equilibrium, b.starts[s].equilibrium);
    EXPECT_EQ(a.starts[s].pruned, b.starts[s].pruned);
  }
}

namespace {

// Largest difference of any agent's position at any step (the search's duplicate measure).
double position_gap(const Game& g, const Trajectory& a, const Trajectory& b) {
  double gap = 0.0;
  for (int i = 0; i < g.num_agents(); ++i)
    for (int p : g.agents[static_cast<size_t>(i)].dynamics->position_indices()) {
      const int row = g.state_offsets()[static_cast<size_t>(i)] + p;
      gap = std::max(gap, (a.X.row(row) - b.X.row(row)).cwiseAbs().maxCoeff());
    }
  return gap;
}

// A gate that answers from a fixed list and records what it was asked.
class ListGate final : public detail::CertificateGate {
 public:
  ListGate(const Game& g, std::vector<Trajectory> known) : game_(g), known_(std::move(known)) {}
  bool certified_already(const Trajectory& t) override {
    ++asked;
    return std::any_of(known_.begin(), known_.end(), [&](const Trajectory& k) { return position_gap(game_, k, t) <= 0.05; });
  }
  void judged(bool certified) override { verdicts.push_back(certified); }
  int asked = 0;
  std::vector<bool> verdicts;

 private:
  const Game& game_;
  std::vector<Trajectory> known_;
};

}  // namespace

// The search's gate between a start's answer and its certificate: an answer onto an equilibrium
// certified already is returned without a certificate of its own (merged); one it does not know
// is certified and the verdict reported back; one that did not converge is not judged at all.
TEST(Search, AnAnswerOntoACertifiedEquilibriumIsMergedWithoutItsOwnCertificate) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/four_unicycles.yaml");
  const Game& g = sc.game;
  const EquilibriumResult first = solve_equilibrium(g, EquilibriumOptions{});
  ASSERT_TRUE(first.ok());
  EquilibriumOptions o;
  o.fallback_starts = 0;
  o.seed = 2;  // another tie-breaking draw: the same equilibrium, not the same bits
  ListGate knows(g, {first.trajectory});
  bool merged = false;
  const EquilibriumResult again = detail::solve_start(g, o, &knows, &merged);
  ASSERT_EQ(again.status, SolveStatus::Converged);
  EXPECT_TRUE(merged);
  EXPECT_FALSE(again.certificate.has_value());
  EXPECT_EQ(knows.asked, 1);
  EXPECT_TRUE(knows.verdicts.empty());

  ListGate knows_nothing(g, {});
  const EquilibriumResult judged = detail::solve_start(g, o, &knows_nothing, &merged);
  EXPECT_FALSE(merged);
  ASSERT_TRUE(judged.certificate.has_value());
  ASSERT_EQ(knows_nothing.verdicts.size(), 1u);
  EXPECT_EQ(knows_nothing.verdicts[0], judged.certificate->certified);

  o.solver.max_outer_iterations = 1;  // cannot converge
  o.solver.inner.max_iterations = 2;
  ListGate unused(g, {first.trajectory});
  const EquilibriumResult stopped = detail::solve_start(g, o, &unused, &merged);
  EXPECT_NE(stopped.status, SolveStatus::Converged);
  EXPECT_FALSE(merged);
  EXPECT_FALSE(stopped.certificate.has_value());
  EXPECT_EQ(unused.asked, 0);
  EXPECT_FALSE(stopped.ok());
}

namespace {

// The search of the README and the CLI: 16 starts, 2 jobs, the scene's own solve options.
SearchResult sixteen_starts(const Scenario& sc) {
  SearchOptions o;
  o.solve = equilibrium_options(sc, SolveOverrides{}, true);
  o.starts = 16;
  o.jobs = 2;
  return search_equilibria(sc.game, o);
}

}  // namespace

// ilqgames' intersection: the cars' paths cross, and which car goes first is the choice a
// lateral offset does not make (the lanes pull it back). The order starts (the first car
// delayed) find both outcomes; each is certified again from its trajectory alone.
TEST(Search, TheIntersectionsTwoOrdersOfTheCarsAreBothFound) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/intersection.yaml");
  const Game& g = sc.game;
  const SearchResult r = sixteen_starts(sc);
  std::set<int> firsts;
  for (const FoundEquilibrium& e : r.equilibria) {
    EXPECT_TRUE(certify(g, e.result.trajectory).certified);
    for (const PairPassing& p : e.mode.pairs)
      if (g.agents[static_cast<size_t>(p.i)].name == "car1" && g.agents[static_cast<size_t>(p.j)].name == "car2")
        firsts.insert(p.first);
  }
  EXPECT_EQ(firsts, (std::set<int>{0, 1})) << r.equilibria.size() << " equilibria; car1 first and car2 first wanted";
  EXPECT_TRUE(std::any_of(r.starts.begin(), r.starts.end(), [](const SearchStart& s) { return s.kind == "order"; }));
}

// A crowd has more close pairs than mode starts: they are flips of one pair at a time on the
// first equilibrium, whose other agents stay where they were. Every answer kept is certified
// again on its own, none twice.
TEST(Search, ACrowdsModeStartsFlipOnePairOfAnEquilibrium) {
  CrowdSpec spec;
  spec.agents = 16;
  spec.seed = 3;
  const Scenario sc = parse_scenario(crowd_scenario(spec), "crowd");
  const Game& g = sc.game;
  const SearchResult r = sixteen_starts(sc);
  int flips = 0;
  for (const SearchStart& s : r.starts)
    if (s.kind == "mode") {
      EXPECT_EQ(s.description.rfind("flipped from the equilibrium of potential ", 0), 0u) << s.description;
      ++flips;
    }
  EXPECT_GE(flips, 4);
  ASSERT_GE(r.equilibria.size(), 2u);
  for (size_t a = 0; a < r.equilibria.size(); ++a) {
    const Certificate c = certify(g, r.equilibria[a].result.trajectory);
    EXPECT_TRUE(c.certified) << "equilibrium " << a << ": " << c.reason;
    for (size_t b = a + 1; b < r.equilibria.size(); ++b)
      EXPECT_GT(position_gap(g, r.equilibria[a].result.trajectory, r.equilibria[b].result.trajectory),
                SearchOptions{}.duplicate_tolerance);
  }
}
