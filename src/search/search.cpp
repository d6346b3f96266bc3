// The equilibrium search: many starts, solved side by side, the certified answers kept, merged
// and ranked (see gameplan/search.hpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <stdexcept>
#include <thread>

#include "../parallel.hpp"
#include "starts.hpp"

namespace gameplan {

void SearchOptions::validate() const {
  if (starts < 1) throw std::invalid_argument("search: starts must be >= 1");
  if (jobs < 0) throw std::invalid_argument("search: jobs must be >= 0 (0: one per core)");
  if (!(duplicate_tolerance >= 0) || !std::isfinite(duplicate_tolerance))
    throw std::invalid_argument("search: duplicate_tolerance must be a number >= 0");
  if (!(mode_margin >= 0) || !std::isfinite(mode_margin))
    throw std::invalid_argument("search: mode_margin must be a number >= 0");
  if (!(sample_spread >= 0) || !std::isfinite(sample_spread))
    throw std::invalid_argument("search: sample_spread must be a number >= 0");
  if (particles < 1) throw std::invalid_argument("search: particles must be >= 1");
  if (!(temperature > 0) || !std::isfinite(temperature))
    throw std::invalid_argument("search: temperature must be a number > 0");
  if (!(sample_time_factor >= 0) || !std::isfinite(sample_time_factor))
    throw std::invalid_argument("search: sample_time_factor must be a number >= 0");
}

double ranking_value(const EquilibriumResult& r) {
  if (std::isfinite(r.potential_value)) return r.potential_value;
  return std::accumulate(r.agent_costs.begin(), r.agent_costs.end(), 0.0);
}

namespace {

// Largest difference of any agent's position at any step.
double position_gap(const Game& game, const Trajectory& a, const Trajectory& b) {
  double gap = 0.0;
  const auto off = game.state_offsets();
  for (int i = 0; i < game.num_agents(); ++i)
    for (int p : game.agents[static_cast<size_t>(i)].dynamics->position_indices())
      gap = std::max(gap, (a.X.row(off[static_cast<size_t>(i)] + p) - b.X.row(off[static_cast<size_t>(i)] + p))
                              .cwiseAbs()
                              .maxCoeff());
  return gap;
}

bool direct_method(const EquilibriumOptions& o) {
  return o.method == EquilibriumMethod::Algames || o.method == EquilibriumMethod::Mcp;
}

}  // namespace

namespace {

// Takes the next starts of the queue into out.starts, up to one per job and the budget; a start
// that rolls out into the mode of an equilibrium found already is pruned (zero and solo always
// run: they are the solve's own starts). Returns the indices to solve (out.starts[s] is
// queue[s]: one entry per start taken).
std::vector<size_t> next_batch(const Game& game, const SearchOptions& options, const Ocp& rollout,
                               const std::vector<detail::StartCandidate>& queue, int jobs, SearchResult& out) {
  auto found = [&](const InteractionMode& m) {
    return std::any_of(out.equilibria.begin(), out.equilibria.end(), [&](const FoundEquilibrium& e) { return e.mode == m; });
  };
  std::vector<size_t> batch;
  while (static_cast<int>(batch.size()) < jobs && out.solved + static_cast<int>(batch.size()) < options.starts &&
         out.starts.size() < queue.size()) {
    const detail::StartCandidate& c = queue[out.starts.size()];
    SearchStart s;
    s.kind = c.kind;
    s.description = c.description;
    bool prune = false;
    if (c.kind != "zero" && c.kind != "solo" && !out.equilibria.empty()) {
      Trajectory t;
      t.U = c.U;
      rollout.rollout(t.U, t.X);
      prune = found(interaction_mode(game, t, options.mode_margin));
    }
    if (prune) {
      s.pruned = true;
      ++out.pruned;
    } else {
      batch.push_back(out.starts.size());
    }
    out.starts.push_back(s);
  }
  return batch;
}

// One solved start into the result: kept when converged and certified, merged with an
// equilibrium it duplicates.
void record(const Game& game, const SearchOptions& options, size_t start, EquilibriumResult r, SearchResult& out) {
  SearchStart& s = out.starts[start];
  s.solved = true;
  s.status = r.status;
  s.inner_iterations = r.inner_iterations;
  s.solve_time_ms = r.solve_time_ms;
  s.certified = r.ok();
  ++out.solved;
  if (!r.ok()) return;
  r.initial_guess = s.description + (r.restarts ? "; " + r.initial_guess.substr(r.initial_guess.find("restarted")) : "");
  for (size_t e = 0; e < out.equilibria.size(); ++e)
    if (position_gap(game, out.equilibria[e].result.trajectory, r.trajectory) <= options.duplicate_tolerance) {
      ++out.equilibria[e].reached_by;
      s.equilibrium = static_cast<int>(e);
      return;
    }
  FoundEquilibrium f;
  f.mode = interaction_mode(game, r.trajectory, options.mode_margin);
  f.start = static_cast<int>(start);
  f.result = std::move(r);
  s.equilibrium = static_cast<int>(out.equilibria.size());
  out.equilibria.push_back(std::move(f));
}

// Lowest potential first; the starts then point at the ranked list.
void rank_equilibria(SearchResult& out) {
  std::vector<int> order(out.equilibria.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return ranking_value(out.equilibria[static_cast<size_t>(a)].result) <
           ranking_value(out.equilibria[static_cast<size_t>(b)].result);
  });
  std::vector<int> rank(order.size());
  std::vector<FoundEquilibrium> ranked;
  for (size_t r = 0; r < order.size(); ++r) {
    rank[static_cast<size_t>(order[r])] = static_cast<int>(r);
    ranked.push_back(std::move(out.equilibria[static_cast<size_t>(order[r])]));
  }
  out.equilibria = std::move(ranked);
  for (auto& s : out.starts)
    if (s.equilibrium >= 0) s.equilibrium = rank[static_cast<size_t>(s.equilibrium)];
}

}  // namespace

SearchResult search_equilibria(const Game& game, const SearchOptions& options) {
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  const std::string bad_start = initial_state_violations(game);
  if (!bad_start.empty()) throw std::invalid_argument("infeasible start: " + bad_start);
  std::optional<Ocp> potential;
  if (!direct_method(options.solve)) {
    const PotentialAnalysis analysis = analyze_potential(game);
    if (analysis.is_potential) potential.emplace(make_potential_ocp(game, analysis));
  }

  // Half the starts for the ways of passing, then samples around the structured starts (as many
  // as the budget, to stand in for pruned ones).
  std::vector<detail::StartCandidate> queue = detail::structured_starts(game, options, std::max(1, options.starts / 2));
  const auto samples = detail::sampled_starts(game, potential ? &*potential : nullptr, queue, options.starts, options);
  queue.insert(queue.end(), samples.begin(), samples.end());
  if (options.skip_zero)
    queue.erase(std::remove_if(queue.begin(), queue.end(), [](const auto& c) { return c.kind == "zero"; }), queue.end());

  SearchResult out;
  const int jobs = options.jobs > 0 ? options.jobs : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const Ocp rollout = make_agent_cost_ocp(game, 0);
  EquilibriumOptions each = options.solve;
  each.certify = true;
  each.progress = nullptr;
  each.fallback_starts = each.search_starts = 0;  // every start is one solve; the search is here
  double slowest_structured_ms = 0.0;  // the sampled starts' budget is a multiple of it
  while (out.solved < options.starts && out.starts.size() < queue.size() &&
         !(options.stop_at_first && !out.equilibria.empty())) {
    const std::vector<size_t> batch = next_batch(game, options, rollout, queue, jobs, out);
    std::vector<EquilibriumResult> results(batch.size());
    detail::run_parallel(
        static_cast<int>(batch.size()),
        [&](int n) {
          const size_t s = batch[static_cast<size_t>(n)];
          EquilibriumOptions o = each;
          o.initial_controls = queue[s].U;
          if (queue[s].kind == "sample" && options.sample_time_factor > 0 && slowest_structured_ms > 0)
            o.solver.time_budget_ms = options.sample_time_factor * slowest_structured_ms;
          const auto ts = std::chrono::steady_clock::now();
          results[static_cast<size_t>(n)] = solve_equilibrium(game, o);
          out.starts[s].time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - ts).count();
        },
        jobs);
    for (size_t n = 0; n < batch.size(); ++n) {
      if (queue[batch[n]].kind != "sample")
        slowest_structured_ms = std::max(slowest_structured_ms, results[n].solve_time_ms);
      record(game, options, batch[n], std::move(results[n]), out);
    }
    if (options.progress) options.progress({out.solved, options.starts, out.pruned, static_cast<int>(out.equilibria.size())});
  }
  rank_equilibria(out);
  out.wall_time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace gameplan
