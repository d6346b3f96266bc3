// The equilibrium search: many starts, solved side by side, the certified answers kept, merged
// and ranked (see gameplan/search.hpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <optional>
#include <stdexcept>
#include <thread>

#include "../parallel.hpp"
#include "workers.hpp"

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
  if (!(order_share >= 0 && order_share <= 1)) throw std::invalid_argument("search: order_share must be in [0, 1]");
  if (!(sample_time_factor >= 0) || !std::isfinite(sample_time_factor))
    throw std::invalid_argument("search: sample_time_factor must be a number >= 0");
}

double ranking_value(const EquilibriumResult& r) {
  if (std::isfinite(r.potential_value)) return r.potential_value;
  return std::accumulate(r.agent_costs.begin(), r.agent_costs.end(), 0.0);
}

namespace {

bool direct_method(const EquilibriumOptions& o) {
  return o.method == EquilibriumMethod::Algames || o.method == EquilibriumMethod::Mcp;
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

// The solo optima every certificate of the search starts a best response from, solved once
// instead of once per certificate (the same solves: the same verdicts).
std::shared_ptr<const std::vector<Mat>> certificate_solo_optima(const Game& game, const CertificateOptions& certificate) {
  const AltroOptions alone = detail::without_progress(certificate.solver);
  auto optima = std::make_shared<std::vector<Mat>>(static_cast<size_t>(game.num_agents()));
  detail::run_parallel(game.num_agents(), [&](int i) { (*optima)[static_cast<size_t>(i)] = solo_optimum(game, i, alone); });
  return optima;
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
  detail::StartQueue queue(game, options, potential ? &*potential : nullptr);
  EquilibriumOptions each = options.solve;
  each.certify = true;
  each.progress = nullptr;
  each.fallback_starts = each.search_starts = 0;  // every start is one solve; the search is here
  if (each.certificate.solo_start) each.certificate.solo_optima = certificate_solo_optima(game, each.certificate);
  const int jobs = options.jobs > 0 ? options.jobs : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  SearchResult out;
  detail::run_workers(game, options, each, queue, jobs, out);
  rank_equilibria(out);
  out.wall_time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace gameplan
