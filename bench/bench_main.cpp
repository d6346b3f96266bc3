// Google Benchmark suite: the equilibrium solves of the shipped examples.
#include <benchmark/benchmark.h>

#include "gameplan/equilibrium.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/verify/lq_check.hpp"

#ifndef GAMEPLAN_EXAMPLES_DIR
#define GAMEPLAN_EXAMPLES_DIR "examples"
#endif

namespace {

void solve_example(benchmark::State& state, const char* file) {
  const gameplan::Scenario sc = gameplan::load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + file);
  gameplan::EquilibriumOptions opt;
  opt.certify = false;
  double solve_ms = 0.0;
  for (auto _ : state) {
    const auto r = gameplan::solve_equilibrium(sc.game, opt);
    if (r.status != gameplan::SolveStatus::Converged) state.SkipWithError("did not converge");
    solve_ms += r.solve_time_ms;
    benchmark::DoNotOptimize(r.potential_value);
  }
  state.counters["solve_ms"] = benchmark::Counter(solve_ms / static_cast<double>(state.iterations()));
}

void BM_FourUnicycles(benchmark::State& s) { solve_example(s, "four_unicycles.yaml"); }
void BM_ThreeUnicycles(benchmark::State& s) { solve_example(s, "three_unicycles.yaml"); }
void BM_LqGame(benchmark::State& s) { solve_example(s, "lq_game.yaml"); }
void BM_RodTransport(benchmark::State& s) { solve_example(s, "rod_transport.yaml"); }

BENCHMARK(BM_FourUnicycles)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ThreeUnicycles)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LqGame)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RodTransport)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
