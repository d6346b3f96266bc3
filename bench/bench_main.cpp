// Google Benchmark suite: the equilibrium solves of the shipped examples.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <vector>

#include "gameplan/equilibrium.hpp"
#include "gameplan/fit/sensitivity.hpp"
#include "gameplan/io/parameters.hpp"
#include "gameplan/io/generate.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/mpc/receding_horizon.hpp"
#include "gameplan/verify/certificate.hpp"
#include "gameplan/verify/lq_check.hpp"

#ifndef GAMEPLAN_EXAMPLES_DIR
#define GAMEPLAN_EXAMPLES_DIR "examples"
#endif

namespace {

// The scenario's own solve settings, as `gameplan solve` applies them (DDP steps, cold start).
gameplan::EquilibriumOptions scenario_options(const gameplan::Scenario& sc) {
  gameplan::EquilibriumOptions opt;
  opt.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
  opt.certificate.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
  opt.initial_guess = gameplan::initial_guess_named(sc.solve.initial_guess);
  opt.solver.inner.linear_solver = gameplan::linear_solver_named(sc.solve.linear_solver);
  opt.certify = false;
  return opt;
}

void solve_scenario(benchmark::State& state, const gameplan::Scenario& sc,
                    gameplan::EquilibriumMethod method = gameplan::EquilibriumMethod::Potential,
                    gameplan::OcpBackend backend = gameplan::OcpBackend::Altro,
                    bool decompose = true) {
  gameplan::EquilibriumOptions opt = scenario_options(sc);
  opt.method = method;
  opt.backend = backend;
  opt.decompose = decompose;
  double solve_ms = 0.0, inner = 0.0;
  for (auto _ : state) {
    const auto r = gameplan::solve_equilibrium(sc.game, opt);
    if (r.status != gameplan::SolveStatus::Converged) state.SkipWithError("did not converge");
    solve_ms += r.solve_time_ms;
    inner += r.inner_iterations;
    benchmark::DoNotOptimize(r.potential_value);
  }
  state.counters["solve_ms"] = benchmark::Counter(solve_ms / static_cast<double>(state.iterations()));
  state.counters["inner_iterations"] = benchmark::Counter(inner / static_cast<double>(state.iterations()));
}

void solve_example(benchmark::State& state, const char* file) {
  solve_scenario(state, gameplan::load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + file));
}

// The Nash certificate of the scene's equilibrium, timed alone (the solve is done once, before
// the loop): the solver-core issue asks for a certificate that costs no more than the solve,
// so run it beside the solve's benchmark of the same scene and compare the two in one run.
void certify_scenario(benchmark::State& state, const gameplan::Scenario& sc) {
  const gameplan::EquilibriumOptions opt = scenario_options(sc);
  const auto r = gameplan::solve_equilibrium(sc.game, opt);
  const gameplan::CertificateOptions& co = opt.certificate;
  bool certified = true;
  double inner = 0.0;
  for (auto _ : state) {  // group by group where the solve split the game (as solve_equilibrium)
    const auto c = gameplan::certify_groups(sc.game, r.groups, r.trajectory, co);
    certified = certified && c.certified;
    for (const auto& a : c.agents) inner += a.inner_iterations;
  }
  if (r.status != gameplan::SolveStatus::Converged || !certified) state.SkipWithError("not certified");
  state.counters["solve_ms"] = r.solve_time_ms;
  state.counters["best_response_inner"] = benchmark::Counter(inner / static_cast<double>(state.iterations()));
}

void BM_FourUnicyclesCertificate(benchmark::State& s) {
  certify_scenario(s, gameplan::load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/four_unicycles.yaml"));
}
void BM_IntersectionCertificate(benchmark::State& s) {
  certify_scenario(s, gameplan::load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/intersection.yaml"));
}
void BM_CircleSwapCertificate(benchmark::State& s) {
  gameplan::CircleSwapSpec spec;
  spec.agents = static_cast<int>(s.range(0));
  certify_scenario(s, gameplan::parse_scenario(gameplan::circle_swap_scenario(spec), "circle"));
}
// The certificate of the solo-start answer: the start with which N = 64 converges.
void BM_CircleSwapSoloStartCertificate(benchmark::State& s) {
  gameplan::CircleSwapSpec spec;
  spec.agents = static_cast<int>(s.range(0));
  gameplan::Scenario sc = gameplan::parse_scenario(gameplan::circle_swap_scenario(spec), "circle");
  sc.solve.initial_guess = "solo";
  certify_scenario(s, sc);
}

void BM_FourUnicycles(benchmark::State& s) { solve_example(s, "four_unicycles.yaml"); }
// The crossing's equilibrium sensitivities (ratios to BM_FourUnicycles in one run): the KKT
// system built and factored at the solution, then a VJP (one adjoint solve) or the Jacobian of
// 10 parameters (10 solves); the games at theta +- h for dF/dtheta included.
std::vector<std::string> crossing_parameters(int n) {
  std::vector<std::string> all;
  for (int a = 1; a <= 4; ++a) {
    const std::string agent = "agents.agent" + std::to_string(a) + ".cost.";
    all.insert(all.end(), {agent + "goal.0", agent + "goal.1", agent + "R.0"});
  }
  all.resize(static_cast<size_t>(n));
  return all;
}
void sensitivity_bench(benchmark::State& s, bool jacobian) {
  const auto doc = gameplan::ScenarioDocument::load(std::string(GAMEPLAN_EXAMPLES_DIR) + "/four_unicycles.yaml");
  const auto family = gameplan::parameterized_game(doc, crossing_parameters(static_cast<int>(s.range(0))));
  gameplan::EquilibriumOptions o;
  o.certify = false;
  const gameplan::Trajectory t = gameplan::solve_equilibrium(doc.scenario().game, o).trajectory;
  const gameplan::Mat wx = gameplan::Mat::Ones(t.X.rows(), t.X.cols());
  for (auto _ : s) {
    const gameplan::EquilibriumSensitivity sens(family, t);
    if (jacobian)
      benchmark::DoNotOptimize(sens.jacobian());
    else
      benchmark::DoNotOptimize(sens.vjp(wx, gameplan::Mat()));
  }
}
void BM_FourUnicyclesVjp(benchmark::State& s) { sensitivity_bench(s, false); }
void BM_FourUnicyclesJacobian(benchmark::State& s) { sensitivity_bench(s, true); }
// The same crossing by the direct solvers (ratios to BM_FourUnicycles in one run).
void BM_FourUnicyclesAlgames(benchmark::State& s) {
  solve_scenario(s, gameplan::load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/four_unicycles.yaml"),
                 gameplan::EquilibriumMethod::Algames);
}
void BM_RodTransportMcp(benchmark::State& s) {
  solve_scenario(s, gameplan::load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/rod_transport.yaml"),
                 gameplan::EquilibriumMethod::Mcp);
}
// The potential by IPOPT instead of the ALTRO-style solver (ratios in one run).
void BM_FourUnicyclesIpopt(benchmark::State& s) {
  solve_scenario(s, gameplan::load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/four_unicycles.yaml"),
                 gameplan::EquilibriumMethod::Potential, gameplan::OcpBackend::Ipopt);
}
// The paper's experiment in its receding-horizon loop (examples/quadrotors_rod_humans.yaml):
// one whole run per iteration; the counters are the per-step solve times (warm-started after
// the first step) and, for comparison, cold solves of the same states.
void BM_QuadrotorsMpc(benchmark::State& state) {
  const auto sc = gameplan::load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/quadrotors_rod_humans.yaml");
  gameplan::MpcRunOptions o = gameplan::mpc_run_options(sc);
  o.planner.backend = state.range(0) == 0 ? gameplan::OcpBackend::Altro : gameplan::OcpBackend::Ipopt;
  o.measure_cold = true;
  std::vector<double> warm, cold;
  int flagged = 0;
  bool safe = true;
  for (auto _ : state) {
    const auto run = gameplan::run_receding_horizon(sc.game, o);
    for (const auto& st : run.steps) {
      if (st.plan.warm_started) warm.push_back(st.plan.solve_time_ms);
      if (st.cold) cold.push_back(st.cold->solve_time_ms);
    }
    flagged += run.flagged_steps;
    safe = safe && run.min_clearance >= -1e-6 && run.max_violation <= 1e-6;
  }
  if (!safe) state.SkipWithError("a constraint was violated during the run");
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  auto mean = [](const std::vector<double>& v) {
    double t = 0;
    for (double x : v) t += x;
    return v.empty() ? 0.0 : t / static_cast<double>(v.size());
  };
  state.counters["warm_median_ms"] = median(warm);
  state.counters["warm_mean_ms"] = mean(warm);
  state.counters["warm_max_ms"] = warm.empty() ? 0.0 : *std::max_element(warm.begin(), warm.end());
  state.counters["cold_median_ms"] = median(cold);
  state.counters["flagged_per_run"] = static_cast<double>(flagged) / static_cast<double>(state.iterations());
  state.SetLabel(state.range(0) == 0 ? "altro" : "ipopt");
}
void BM_ThreeUnicycles(benchmark::State& s) { solve_example(s, "three_unicycles.yaml"); }
void BM_LqGame(benchmark::State& s) { solve_example(s, "lq_game.yaml"); }
void BM_RodTransport(benchmark::State& s) { solve_example(s, "rod_transport.yaml"); }

void BM_Intersection(benchmark::State& s) { solve_example(s, "intersection.yaml"); }
// The same scene from zero controls instead of the file's solve.initial_guess: solo.
void BM_IntersectionZeroStart(benchmark::State& s) {
  gameplan::Scenario sc = gameplan::load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/intersection.yaml");
  sc.solve.initial_guess = "zero";
  solve_scenario(s, sc);
}
// The circle swap of N unicycles (gameplan generate circle --agents N), from zero controls
// (the generated file's start) and (SoloStart) from every agent's solo optimum.
gameplan::Scenario circle_swap(benchmark::State& s, const char* initial_guess) {
  gameplan::CircleSwapSpec spec;
  spec.agents = static_cast<int>(s.range(0));
  gameplan::Scenario sc = gameplan::parse_scenario(gameplan::circle_swap_scenario(spec), "circle");
  sc.solve.initial_guess = initial_guess;
  return sc;
}
void BM_CircleSwap(benchmark::State& s) { solve_scenario(s, circle_swap(s, "zero")); }
void BM_CircleSwapSoloStart(benchmark::State& s) { solve_scenario(s, circle_swap(s, "solo")); }
// G four-unicycle crossings 10 m apart (gameplan generate crossings --groups G): solved as G
// interaction groups, and (Whole) as one game, for the ratio in one run.
gameplan::Scenario crossing_grid(benchmark::State& s) {
  gameplan::CrossingGridSpec spec;
  spec.groups = static_cast<int>(s.range(0));
  return gameplan::parse_scenario(gameplan::crossing_grid_scenario(spec), "crossings");
}
void BM_CrossingGrid(benchmark::State& s) { solve_scenario(s, crossing_grid(s)); }
void BM_CrossingGridWhole(benchmark::State& s) {
  solve_scenario(s, crossing_grid(s), gameplan::EquilibriumMethod::Potential, gameplan::OcpBackend::Altro, false);
}
void BM_CrossingGridCertificate(benchmark::State& s) { certify_scenario(s, crossing_grid(s)); }
// Random crowds at constant density (gameplan generate crowd --agents N --seed 1), with the
// Newton step's default choice (auto) and (Sparse) forced to the sparse KKT factorisation.
gameplan::Scenario crowd(benchmark::State& s, const char* linear_solver) {
  gameplan::CrowdSpec spec;
  spec.agents = static_cast<int>(s.range(0));
  gameplan::Scenario sc = gameplan::parse_scenario(gameplan::crowd_scenario(spec), "crowd");
  sc.solve.linear_solver = linear_solver;
  return sc;
}
void BM_Crowd(benchmark::State& s) { solve_scenario(s, crowd(s, "auto")); }
void BM_CrowdSparse(benchmark::State& s) { solve_scenario(s, crowd(s, "sparse")); }
// A random crowd's sensitivities beside its solve (counters): the solve, then the KKT system
// built and factored with a VJP of the 10 first agents' goal x entries, then their Jacobian.
void BM_CrowdSensitivity(benchmark::State& s) {
  gameplan::CrowdSpec spec;
  spec.agents = static_cast<int>(s.range(0));
  const gameplan::ScenarioDocument doc(gameplan::crowd_scenario(spec), "crowd");
  std::vector<std::string> paths;
  for (int i = 0; i < 10 && i < spec.agents; ++i) paths.push_back("agents.p" + std::to_string(i) + ".cost.goal.0");
  const auto family = gameplan::parameterized_game(doc, paths);
  gameplan::EquilibriumOptions o;
  o.certify = false;
  for (auto _ : s) {
    const auto t0 = std::chrono::steady_clock::now();
    const gameplan::EquilibriumResult r = gameplan::solve_equilibrium(doc.scenario().game, o);
    const auto t1 = std::chrono::steady_clock::now();
    const gameplan::EquilibriumSensitivity sens(family, r.trajectory);
    benchmark::DoNotOptimize(sens.vjp(gameplan::Mat::Ones(r.trajectory.X.rows(), r.trajectory.X.cols()), gameplan::Mat()));
    const auto t2 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(sens.jacobian());
    const auto t3 = std::chrono::steady_clock::now();
    const auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
    s.counters["solve_ms"] = ms(t0, t1);
    s.counters["vjp_ms"] = ms(t1, t2);
    s.counters["jacobian10_ms"] = ms(t2, t3) + ms(t1, t2);
    s.counters["active_rows"] = sens.stats().active_rows;
    s.counters["build_ms"] = sens.stats().build_ms;
    s.counters["factor_ms"] = sens.stats().factor_ms;
    s.counters["riccati"] = sens.stats().linear_solve == "riccati";
  }
}
// The sparse KKT factor of a crowd whose agents walk their solo paths (every agent's optimum
// alone: the pairs those paths bring within range are coupled): its size and flops against the
// Riccati's, from one linearisation (one inner iteration), and the time of that iteration.
void BM_CrowdKktFactor(benchmark::State& s) {
  const gameplan::Scenario sc = crowd(s, "sparse");
  gameplan::EquilibriumOptions opt = scenario_options(sc);
  opt.initial_controls = gameplan::Mat::Zero(sc.game.joint_control_dim(), sc.game.horizon);
  const auto uoff = sc.game.control_offsets();
  for (int i = 0; i < sc.game.num_agents(); ++i) {
    const gameplan::Mat u = gameplan::solo_optimum(sc.game, i, opt.solver);
    opt.initial_controls.middleRows(uoff[static_cast<size_t>(i)], u.rows()) = u;
  }
  opt.decompose = false;
  opt.solver.max_outer_iterations = 1;
  opt.solver.inner.max_iterations = 1;
  opt.solver.projection = false;
  gameplan::LinearSolveStats ls;
  for (auto _ : s) ls = gameplan::solve_equilibrium(sc.game, opt).linear_solve;
  s.counters["kkt_nnz"] = ls.matrix_nonzeros;
  s.counters["factor_nnz"] = ls.factor_nonzeros;
  s.counters["factor_flops"] = ls.factor_flops;
  s.counters["riccati_flops"] = ls.riccati_flops;
}

BENCHMARK(BM_FourUnicycles)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FourUnicyclesVjp)->Arg(1)->Arg(10)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FourUnicyclesJacobian)->Arg(10)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CrowdSensitivity)->Arg(32)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_FourUnicyclesAlgames)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_RodTransportMcp)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Intersection)->Unit(benchmark::kMillisecond)->Iterations(5);
// N = 64 from zero controls is left out: with the joint Riccati recursion (dense in the joint
// state, O(N^3) per stage) it ran 30 outer / 15000 inner iterations in 65 minutes without
// converging; from the solo optima it converges in 435 inner iterations, ~19 s, certified.
BENCHMARK(BM_CircleSwap)->Arg(4)->Arg(8)->Arg(16)->Arg(32)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_CircleSwapSoloStart)->Arg(8)->Arg(16)->Arg(32)->Arg(64)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_IntersectionZeroStart)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_FourUnicyclesCertificate)->Unit(benchmark::kMillisecond);
// 64 agents whole took 25 s (252 inner iterations, dense in the joint state): left out.
BENCHMARK(BM_CrossingGrid)->Arg(4)->Arg(16)->Arg(64)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Crowd)->Arg(8)->Arg(16)->Arg(32)->Arg(64)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_CrowdKktFactor)->Arg(16)->Arg(32)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_CrowdSparse)->Arg(8)->Arg(16)->Arg(32)->Arg(64)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_CrossingGridWhole)->Arg(4)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_CrossingGridCertificate)->Arg(16)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_IntersectionCertificate)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_CircleSwapCertificate)->Arg(8)->Arg(16)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_CircleSwapSoloStartCertificate)->Arg(32)->Arg(64)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_FourUnicyclesIpopt)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_QuadrotorsMpc)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_ThreeUnicycles)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LqGame)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RodTransport)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
