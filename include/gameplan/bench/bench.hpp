#pragma once
// The random-start benchmark of equilibrium solvers (the paper's speed comparison): N perturbed
// copies of a scenario's game, the same initialization for every solver, each solve timed alone
// and then checked by the Nash certificate. Optionally each sample is solved again warm-started
// from the neighbouring (previous) sample's solution, reported apart.
#include <functional>
#include <string>
#include <vector>

#include "gameplan/equilibrium.hpp"

namespace gameplan {

struct BenchSpec {
  int samples = 200;
  unsigned seed = 1;
  double spread = 0.5;   // positions perturbed uniformly within +-spread (m)
  double heading = 0.3;  // headings (unicycles, cars) within +-heading (rad)
  std::vector<std::string> solvers = {"potential", "algames", "algames-tight", "mcp"};
  bool warm = false;     // also solve each sample from the previous sample's solution
  int jobs = 1;          // samples solved in parallel (throughput; per-solve times then share cores)
  /// The scenario's solve.second_order_dynamics (DDP steps for the potential solver and the
  /// certificate's best responses), as `gameplan solve` applies it.
  bool second_order_dynamics = false;
  /// The cold start of every solver (the scenario's solve.initial_guess, or --initial-guess).
  InitialGuess initial_guess = InitialGuess::Auto;
  /// The potential solver's Newton step (the scenario's solve.linear_solver).
  LinearSolver linear_solver = LinearSolver::Auto;
  /// Sharding over processes (MPI ranks): this process solves the samples s with
  /// s % ranks == rank; merge_runs() on the gathered runs gives the whole report.
  int rank = 0, ranks = 1;
  void validate() const;
};

/// The solvers the benchmark knows, each with its options (bench_solver_description says what
/// each is): "potential" and "auto" run as `gameplan solve` runs them, restarts included; the
/// direct solvers ("algames", "algames-tight", "mcp" and its other methods) run once from the
/// common start.
std::vector<std::string> bench_solver_names();
bool is_bench_solver(const std::string& name);
std::string bench_solver_list();  // the names, comma-separated
std::string bench_solver_description(const std::string& name);
/// Throws std::invalid_argument for an unknown name.
EquilibriumOptions bench_solver_options(const std::string& name);

struct BenchSample {
  int sample = 0;
  std::string solver;
  bool warm = false;
  std::string status;
  bool converged = false;
  bool certified = false;
  double solve_ms = 0.0;        // the solves alone (every restart), not the certificate
  double certificate_ms = 0.0;
  int iterations = 0, inner_iterations = 0;
  int restarts = 0;             // best-response restarts after a failed certificate
};

struct BenchSummary {
  std::string solver;
  bool warm = false;
  int samples = 0, converged = 0, certified = 0;
  // solve time over all samples (converged or not), ms
  double mean_ms = 0, std_ms = 0, median_ms = 0, p90_ms = 0, p99_ms = 0, max_ms = 0;
  double mean_iterations = 0;
  int restarted = 0;  // samples whose solve restarted from a best response
};

struct BenchReport {
  BenchSpec spec;
  std::string scenario;
  std::vector<BenchSample> samples;
  std::vector<BenchSummary> summaries;  // one per solver (and per solver warm, when asked)
  int resampled_starts = 0;  // perturbed starts that violated a constraint and were redrawn
  double wall_ms = 0.0;
};

/// The game of sample `sample`: its agents' positions (and headings) perturbed, redrawn until
/// the start is feasible (at most 100 times; throws if none is). `redraws` counts the redraws.
Game perturbed_game(const Game& game, const BenchSpec& spec, int sample, int* redraws = nullptr);

/// Runs the benchmark; `progress(done, total)` is called after each solve (from one thread).
BenchReport run_bench(const Game& game, const BenchSpec& spec,
                      const std::function<void(int, int)>& progress = {});

/// The report of all runs (gathered from the shards): runs ordered as one process orders them
/// (cold before warm, by sample, by solver), summaries recomputed.
BenchReport merge_runs(const BenchSpec& spec, std::vector<BenchSample> runs, int resampled_starts,
                       double wall_ms);
/// The runs of a bench_json() document (to gather shards).
std::vector<BenchSample> bench_runs_from_json(const std::string& json);

/// Mean, standard deviation, median and percentiles of the samples of one solver.
BenchSummary summarize(const std::string& solver, bool warm, const std::vector<BenchSample>& all);

std::string bench_json(const BenchReport& report);
std::string bench_csv(const BenchReport& report);

}  // namespace gameplan
