// gameplan bench: the solvers from N random starts of a scenario, with the Nash certificate.
#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <vector>

#include "cli_common.hpp"
#include "mpi_session.hpp"
#include "gameplan/bench/bench.hpp"
#include "gameplan/io/scenario.hpp"

namespace gameplan::cli {

namespace {

struct BenchArgs {
  std::string scenario, out, csv, plot, solvers = "potential,algames,algames-tight,mcp";
  std::string initial_guess;  // empty: the scenario's solve.initial_guess
  bool json = false;
  BenchSpec spec;
};

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

void print_table(const BenchReport& r, const Scenario& sc) {
  const BenchSpec& s = r.spec;
  fmt::print("gameplan bench: {} ({})\n", sc.game.name, r.scenario);
  fmt::print("  {} random starts (seed {}; positions +-{} m, headings +-{} rad; {} redrawn as "
             "infeasible), {}\n",
             s.samples, s.seed, s.spread, s.heading, r.resampled_starts,
             s.ranks > 1  ? fmt::format("sharded over {} MPI processes (times share cores where they share a machine)", s.ranks)
             : s.jobs == 1 ? "one solve at a time"
                           : fmt::format("{} jobs in parallel (throughput run: times share cores)", s.jobs));
  fmt::print("  cold start: {}\n", s.initial_guess == InitialGuess::Solo
                                        ? "every agent's solo optimum (its time counted in the solve's)"
                                    : s.initial_guess == InitialGuess::Zero
                                        ? "zero controls"
                                        : fmt::format("auto (the solo optima of the agents in interaction groups of {} or "
                                                      "more, their time counted in the solve's; zero controls for the others)",
                                                      kSoloStartGroup));
  fmt::print("  solve time only (every restart counted; the certificate is timed apart), over all "
             "samples, in ms\n\n");
  fmt::print("  {:<24}{:>10}{:>10}{:>10}{:>23}{:>10}{:>10}{:>10}{:>10}\n", "solver", "converged",
             "certified", "restarted", "mean +- std", "median", "p90", "p99", "max");
  for (const auto& m : r.summaries)
    fmt::print("  {:<24}{:>6}/{:<3}{:>6}/{:<3}{:>7}   {:>10.2f} +- {:<9.2f}{:>10.2f}{:>10.2f}{:>10.2f}{:>10.2f}\n",
               m.warm ? m.solver + " (warm)" : m.solver, m.converged, m.samples, m.certified,
               m.samples, m.restarted, m.mean_ms, m.std_ms, m.median_ms, m.p90_ms, m.p99_ms, m.max_ms);
  const BenchSummary* potential = nullptr;
  for (const auto& m : r.summaries)
    if (m.solver == "potential" && !m.warm) potential = &m;
  if (potential && potential->mean_ms > 0) {
    fmt::print("\n");
    for (const auto& m : r.summaries)
      if (!m.warm && m.solver != "potential")
        fmt::print("  potential vs {}: {:.1f}x faster (mean), {:.1f}x (median)\n", m.solver,
                   m.mean_ms / potential->mean_ms, m.median_ms / potential->median_ms);
  }
  fmt::print("\n  solvers: ");
  for (size_t i = 0; i < s.solvers.size(); ++i)
    fmt::print("{}{} = {}", i ? "; " : "", s.solvers[i], bench_solver_description(s.solvers[i]));
  fmt::print("\n  wall time {:.1f} s\n", r.wall_ms / 1000.0);
}

int run_bench_command(BenchArgs& a) {
  // Under mpirun each rank solves its share of the samples; rank 0 gathers every run and
  // reports alone, the same content as one process (timings aside).
  const MpiSession mpi;
  a.spec.rank = mpi.rank();
  a.spec.ranks = mpi.size();
  if (!a.out.empty()) check_output_path(a.out, "--out");
  if (!a.csv.empty()) check_output_path(a.csv, "--csv");
  if (!a.plot.empty()) check_output_path(a.plot, "--plot", kFigureExtensions);
  a.spec.solvers = split_list(a.solvers);
  for (const auto& s : a.spec.solvers) {
    if (!is_bench_solver(s))
      throw UsageError("--solvers: unknown solver '" + s + "' (known: " + bench_solver_list() + ")");
  }
  const Scenario sc = load_scenario_warned(a.scenario);
  const bool bar = isatty(STDERR_FILENO) != 0 && mpi.rank() == 0;
  BenchSpec spec = a.spec;
  spec.second_order_dynamics = sc.solve.second_order_dynamics;
  spec.initial_guess = initial_guess_named(a.initial_guess.empty() ? sc.solve.initial_guess : a.initial_guess);
  spec.linear_solver = linear_solver_named(sc.solve.linear_solver);
  BenchReport r = run_bench(sc.game, spec, [&](int done, int total) {
    if (!bar) return;
    const int width = 40, filled = width * done / total;
    fmt::print(stderr, "\r  [{}{}] {}/{} solves", std::string(static_cast<size_t>(filled), '#'),
               std::string(static_cast<size_t>(width - filled), '.'), done, total);
    if (done == total) fmt::print(stderr, "\n");
    std::fflush(stderr);
  });
  r.scenario = a.scenario;
  if (mpi.active()) {
    const std::vector<std::string> shards = mpi.gather(bench_json(r));
    if (mpi.rank() != 0) return kOk;  // rank 0 reports
    std::vector<BenchSample> runs;
    for (const auto& shard : shards) {
      auto part = bench_runs_from_json(shard);
      runs.insert(runs.end(), part.begin(), part.end());
    }
    const double wall = r.wall_ms;
    const int redrawn = r.resampled_starts;
    r = merge_runs(a.spec, std::move(runs), redrawn, wall);
    r.scenario = a.scenario;
  }
  const std::string json = bench_json(r);
  if (!a.out.empty()) write_file_atomically(a.out, json);
  if (!a.csv.empty()) write_file_atomically(a.csv, bench_csv(r));
  if (!a.plot.empty()) plot_from_json("bench", a.out, json, a.plot);
  if (a.json) {
    std::printf("%s\n", json.c_str());
  } else {
    print_table(r, sc);
    if (!a.out.empty()) fmt::print("  {:<10}{}\n", "report", a.out);
    if (!a.csv.empty()) fmt::print("  {:<10}{}\n", "csv", a.csv);
    if (!a.plot.empty()) fmt::print("  {:<10}{}\n", "figure", a.plot);
  }
  return kOk;
}

}  // namespace

void register_bench(CLI::App& app, int& exit_code) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* c = app.add_subcommand(
      "bench", "Time the solvers from random starts of a scenario (the paper's comparison), each "
               "answer checked by the Nash certificate.");
  c->add_option("scenario", a->scenario, "scenario file (YAML)")->required()->check(CLI::ExistingFile);
  c->add_option("--samples", a->spec.samples, "random starts")->capture_default_str()->check(CLI::Range(1, 100000));
  c->add_option("--seed", a->spec.seed, "seed of the starts")->capture_default_str();
  c->add_option("--spread", a->spec.spread, "positions perturbed within +- this (m)")
      ->capture_default_str()->check(non_negative("a number of metres"));
  c->add_option("--heading", a->spec.heading, "headings perturbed within +- this (rad)")
      ->capture_default_str()->check(non_negative("a number of radians"));
  c->add_option("--solvers", a->solvers, "comma-separated: " + bench_solver_list())
      ->capture_default_str();
  c->add_flag("--warm", a->spec.warm,
              "also solve each sample warm-started from the previous sample's solution (reported apart)");
  c->add_option("--jobs,-j", a->spec.jobs, "samples in parallel (throughput; times then share cores)")
      ->capture_default_str()->check(CLI::Range(1, 256));
  c->add_option("--initial-guess", a->initial_guess,
                "every solver's cold start: zero, solo (every agent's optimum alone) or auto (solo for "
                "the agents in interaction groups of " + std::to_string(kSoloStartGroup) +
                " or more); overrides the scenario's solve.initial_guess")
      ->check(CLI::IsMember({"auto", "zero", "solo"}));
  c->add_flag("--json", a->json, "print the report as one JSON object");
  c->add_option("--out,-o", a->out, "write the report (JSON, with every run)");
  c->add_option("--csv", a->csv, "write every run (CSV)");
  c->add_option("--plot", a->plot, "write a histogram of the solve times (PNG, PDF, SVG)");
  c->callback([a, &exit_code] { exit_code = run_bench_command(*a); });
}

}  // namespace gameplan::cli
