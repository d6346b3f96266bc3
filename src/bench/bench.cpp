#include "gameplan/bench/bench.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace gameplan {

void BenchSpec::validate() const {
  auto bad = [](const std::string& w) { throw std::invalid_argument("bench: " + w); };
  if (samples < 1) bad("samples must be >= 1");
  if (!(spread >= 0) || !(heading >= 0)) bad("spread and heading must be >= 0");
  if (jobs < 1) bad("jobs must be >= 1");
  if (solvers.empty()) bad("no solvers to run");
  if (ranks < 1 || rank < 0 || rank >= ranks) bad("need 0 <= rank < ranks");
  if (warm && ranks > 1)
    bad("--warm needs each sample's predecessor, which another process solves: run it in one process");
  for (const auto& s : solvers) bench_solver_options(s);  // throws for an unknown name
}

std::vector<std::string> bench_solver_names() {
  return {"potential", "auto", "algames", "algames-tight", "mcp", "mcp-smoothing", "mcp-interior", "mcp-ipopt", "mcp-ipopt-crash"};
}

bool is_bench_solver(const std::string& name) {
  const auto names = bench_solver_names();
  return std::find(names.begin(), names.end(), name) != names.end();
}

std::string bench_solver_list() {
  std::string list;
  for (const auto& n : bench_solver_names()) list += (list.empty() ? "" : ", ") + n;
  return list;
}

std::string bench_solver_description(const std::string& name) {
  if (name == "potential") return "potential minimisation (gameplan's ALTRO-style solver, its defaults)";
  if (name == "algames") return "ALGAMES-style direct solver, Algames.jl's published defaults (tolerances 1e-3)";
  if (name == "algames-tight") return "ALGAMES-style direct solver at tolerance 1e-6 (the potential solver's constraint tolerance)";
  if (name == "auto") return "as `gameplan solve` runs it (the potential for a WCPDG, else ALGAMES; restarts from the certificate's best responses and the search's starts counted)";
  if (name == "mcp") return "PATH-style complementarity solver (a crash start by the ALGAMES-style solver to 1e-2, then semismooth Newton, Fischer-Burmeister, steps stage by stage; PATH's tolerance 1e-6, 500 iterations)";
  if (name == "mcp-smoothing") return "the complementarity solver's smoothing homotopy (smoothed Fischer-Burmeister, tau -> 0)";
  if (name == "mcp-interior") return "the complementarity solver's interior-point homotopy (slacks, s lambda = tau -> 0)";
  if (name == "mcp-ipopt") return "IPOPT on every player's KKT conditions (the same complementarity problem as an NLP: complementarity as a penalty, L-BFGS Hessian, MUMPS; no crash start)";
  if (name == "mcp-ipopt-crash") return "IPOPT on every player's KKT conditions after the complementarity solver's crash start (its multiplier estimates IPOPT's start)";
  throw std::invalid_argument("bench: unknown solver '" + name + "' (known: " + bench_solver_list() + ")");
}

EquilibriumOptions bench_solver_options(const std::string& name) {
  bench_solver_description(name);  // validates the name
  EquilibriumOptions o;
  if (name == "auto") return o;  // gameplan solve's defaults
  if (name == "potential") {
    // As `gameplan solve` runs it: a certificate that finds a gain restarts the solve from
    // that best response (at most 3 times), an answer still not certified goes on with the
    // search's further starts, and the solve time counts every attempt.
    o.method = EquilibriumMethod::Potential;
  } else {
    // The direct solvers as their own users run them: one solve from the common start.
    o.max_restarts = 0;
    o.fallback_starts = 0;
    if (name.rfind("mcp", 0) == 0) {
      o.method = EquilibriumMethod::Mcp;
      o.mcp.method = name == "mcp-smoothing"  ? McpMethod::Smoothing
                     : name == "mcp-interior" ? McpMethod::InteriorPoint
                     : name.rfind("mcp-ipopt", 0) == 0 ? McpMethod::Ipopt
                                              : McpMethod::Auto;
      // IPOPT as its users run it on the KKT conditions: from the common start, no crash.
      if (name == "mcp-ipopt") o.mcp.crash = false;
    } else {
      o.method = EquilibriumMethod::Algames;
      o.algames = name == "algames" ? AlgamesOptions::published() : AlgamesOptions::at_tolerance(1e-6);
    }
  }
  return o;
}

Game perturbed_game(const Game& game, const BenchSpec& spec, int sample, int* redraws) {
  // One stream per sample: the starts do not depend on the number of jobs.
  std::mt19937 rng(spec.seed + 7919u * static_cast<unsigned>(sample));
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int attempt = 0; attempt < 100; ++attempt) {
    Game g = game;
    for (auto& a : g.agents) {
      for (int p : a.dynamics->position_indices()) a.initial_state(p) += spec.spread * unit(rng);
      const std::string type = a.dynamics->type_name();
      if (type == "unicycle" || type == "car") a.initial_state(2) += spec.heading * unit(rng);
    }
    if (initial_state_violations(g).empty()) return g;
    if (redraws) ++*redraws;
  }
  throw std::invalid_argument("bench: no feasible start in 100 draws for sample " +
                              std::to_string(sample) + " (spread " + std::to_string(spec.spread) +
                              " m): the perturbation breaks a constraint; use a smaller --spread");
}

BenchSummary summarize(const std::string& solver, bool warm, const std::vector<BenchSample>& all) {
  BenchSummary s;
  s.solver = solver;
  s.warm = warm;
  std::vector<double> t;
  double iterations = 0.0;
  for (const auto& r : all) {
    if (r.solver != solver || r.warm != warm) continue;
    ++s.samples;
    s.converged += r.converged;
    s.certified += r.certified;
    t.push_back(r.solve_ms);
    iterations += r.iterations;
    s.restarted += r.restarts > 0;
  }
  if (t.empty()) return s;
  std::sort(t.begin(), t.end());
  const double n = static_cast<double>(t.size());
  double sum = 0.0;
  for (double v : t) sum += v;
  s.mean_ms = sum / n;
  double ss = 0.0;
  for (double v : t) ss += (v - s.mean_ms) * (v - s.mean_ms);
  s.std_ms = t.size() > 1 ? std::sqrt(ss / (n - 1.0)) : 0.0;
  s.median_ms = t.size() % 2 ? t[t.size() / 2] : 0.5 * (t[t.size() / 2 - 1] + t[t.size() / 2]);
  // nearest-rank percentiles
  auto rank = [&](double q) { return t[static_cast<size_t>(std::max(0.0, std::ceil(q * n) - 1.0))]; };
  s.p90_ms = rank(0.90);
  s.p99_ms = rank(0.99);
  s.max_ms = t.back();
  s.mean_iterations = iterations / n;
  return s;
}

BenchReport run_bench(const Game& game, const BenchSpec& spec,
                      const std::function<void(int, int)>& progress) {
  spec.validate();
  const auto t0 = std::chrono::steady_clock::now();
  BenchReport report;
  report.spec = spec;
  const int S = spec.samples, K = static_cast<int>(spec.solvers.size());
  std::vector<Game> games;
  games.reserve(static_cast<size_t>(S));
  for (int s = 0; s < S; ++s) games.push_back(perturbed_game(game, spec, s, &report.resampled_starts));
  auto mine = [&](int s) { return s % spec.ranks == spec.rank; };

  // Work items: every (sample, solver) cold, then (when asked) every one warm from the
  // previous sample's cold solution of the same solver.
  struct Item {
    int sample, solver;
    bool warm;
  };
  std::vector<Item> cold, warm;
  for (int s = 0; s < S; ++s)
    for (int k = 0; k < K && mine(s); ++k) {
      cold.push_back({s, k, false});
      if (spec.warm && s > 0) warm.push_back({s, k, true});
    }
  std::vector<BenchSample> cold_out(cold.size()), warm_out(warm.size());
  std::vector<Mat> solution(static_cast<size_t>(S * K));  // cold controls, for the warm starts
  const int total = static_cast<int>(cold.size() + warm.size());
  std::atomic<int> done{0};
  std::mutex progress_mutex;
  std::exception_ptr error;

  auto run = [&](const std::vector<Item>& items, std::vector<BenchSample>& out) {
    std::atomic<int> next{0};
    auto worker = [&] {
      for (int i = next++; i < static_cast<int>(items.size()); i = next++) {
        const Item& it = items[static_cast<size_t>(i)];
        try {
          const std::string& name = spec.solvers[static_cast<size_t>(it.solver)];
          EquilibriumOptions o = bench_solver_options(name);
          o.solver.inner.second_order_dynamics = spec.second_order_dynamics;
          o.certificate.solver.inner.second_order_dynamics = spec.second_order_dynamics;
          o.initial_guess = spec.initial_guess;
          o.solver.inner.linear_solver = spec.linear_solver;
          if (it.warm) {
            const Mat& previous = solution[static_cast<size_t>((it.sample - 1) * K + it.solver)];
            if (previous.size() && previous.allFinite()) o.initial_controls = previous;
          }
          const EquilibriumResult r = solve_equilibrium(games[static_cast<size_t>(it.sample)], o);
          BenchSample& b = out[static_cast<size_t>(i)];
          b.sample = it.sample;
          b.solver = name;
          b.warm = it.warm;
          b.status = r.solver.empty() ? "not_potential" : to_string(r.status);
          b.converged = r.status == SolveStatus::Converged && !r.solver.empty();
          b.certified = b.converged && r.certificate && r.certificate->certified;
          b.solve_ms = r.solve_time_ms;
          b.certificate_ms = r.certificate ? r.certificate->time_ms : 0.0;
          b.iterations = r.iterations;
          b.restarts = r.restarts;
          b.inner_iterations = r.inner_iterations;
          if (!it.warm) solution[static_cast<size_t>(it.sample * K + it.solver)] = r.trajectory.U;
        } catch (...) {
          const std::lock_guard<std::mutex> lock(progress_mutex);
          if (!error) error = std::current_exception();
        }
        const int d = ++done;
        if (progress) {
          const std::lock_guard<std::mutex> lock(progress_mutex);
          progress(d, total);
        }
      }
    };
    std::vector<std::thread> pool;
    for (int j = 1; j < spec.jobs; ++j) pool.emplace_back(worker);
    worker();
    for (auto& th : pool) th.join();
  };
  run(cold, cold_out);
  if (error) std::rethrow_exception(error);
  run(warm, warm_out);
  if (error) std::rethrow_exception(error);

  std::vector<BenchSample> runs = cold_out;
  runs.insert(runs.end(), warm_out.begin(), warm_out.end());
  return merge_runs(spec, std::move(runs), report.resampled_starts,
                    std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
}

BenchReport merge_runs(const BenchSpec& spec, std::vector<BenchSample> runs, int resampled_starts,
                       double wall_ms) {
  BenchReport report;
  report.spec = spec;
  report.resampled_starts = resampled_starts;
  report.wall_ms = wall_ms;
  auto solver_index = [&](const std::string& name) {
    return std::find(spec.solvers.begin(), spec.solvers.end(), name) - spec.solvers.begin();
  };
  std::stable_sort(runs.begin(), runs.end(), [&](const BenchSample& a, const BenchSample& b) {
    if (a.warm != b.warm) return !a.warm;
    if (a.sample != b.sample) return a.sample < b.sample;
    return solver_index(a.solver) < solver_index(b.solver);
  });
  report.samples = std::move(runs);
  for (const auto& name : spec.solvers) report.summaries.push_back(summarize(name, false, report.samples));
  if (spec.warm)
    for (const auto& name : spec.solvers) report.summaries.push_back(summarize(name, true, report.samples));
  return report;
}

std::vector<BenchSample> bench_runs_from_json(const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text);
  std::vector<BenchSample> out;
  for (const auto& r : j.at("runs")) {
    BenchSample b;
    b.sample = r.at("sample").get<int>();
    b.solver = r.at("solver").get<std::string>();
    b.warm = r.at("warm").get<bool>();
    b.status = r.at("status").get<std::string>();
    b.restarts = r.at("restarts").get<int>();
    b.converged = r.at("converged").get<bool>();
    b.certified = r.at("certified").get<bool>();
    b.solve_ms = r.at("solve_ms").get<double>();
    b.certificate_ms = r.at("certificate_ms").get<double>();
    b.iterations = r.at("iterations").get<int>();
    b.inner_iterations = r.at("inner_iterations").get<int>();
    out.push_back(std::move(b));
  }
  return out;
}

std::string bench_json(const BenchReport& r) {
  using nlohmann::json;
  json solvers = json::array();
  for (const auto& s : r.summaries)
    solvers.push_back({{"name", s.warm ? s.solver + " (warm)" : s.solver},
                       {"solver", s.solver},
                       {"description", bench_solver_description(s.solver)},
                       {"warm", s.warm},
                       {"samples", s.samples},
                       {"converged", s.converged},
                       {"certified", s.certified},
                       {"mean_ms", s.mean_ms},
                       {"std_ms", s.std_ms},
                       {"median_ms", s.median_ms},
                       {"p90_ms", s.p90_ms},
                       {"p99_ms", s.p99_ms},
                       {"max_ms", s.max_ms},
                       {"mean_iterations", s.mean_iterations},
                       {"restarted", s.restarted}});
  json runs = json::array();
  for (const auto& b : r.samples)
    runs.push_back({{"sample", b.sample},
                    {"solver", b.solver},
                    {"warm", b.warm},
                    {"status", b.status},
                    {"restarts", b.restarts},
                    {"converged", b.converged},
                    {"certified", b.certified},
                    {"solve_ms", b.solve_ms},
                    {"certificate_ms", b.certificate_ms},
                    {"iterations", b.iterations},
                    {"inner_iterations", b.inner_iterations}});
  json j = {{"command", "bench"},
            {"scenario", r.scenario},
            {"samples", r.spec.samples},
            {"seed", r.spec.seed},
            {"spread_m", r.spec.spread},
            {"heading_rad", r.spec.heading},
            {"initial_guess", to_string(r.spec.initial_guess)},
            {"jobs", r.spec.jobs},
            {"processes", r.spec.ranks},
            {"timing", r.spec.ranks > 1 ? "samples sharded over " + std::to_string(r.spec.ranks) +
                                              " MPI processes: per-solve times share cores where they share a machine"
                       : r.spec.jobs == 1 ? "one solve at a time, single-threaded solver"
                                          : "samples in parallel on " + std::to_string(r.spec.jobs) +
                                                " threads: per-solve times share cores (throughput run)"},
            {"resampled_starts", r.resampled_starts},
            {"wall_ms", r.wall_ms},
            {"solvers", solvers},
            {"runs", runs}};
  return j.dump(2);
}

std::string bench_csv(const BenchReport& r) {
  std::ostringstream os;
  os << "sample,solver,warm,status,restarts,converged,certified,solve_ms,certificate_ms,iterations,"
        "inner_iterations\n";
  os.precision(10);
  for (const auto& b : r.samples)
    os << b.sample << ',' << b.solver << ',' << (b.warm ? 1 : 0) << ',' << b.status << ','
       << b.restarts << ','
       << (b.converged ? 1 : 0) << ',' << (b.certified ? 1 : 0) << ',' << b.solve_ms << ','
       << b.certificate_ms << ',' << b.iterations << ',' << b.inner_iterations << '\n';
  return os.str();
}

}  // namespace gameplan
