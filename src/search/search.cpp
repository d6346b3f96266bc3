// The equilibrium search: many starts, solved side by side, the certified answers kept, merged
// and ranked (see gameplan/search.hpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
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
  if (!(order_share >= 0 && order_share <= 1)) throw std::invalid_argument("search: order_share must be in [0, 1]");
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

// The equilibrium found already that `t` duplicates (no agent's position farther than the
// tolerance at any step), -1: none.
int duplicate_of(const Game& game, const std::vector<FoundEquilibrium>& found, const Trajectory& t, double tolerance) {
  for (size_t e = 0; e < found.size(); ++e)
    if (position_gap(game, found[e].result.trajectory, t) <= tolerance) return static_cast<int>(e);
  return -1;
}

// The certificates running in one batch's jobs. A job whose answer converges onto one that an
// earlier job of the batch is certifying waits for that verdict instead of judging the same
// point again (the crowd's zero and solo starts, typically: the certificate is most of a solve's
// time). Only earlier jobs are waited for, so that the equilibrium kept is the one of the
// first start that reached it, whichever thread was quicker.
class BatchVerdicts {
 public:
  BatchVerdicts(const Game& game, const std::vector<FoundEquilibrium>& found, double tolerance)
      : game_(game), found_(found), tolerance_(tolerance) {}

  class Gate final : public detail::CertificateGate {
   public:
    Gate(BatchVerdicts& verdicts, int job) : verdicts_(verdicts), job_(job) {}
    Gate(const Gate&) = delete;
    Gate& operator=(const Gate&) = delete;
    ~Gate() override {  // a solve that ended (or threw) before its verdict: nobody waits for ever
      const std::lock_guard<std::mutex> lock(verdicts_.mutex_);
      for (size_t k : own_)
        if (verdicts_.pending_[k].verdict == 0) verdicts_.pending_[k].verdict = -1;
      verdicts_.changed_.notify_all();
    }
    bool certified_already(const Trajectory& t) override {
      std::unique_lock<std::mutex> lock(verdicts_.mutex_);
      if (duplicate_of(verdicts_.game_, verdicts_.found_, t, verdicts_.tolerance_) >= 0) return true;
      for (size_t k = 0; k < verdicts_.pending_.size(); ++k) {
        const Pending& p = verdicts_.pending_[k];  // (a deque: push_back keeps references)
        if (p.job >= job_ || position_gap(verdicts_.game_, p.trajectory, t) > verdicts_.tolerance_) continue;
        verdicts_.changed_.wait(lock, [&p] { return p.verdict != 0; });
        if (p.verdict > 0) return true;
      }
      verdicts_.pending_.push_back({job_, t, 0});
      own_.push_back(verdicts_.pending_.size() - 1);
      return false;
    }
    void judged(bool certified) override {
      const std::lock_guard<std::mutex> lock(verdicts_.mutex_);
      verdicts_.pending_[own_.back()].verdict = certified ? 1 : -1;
      verdicts_.changed_.notify_all();
    }

   private:
    BatchVerdicts& verdicts_;
    int job_;
    std::vector<size_t> own_;
  };

 private:
  struct Pending {
    int job;
    Trajectory trajectory;
    int verdict;  // 0 being certified, 1 certified, -1 not
  };
  const Game& game_;
  const std::vector<FoundEquilibrium>& found_;  // unchanged during the batch
  double tolerance_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Pending> pending_;
};

// One solved start into the result: kept when converged and certified, merged with an
// equilibrium it duplicates (`merged`: recognised before its certificate, which did not run).
void record(const Game& game, const SearchOptions& options, size_t start, EquilibriumResult r, bool merged,
            SearchResult& out) {
  SearchStart& s = out.starts[start];
  s.solved = true;
  s.status = r.status;
  s.inner_iterations = r.inner_iterations;
  s.solve_time_ms = r.solve_time_ms;
  s.merged = merged;
  s.certified = merged || r.ok();
  ++out.solved;
  if (!s.certified) return;
  r.initial_guess = s.description + (r.restarts ? "; " + r.initial_guess.substr(r.initial_guess.find("restarted")) : "");
  const int e = duplicate_of(game, out.equilibria, r.trajectory, options.duplicate_tolerance);
  if (e >= 0) {
    ++out.equilibria[static_cast<size_t>(e)].reached_by;
    s.equilibrium = e;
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

namespace {

// "the equilibrium of potential 95.109888" (of total cost, for the direct solvers).
std::string equilibrium_name(const FoundEquilibrium& e) {
  return "the equilibrium of " + std::string(std::isfinite(e.result.potential_value) ? "potential " : "total cost ") +
         std::to_string(ranking_value(e.result));
}

// The bases of the next round of samples: the equilibria found so far (a sample near one is a
// start near a mode, a few steps from the next; the crowd's other agents stay at an
// equilibrium), or the structured starts while none is found.
std::vector<detail::StartCandidate> sample_bases(const SearchResult& out, const std::vector<detail::StartCandidate>& structured) {
  if (out.equilibria.empty()) return structured;
  std::vector<detail::StartCandidate> bases;
  for (const FoundEquilibrium& e : out.equilibria) bases.push_back({"equilibrium", equilibrium_name(e), e.result.trajectory.U});
  return bases;
}

// The starts in the order they are tried: the structured ones (half the budget for the ways of
// passing), then, each time they run out, the next phase's, built from what was found: the
// crowd's flips (when due), the order starts, then rounds of samples as many as the budget
// left (to stand in for pruned ones).
class StartQueue {
 public:
  StartQueue(const Game& game, const SearchOptions& options, const Ocp* potential)
      : game_(game), options_(options), potential_(potential), mode_budget_(std::max(1, options.starts / 2)) {
    starts_ = detail::structured_starts(game, options, mode_budget_);
    if (options.skip_zero)
      starts_.erase(std::remove_if(starts_.begin(), starts_.end(), [](const auto& c) { return c.kind == "zero"; }), starts_.end());
    structured_ = starts_;
    // A crowd's ways of passing (more close pairs than mode starts): one pair flipped at a time
    // on the best equilibrium the first starts found.
    flips_due_ = std::none_of(starts_.begin(), starts_.end(), [](const auto& c) { return c.kind == "mode"; });
  }
  size_t size() const { return starts_.size(); }
  const detail::StartCandidate& operator[](size_t s) const { return starts_[s]; }
  const std::vector<detail::StartCandidate>& all() const { return starts_; }

  /// The next phase's starts appended; false when no phase has any left.
  bool refill(const SearchResult& out) {
    for (;;) {
      std::vector<detail::StartCandidate> next;
      const bool found = !out.equilibria.empty();
      if (phase_ == Phase::Flips) {
        phase_ = Phase::Orders;
        if (flips_due_ && found) next = detail::flipped_starts(game_, options_, best(out).result.trajectory, equilibrium_name(best(out)), mode_budget_);
      } else if (phase_ == Phase::Orders) {
        phase_ = Phase::Samples;
        const int budget = static_cast<int>(std::floor(options_.order_share * options_.starts));
        if (found) next = detail::delayed_starts(game_, options_, best(out).result.trajectory, equilibrium_name(best(out)), budget);
      } else {
        if (sample_rounds_ == kSampleRounds) return false;
        next = detail::sampled_starts(game_, potential_, sample_bases(out, structured_), options_.starts - out.solved, options_,
                                      sample_rounds_++);
      }
      if (next.empty()) continue;
      starts_.insert(starts_.end(), next.begin(), next.end());
      return true;
    }
  }

 private:
  static const FoundEquilibrium& best(const SearchResult& out) {
    return *std::min_element(out.equilibria.begin(), out.equilibria.end(), [](const auto& a, const auto& b) {
      return ranking_value(a.result) < ranking_value(b.result);
    });
  }
  enum class Phase { Flips, Orders, Samples };
  static constexpr int kSampleRounds = 3;
  const Game& game_;
  const SearchOptions& options_;
  const Ocp* potential_;
  int mode_budget_;
  std::vector<detail::StartCandidate> starts_, structured_;
  bool flips_due_ = false;
  Phase phase_ = Phase::Flips;
  int sample_rounds_ = 0;
};

// The batch's starts solved side by side, each with the search's gate before its certificate,
// then recorded in the batch's order. A sampled start's solve gets a multiple of the slowest
// structured one's time so far, which the batch's structured starts then update.
void solve_batch(const Game& game, const SearchOptions& options, const EquilibriumOptions& each, const StartQueue& queue,
                 const std::vector<size_t>& batch, int jobs, double& slowest_structured_ms, SearchResult& out) {
  std::vector<EquilibriumResult> results(batch.size());
  std::vector<char> merged(batch.size(), 0);
  BatchVerdicts verdicts(game, out.equilibria, options.duplicate_tolerance);  // (found: unchanged until record)
  detail::run_parallel(
      static_cast<int>(batch.size()),
      [&](int n) {
        const size_t s = batch[static_cast<size_t>(n)];
        EquilibriumOptions o = each;
        o.initial_controls = queue[s].U;
        if (queue[s].kind == "sample" && options.sample_time_factor > 0 && slowest_structured_ms > 0)
          o.solver.time_budget_ms = options.sample_time_factor * slowest_structured_ms;
        const auto ts = std::chrono::steady_clock::now();
        bool m = false;
        BatchVerdicts::Gate gate(verdicts, n);
        results[static_cast<size_t>(n)] = detail::solve_start(game, o, &gate, &m);
        merged[static_cast<size_t>(n)] = m;
        out.starts[s].time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - ts).count();
      },
      jobs);
  for (size_t n = 0; n < batch.size(); ++n) {
    if (queue[batch[n]].kind != "sample") slowest_structured_ms = std::max(slowest_structured_ms, results[n].solve_time_ms);
    record(game, options, batch[n], std::move(results[n]), merged[n] != 0, out);
  }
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
  StartQueue queue(game, options, potential ? &*potential : nullptr);

  SearchResult out;
  const int jobs = options.jobs > 0 ? options.jobs : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const Ocp rollout = make_agent_cost_ocp(game, 0);
  EquilibriumOptions each = options.solve;
  each.certify = true;
  each.progress = nullptr;
  each.fallback_starts = each.search_starts = 0;  // every start is one solve; the search is here
  double slowest_structured_ms = 0.0;
  while (out.solved < options.starts && !(options.stop_at_first && !out.equilibria.empty())) {
    if (out.starts.size() == queue.size()) {
      if (!queue.refill(out)) break;
      continue;
    }
    const std::vector<size_t> batch = next_batch(game, options, rollout, queue.all(), jobs, out);
    solve_batch(game, options, each, queue, batch, jobs, slowest_structured_ms, out);
    if (options.progress) options.progress({out.solved, options.starts, out.pruned, static_cast<int>(out.equilibria.size())});
  }
  rank_equilibria(out);
  out.wall_time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace gameplan
