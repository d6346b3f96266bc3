// The ALGAMES-style direct solver: against the exact LQ Nash equilibrium of a game that is not a
// potential game, against the potential solver where both reach the same equilibrium, and
// through the certificate on a non-WCPDG crossing; and the benchmark that compares them.
#include <gtest/gtest.h>

#include <limits>

#include "gameplan/bench/bench.hpp"
#include "gameplan/equilibrium.hpp"
#include "gameplan/games/lq_nash.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/io/solve_options.hpp"
#include "gameplan/solvers/algames.hpp"
#include "gameplan/solvers/mcp.hpp"
#include "solvers/game_kkt.hpp"

using namespace gameplan;

namespace {

Scenario load(const std::string& path) { return load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + path); }

Trajectory zero_controls(const Game& g) {
  Trajectory t;
  t.U = Mat::Zero(g.joint_control_dim(), g.horizon);
  return t;
}

}  // namespace

TEST(Algames, MatchesTheExactNashEquilibriumOfANonPotentialLqGame) {
  const Scenario sc = load("../tests/data/lq_not_potential.yaml");
  ASSERT_FALSE(analyze_potential(sc.game).is_potential);
  const Trajectory exact = LqNashSolver(lq_game_from(sc.game)).solve(sc.game.joint_initial_state());
  AlgamesSolver solver(sc.game, AlgamesOptions::at_tolerance(1e-9));
  Trajectory t = zero_controls(sc.game);
  const AlgamesResult r = solver.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  EXPECT_LE(r.inner_iterations, 3);  // linear-quadratic: Newton is exact up to the regularisation
  EXPECT_LT((t.U - exact.U).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + exact.U.cwiseAbs().maxCoeff()));
  EXPECT_LT((t.X - exact.X).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + exact.X.cwiseAbs().maxCoeff()));
}

TEST(Algames, AgreesWithThePotentialSolverWhereTheEquilibriumIsUnique) {
  // An LQ potential game: one equilibrium, which both solvers and the exact solution share.
  const Scenario sc = load("lq_game.yaml");
  EquilibriumOptions po;
  po.certify = false;
  const EquilibriumResult p = solve_equilibrium(sc.game, po);
  EquilibriumOptions ao = po;
  ao.method = EquilibriumMethod::Algames;
  ao.algames = AlgamesOptions::at_tolerance(1e-9);
  const EquilibriumResult a = solve_equilibrium(sc.game, ao);
  ASSERT_EQ(p.status, SolveStatus::Converged);
  ASSERT_EQ(a.status, SolveStatus::Converged);
  EXPECT_EQ(a.solver, "algames");
  const double size = 1.0 + p.trajectory.U.cwiseAbs().maxCoeff();
  EXPECT_LT((a.trajectory.U - p.trajectory.U).cwiseAbs().maxCoeff(), 1e-6 * size);
  EXPECT_TRUE(std::isnan(a.potential_value));  // it never formed a potential
}

TEST(Algames, FromThePotentialSolversEquilibriumOfTheCrossingEndsAtAnEquilibrium) {
  // The crossing has several equilibria. Started at the potential's answer, the direct solver
  // (its own first-order conditions of every player) starts from zero multipliers, so its first
  // augmented-Lagrangian solve relaxes the collision constraints, which are active there to
  // round-off: measured, a start that differs by 6.5e-15 (the potential solver's round-off
  // after a change in the order of its Riccati sums) made it stay (4.7e-8) or move 0.37 to
  // another certified equilibrium. What must hold is that it converges to an equilibrium.
  const Scenario sc = load("four_unicycles.yaml");
  EquilibriumOptions po;
  po.certify = false;
  const EquilibriumResult p = solve_equilibrium(sc.game, po);
  ASSERT_EQ(p.status, SolveStatus::Converged);
  AlgamesSolver solver(sc.game, AlgamesOptions::at_tolerance(1e-6));
  Trajectory t = p.trajectory;
  const AlgamesResult r = solver.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  const Certificate c = certify(sc.game, t);
  EXPECT_TRUE(c.certified) << c.reason;
}

TEST(Algames, AutoSolvesANonPotentialCrossingDirectlyAndCertifiesIt) {
  const Scenario sc = load("crossing_not_potential.yaml");
  const EquilibriumResult r = solve_equilibrium(sc.game);
  EXPECT_FALSE(r.analysis.is_potential);
  EXPECT_EQ(r.solver, "algames");
  EXPECT_NE(r.method_reason.find("not a WCPDG"), std::string::npos) << r.method_reason;
  EXPECT_EQ(r.status, SolveStatus::Converged);
  ASSERT_TRUE(r.certificate);
  EXPECT_TRUE(r.certificate->certified) << r.certificate->reason;
  EXPECT_TRUE(r.ok());
  EquilibriumOptions potential_only;
  potential_only.method = EquilibriumMethod::Potential;
  const EquilibriumResult none = solve_equilibrium(sc.game, potential_only);
  EXPECT_TRUE(none.solver.empty());
  EXPECT_FALSE(none.ok());
}

// Each player's copy of a shared row sees the same constraint value and starts from the same
// multiplier and penalty, so the copies stay equal: the answers are variational equilibria (one
// price per shared row), as the MCP's are; which is what lets the MCP's crash start seed its
// shared multipliers from them.
TEST(Algames, PlayersCopiesOfASharedRowStayEqual) {
  const Scenario sc = load("four_unicycles.yaml");
  AlgamesSolver solver(sc.game, AlgamesOptions::at_tolerance(1e-6));
  Trajectory t = zero_controls(sc.game);
  t.U.setConstant(1e-3);
  ASSERT_EQ(solver.solve(t).status, SolveStatus::Converged);
  const auto& estimates = solver.multiplier_estimates();
  const detail::GameKkt q(sc.game);  // the same players' problems, in the solver's order
  int rows = 0;
  double largest = 0.0;
  for (size_t a = 0; a < q.player.size(); ++a)
    for (size_t b = a + 1; b < q.player.size(); ++b) {
      const auto& ca = q.player[a]->constraints();
      const auto& cb = q.player[b]->constraints();
      for (size_t i = 0; i < ca.size(); ++i)
        for (size_t j = 0; j < cb.size(); ++j) {
          if (ca[i]->describe() != cb[j]->describe()) continue;  // a row both are in
          EXPECT_EQ(estimates[a][i], estimates[b][j]) << ca[i]->describe();
          largest = std::max(largest, estimates[a][i].maxCoeff());
          ++rows;
        }
    }
  EXPECT_EQ(rows, 6);       // the crossing's six pairs
  EXPECT_GT(largest, 0.0);  // some row is active: the comparison is not of zeros
}

// A NaN in the start is reported as such (not a crash, not a converged answer); controls of the
// wrong size are refused.
template <class Solver>
void expect_bad_starts_reported(const Game& g, Solver& solver, const std::string& what) {
  Trajectory t = zero_controls(g);
  t.U(1, 7) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(solver.solve(t).status, SolveStatus::NonFinite) << what;
  Trajectory wrong;
  wrong.U = Mat::Zero(2, 3);
  EXPECT_THROW(solver.solve(wrong), std::invalid_argument) << what;
}

TEST(Algames, NonFiniteStartIsReportedNotCrashed) {
  const Scenario sc = load("four_unicycles.yaml");
  AlgamesSolver solver(sc.game);
  expect_bad_starts_reported(sc.game, solver, "algames");
  AlgamesOptions bad;
  bad.sufficient_decrease = 2.0;
  EXPECT_THROW(AlgamesSolver(sc.game, bad), std::invalid_argument);
}

// ---- the PATH-style complementarity solver -------------------------------------------------

class McpMethods : public ::testing::TestWithParam<McpMethod> {};

TEST_P(McpMethods, MatchTheExactNashEquilibriumOfANonPotentialLqGame) {
  const Scenario sc = load("../tests/data/lq_not_potential.yaml");
  const Trajectory exact = LqNashSolver(lq_game_from(sc.game)).solve(sc.game.joint_initial_state());
  McpOptions o;
  o.method = GetParam();
  o.regularization = 0.0;  // then one Newton step is exact on a linear-quadratic game
  McpSolver solver(sc.game, o);
  Trajectory t = zero_controls(sc.game);
  const McpResult r = solver.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_EQ(r.method, to_string(GetParam() == McpMethod::Auto ? McpMethod::Semismooth : GetParam()));
  EXPECT_LT((t.U - exact.U).cwiseAbs().maxCoeff(), 1e-8 * (1.0 + exact.U.cwiseAbs().maxCoeff()));
}

INSTANTIATE_TEST_SUITE_P(All, McpMethods,
                         ::testing::Values(McpMethod::Auto, McpMethod::Smoothing, McpMethod::InteriorPoint));

// Every example that is a game the direct solvers take, as `gameplan solve --solver X` runs them
// (restarts from the certificate's best responses), certified. (The MCP on the intersections is
// left out for time: 1 s on intersection.yaml, 7.7 s with a restart on intersection_not_potential.yaml.)
class DirectSolversOnExamples : public ::testing::TestWithParam<std::tuple<const char*, EquilibriumMethod>> {};

TEST_P(DirectSolversOnExamples, AreCertified) {
  const auto [file, method] = GetParam();
  const Scenario sc = load(file);
  SolveOverrides cli;
  cli.solver = method == EquilibriumMethod::Mcp ? "mcp" : "algames";
  const EquilibriumResult r = solve_equilibrium(sc.game, equilibrium_options(sc, cli, true));
  EXPECT_EQ(r.solver, method == EquilibriumMethod::Mcp ? "mcp" : "algames");
  EXPECT_EQ(r.status, SolveStatus::Converged);
  ASSERT_TRUE(r.certificate);
  EXPECT_TRUE(r.certificate->certified) << r.certificate->reason;
}

INSTANTIATE_TEST_SUITE_P(
    Examples, DirectSolversOnExamples,
    ::testing::Values(std::make_tuple("three_unicycles.yaml", EquilibriumMethod::Algames),
                      std::make_tuple("three_unicycles.yaml", EquilibriumMethod::Mcp),
                      std::make_tuple("crossing_not_potential.yaml", EquilibriumMethod::Mcp),
                      std::make_tuple("intersection.yaml", EquilibriumMethod::Algames),
                      std::make_tuple("intersection_not_potential.yaml", EquilibriumMethod::Algames),
                      std::make_tuple("rod_transport.yaml", EquilibriumMethod::Algames),
                      std::make_tuple("four_unicycles.yaml", EquilibriumMethod::Algames),
                      std::make_tuple("four_unicycles.yaml", EquilibriumMethod::Mcp)));

// Random crossings, one solve each from the common start (as gameplan bench runs them): the
// ALGAMES-style solver at 1e-6 with each player's curvature checked reaches certified equilibria.
// (Measured on 200 such starts: 192 certified; these eight seeds are among them.)
TEST(Algames, CertifiesRandomCrossingsFromOneSolve) {
  const Scenario sc = load("four_unicycles.yaml");
  BenchSpec spec;
  for (int sample = 0; sample < 8; ++sample) {
    const EquilibriumResult r = solve_equilibrium(perturbed_game(sc.game, spec, sample), bench_solver_options("algames-tight"));
    EXPECT_EQ(r.status, SolveStatus::Converged) << "sample " << sample;
    ASSERT_TRUE(r.certificate);
    EXPECT_TRUE(r.certificate->certified) << "sample " << sample << ": " << r.certificate->reason;
    EXPECT_EQ(r.restarts, 0);
  }
}

TEST(Mcp, NonFiniteStartIsReportedNotCrashed) {
  const Scenario sc = load("four_unicycles.yaml");
  for (McpMethod m : {McpMethod::Semismooth, McpMethod::Smoothing, McpMethod::InteriorPoint, McpMethod::Ipopt}) {
    McpOptions o;
    o.method = m;
    McpSolver solver(sc.game, o);
    expect_bad_starts_reported(sc.game, solver, to_string(m));
  }
  McpOptions bad;
  bad.barrier_decrease = 1.5;
  EXPECT_THROW(McpSolver(sc.game, bad), std::invalid_argument);
}

TEST(Mcp, AgreesWithThePotentialSolverWhereTheEquilibriumIsUnique) {
  const Scenario sc = load("lq_game.yaml");
  EquilibriumOptions po;
  po.certify = false;
  const EquilibriumResult p = solve_equilibrium(sc.game, po);
  EquilibriumOptions mo = po;
  mo.method = EquilibriumMethod::Mcp;
  const EquilibriumResult m = solve_equilibrium(sc.game, mo);
  ASSERT_EQ(m.status, SolveStatus::Converged);
  EXPECT_EQ(m.solver, "mcp");
  EXPECT_LT((m.trajectory.U - p.trajectory.U).cwiseAbs().maxCoeff(),
            1e-6 * (1.0 + p.trajectory.U.cwiseAbs().maxCoeff()));
}

TEST(Mcp, SolvesTheRodTransportAndTheCertificateAcceptsIt) {
  // An equality (the rod) and inequalities with one shared multiplier per row.
  const Scenario sc = load("rod_transport.yaml");
  EquilibriumOptions mo;
  mo.method = EquilibriumMethod::Mcp;
  const EquilibriumResult m = solve_equilibrium(sc.game, mo);
  EXPECT_EQ(m.solver, "mcp");
  EXPECT_EQ(m.status, SolveStatus::Converged);
  EXPECT_LT(m.max_violation, 1e-6);
  ASSERT_TRUE(m.certificate);
  EXPECT_TRUE(m.certificate->certified) << m.certificate->reason;
}

// The IPOPT form of the same problem (every player's KKT conditions as an NLP): the exact Nash
// equilibrium of an LQ game from zero; on the crossing, after the crash start, the answer the
// stage-wise semismooth method finds, certified.
TEST(Mcp, IpoptFormSolvesTheSameConditions) {
  {
    const Scenario sc = load("../tests/data/lq_not_potential.yaml");
    const Trajectory exact = LqNashSolver(lq_game_from(sc.game)).solve(sc.game.joint_initial_state());
    McpOptions o;
    o.method = McpMethod::Ipopt;
    o.crash = false;
    McpSolver solver(sc.game, o);
    Trajectory t = zero_controls(sc.game);
    const McpResult r = solver.solve(t);
    EXPECT_EQ(r.status, SolveStatus::Converged);
    EXPECT_EQ(r.method, "ipopt");
    EXPECT_LT((t.U - exact.U).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + exact.U.cwiseAbs().maxCoeff()));
  }
  const Scenario sc = load("four_unicycles.yaml");
  EquilibriumOptions o = bench_solver_options("mcp");
  const EquilibriumResult semismooth = solve_equilibrium(sc.game, o);
  o.mcp.method = McpMethod::Ipopt;
  const EquilibriumResult ipopt = solve_equilibrium(sc.game, o);
  ASSERT_EQ(ipopt.status, SolveStatus::Converged);
  ASSERT_TRUE(ipopt.certificate);
  EXPECT_TRUE(ipopt.certificate->certified) << ipopt.certificate->reason;
  ASSERT_EQ(semismooth.status, SolveStatus::Converged);
  EXPECT_LT((ipopt.trajectory.U - semismooth.trajectory.U).cwiseAbs().maxCoeff(), 1e-4);
}

// The semismooth method's local phase: near the answer the unregularised step, kept only where
// it cuts the merit fourfold, replaces the regularised step's linear rate. On random crossings
// (one solve each, as bench runs them) it needs fewer Newton steps, and its answers are certified.
TEST(Mcp, LocalPhaseConvergesInFewerStepsAndItsAnswersAreCertified) {
  const Scenario sc = load("four_unicycles.yaml");
  BenchSpec spec;
  int local_total = 0, regularised_total = 0;
  for (int sample = 0; sample < 4; ++sample) {
    const Game g = perturbed_game(sc.game, spec, sample);
    EquilibriumOptions o = bench_solver_options("mcp");
    const EquilibriumResult local = solve_equilibrium(g, o);
    o.mcp.local_residual = 0.0;
    const EquilibriumResult regularised = solve_equilibrium(g, o);
    ASSERT_EQ(local.status, SolveStatus::Converged) << "sample " << sample;
    ASSERT_EQ(regularised.status, SolveStatus::Converged) << "sample " << sample;
    ASSERT_TRUE(local.certificate);
    EXPECT_TRUE(local.certificate->certified) << "sample " << sample << ": " << local.certificate->reason;
    local_total += local.inner_iterations;
    regularised_total += regularised.inner_iterations;
  }
  EXPECT_LT(2 * local_total, regularised_total) << local_total << " against " << regularised_total;
}

// ---- gameplan bench ----------------------------------------------------------------------


TEST(Bench, SummaryStatisticsOfKnownTimes) {
  std::vector<BenchSample> runs;
  for (int i = 1; i <= 10; ++i) {
    BenchSample b;
    b.sample = i - 1;
    b.solver = "potential";
    b.solve_ms = i;
    b.converged = i != 10;
    b.certified = i <= 8;
    runs.push_back(b);
  }
  const BenchSummary s = summarize("potential", false, runs);
  EXPECT_EQ(s.samples, 10);
  EXPECT_EQ(s.converged, 9);
  EXPECT_EQ(s.certified, 8);
  EXPECT_DOUBLE_EQ(s.mean_ms, 5.5);
  EXPECT_NEAR(s.std_ms, 3.0276503540974917, 1e-12);  // sample standard deviation
  EXPECT_DOUBLE_EQ(s.median_ms, 5.5);
  EXPECT_DOUBLE_EQ(s.p90_ms, 9.0);  // nearest rank
  EXPECT_DOUBLE_EQ(s.p99_ms, 10.0);
  EXPECT_EQ(summarize("algames", false, runs).samples, 0);
}

TEST(Bench, StartsAreSeededPerSampleAndFeasible) {
  const Scenario sc = load("four_unicycles.yaml");
  BenchSpec spec;
  const Game a = perturbed_game(sc.game, spec, 3), b = perturbed_game(sc.game, spec, 3);
  const Game c = perturbed_game(sc.game, spec, 4);
  EXPECT_EQ(a.joint_initial_state(), b.joint_initial_state());
  EXPECT_NE(a.joint_initial_state(), c.joint_initial_state());
  const Vec moved = a.joint_initial_state() - sc.game.joint_initial_state();
  EXPECT_LE(moved.cwiseAbs().maxCoeff(), spec.spread);
  EXPECT_GT(moved.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE(initial_state_violations(a).empty());
  spec.solvers = {"newton"};
  EXPECT_THROW(spec.validate(), std::invalid_argument);
  try {
    bench_solver_options("newton");
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("mcp-interior"), std::string::npos) << e.what();
  }
  spec.solvers = {"auto", "mcp-smoothing", "mcp-interior"};
  EXPECT_NO_THROW(spec.validate());
  EXPECT_EQ(bench_solver_options("auto").method, EquilibriumMethod::Auto);
  EXPECT_EQ(bench_solver_options("mcp-interior").mcp.method, McpMethod::InteriorPoint);
  EXPECT_EQ(bench_solver_options("mcp-ipopt").mcp.method, McpMethod::Ipopt);
  EXPECT_FALSE(bench_solver_options("mcp-ipopt").mcp.crash);  // as its users run it
  EXPECT_TRUE(bench_solver_options("mcp-ipopt-crash").mcp.crash);
}

TEST(Bench, RunsEverySolverOnTheSameStartsAndCountsCertificates) {
  const Scenario sc = load("four_unicycles.yaml");
  BenchSpec spec;
  spec.samples = 2;
  spec.solvers = {"potential", "algames"};
  spec.warm = true;
  int calls = 0;
  const BenchReport r = run_bench(sc.game, spec, [&](int done, int total) {
    ++calls;
    EXPECT_LE(done, total);
  });
  EXPECT_EQ(calls, 2 * 2 + 2);  // cold for both samples, warm for the second
  ASSERT_EQ(r.summaries.size(), 4u);
  EXPECT_EQ(r.summaries[0].solver, "potential");
  EXPECT_EQ(r.summaries[0].samples, 2);
  EXPECT_EQ(r.summaries[0].certified, 2);
  EXPECT_TRUE(r.summaries[2].warm);
  EXPECT_EQ(r.summaries[2].samples, 1);
  for (const auto& b : r.samples) EXPECT_GT(b.solve_ms, 0.0);
}
