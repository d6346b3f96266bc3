// The solvers allocate their workspace once: a second solve on the same solver object makes no
// heap allocation at all (counted through the global operator new of this test binary).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "gameplan/game/potential.hpp"
#include "gameplan/io/generate.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/solvers/algames.hpp"
#include "gameplan/solvers/altro.hpp"
#include "gameplan/solvers/mcp.hpp"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace gameplan;

TEST(Allocations, IlqrSolveAllocatesNothing) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/three_unicycles.yaml");
  const Ocp ocp = make_potential_ocp(sc.game, analyze_potential(sc.game));
  IlqrSolver s(ocp);
  Trajectory t;
  t.U = Mat::Constant(ocp.control_dim(), ocp.horizon(), 1e-3);
  const Trajectory start = t;
  s.solve(t);  // sizes everything
  t = start;
  const long before = g_allocations.load();
  const IlqrResult r = s.solve(t);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_EQ(r.status, SolveStatus::Converged);
  EXPECT_GT(r.iterations, 3);
}

// Solves twice from the same start (the first sizes everything) and expects the second to
// allocate nothing and converge.
static void expect_second_altro_solve_allocates_nothing(const Ocp& ocp, const AltroOptions& o) {
  AltroSolver s(ocp, o);
  Trajectory t;
  t.U = Mat::Constant(ocp.control_dim(), ocp.horizon(), 1e-3);
  const Trajectory start = t;
  s.solve(t);
  t = start;
  const long before = g_allocations.load();
  const AltroResult r = s.solve(t);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_EQ(r.status, SolveStatus::Converged);
}

TEST(Allocations, AugmentedLagrangianIterationsAllocateNothing) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/four_unicycles.yaml");
  const Ocp ocp = make_potential_ocp(sc.game, analyze_potential(sc.game));
  AltroOptions o;
  o.projection = false;  // the projection's dense solve is sized by the active set (see altro.hpp)
  expect_second_altro_solve_allocates_nothing(ocp, o);
}

// A crowd culls its pair terms (Ocp::pair_culling): the broad phase's scratch and the priced
// pair lists are sized by the first solve and reused by the next.
TEST(Allocations, ACulledCrowdsIterationsAllocateNothing) {
  CrowdSpec spec;
  spec.agents = 16;
  const Game g = parse_scenario(crowd_scenario(spec), "crowd").game;
  const Ocp ocp = make_potential_ocp(g, analyze_potential(g));
  ASSERT_NE(ocp.pair_culling(), nullptr);
  AltroOptions o;
  o.projection = false;
  o.inner.linear_solver = LinearSolver::Riccati;  // the sparse step re-analyses in each solve
  expect_second_altro_solve_allocates_nothing(ocp, o);
}

// The direct solvers: the stage recursion, the curvature check and the MCP's row elimination
// work in their workspace (the crossing: constraints active, players' Hessians shifted).
template <class Solver>
static long second_solve_allocations(const Game& g, Solver& s, SolveStatus& status) {
  Trajectory t;
  t.U = Mat::Constant(g.joint_control_dim(), g.horizon, 1e-3);
  const Trajectory start = t;
  s.solve(t);
  t = start;
  const long before = g_allocations.load();
  status = s.solve(t).status;
  return g_allocations.load() - before;
}

TEST(Allocations, DirectSolversIterationsAllocateNothing) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/four_unicycles.yaml");
  SolveStatus status = SolveStatus::MaxIterations;
  AlgamesSolver algames(sc.game, AlgamesOptions::at_tolerance(1e-6));
  EXPECT_EQ(second_solve_allocations(sc.game, algames, status), 0);
  EXPECT_EQ(status, SolveStatus::Converged);
  McpSolver mcp(sc.game);
  EXPECT_EQ(second_solve_allocations(sc.game, mcp, status), 0);
  EXPECT_EQ(status, SolveStatus::Converged);
}
