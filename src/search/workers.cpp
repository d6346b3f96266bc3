// The search's workers: one mutex over the queue and the result, a condition variable for the
// workers that wait (on a verdict being judged, or on what the next phase builds on).
#include "workers.hpp"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>

#include "../parallel.hpp"

namespace gameplan::detail {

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

double ms_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

class Workers {
 public:
  Workers(const Game& game, const SearchOptions& options, const EquilibriumOptions& each, StartQueue& queue, SearchResult& out)
      : game_(game), options_(options), each_(each), queue_(queue), out_(out), rollout_(make_agent_cost_ocp(game, 0)) {}

  void work();
  void fail(std::exception_ptr e) {  // the others stop taking starts
    const std::lock_guard<std::mutex> lock(mutex_);
    if (!error_) error_ = e;
    changed_.notify_all();
  }
  void rethrow() const {
    if (error_) std::rethrow_exception(error_);
  }

 private:
  // Between one start's converged answer and its certificate (see CertificateGate).
  class Gate final : public CertificateGate {
   public:
    Gate(Workers& w, size_t start) : w_(w), start_(start) {}
    Gate(const Gate&) = delete;
    Gate& operator=(const Gate&) = delete;
    ~Gate() override;
    bool certified_already(const Trajectory& t) override;
    void judged(bool certified) override;
    /// The start whose answer this one merged onto while that was being certified, -1: none.
    long merged_onto() const { return merged_onto_; }

   private:
    Workers& w_;
    size_t start_;
    std::vector<size_t> own_;  // its entries in w_.pending_
    long merged_onto_ = -1;
  };
  struct Pending {
    size_t start;
    Trajectory trajectory;
    int verdict;  // 0 being certified, 1 certified, -1 not
  };

  bool done() const {
    return error_ || out_.solved + running_ >= options_.starts || (options_.stop_at_first && !out_.equilibria.empty());
  }
  /// The equilibrium recorded already that t duplicates, of those a start before `before` found
  /// first; -1: none.
  int duplicate_of(const Trajectory& t, size_t before = SIZE_MAX) const;
  bool take(size_t& start);  // the next start into out_.starts; false when it was pruned
  void solve(std::unique_lock<std::mutex>& lock, size_t start);
  void record(size_t start, EquilibriumResult r, bool merged, long merged_onto);
  void attach(size_t start, int equilibrium);

  const Game& game_;
  const SearchOptions& options_;
  const EquilibriumOptions& each_;
  StartQueue& queue_;
  SearchResult& out_;
  const Ocp rollout_;  // the joint rollout of a start's controls (agent 0's cost: any would do)
  std::mutex mutex_;
  std::condition_variable changed_;
  int running_ = 0;
  double slowest_structured_ms_ = 0.0;  // the sampled starts' budget is a multiple of it
  std::deque<Pending> pending_;         // (a deque: push_back keeps references)
  std::vector<std::pair<size_t, size_t>> orphans_;  // (start, start it merged onto) before that one recorded
  std::exception_ptr error_;
};

int Workers::duplicate_of(const Trajectory& t, size_t before) const {
  for (size_t e = 0; e < out_.equilibria.size(); ++e)
    if (static_cast<size_t>(out_.equilibria[e].start) < before &&
        position_gap(game_, out_.equilibria[e].result.trajectory, t) <= options_.duplicate_tolerance)
      return static_cast<int>(e);
  return -1;
}

Workers::Gate::~Gate() {  // a solve that ended (or threw) before its verdict: nobody waits for ever
  const std::lock_guard<std::mutex> lock(w_.mutex_);
  for (size_t k : own_)
    if (w_.pending_[k].verdict == 0) w_.pending_[k].verdict = -1;
  w_.changed_.notify_all();
}

// Merged when it duplicates an equilibrium a start before it found, or one that a start before it
// is certifying and certifies (it waits for that verdict). Only earlier starts: every equilibrium
// keeps the answer of the first start that reached it, whichever thread was quicker.
bool Workers::Gate::certified_already(const Trajectory& t) {
  std::unique_lock<std::mutex> lock(w_.mutex_);
  if (w_.duplicate_of(t, start_) >= 0) return true;
  for (size_t k = 0; k < w_.pending_.size(); ++k) {
    const Pending& p = w_.pending_[k];
    if (p.start >= start_ || position_gap(w_.game_, p.trajectory, t) > w_.options_.duplicate_tolerance) continue;
    w_.changed_.wait(lock, [&p] { return p.verdict != 0; });
    if (p.verdict > 0) {
      merged_onto_ = static_cast<long>(p.start);
      return true;
    }
  }
  w_.pending_.push_back({start_, t, 0});
  own_.push_back(w_.pending_.size() - 1);
  return false;
}

void Workers::Gate::judged(bool certified) {
  const std::lock_guard<std::mutex> lock(w_.mutex_);
  w_.pending_[own_.back()].verdict = certified ? 1 : -1;
  w_.changed_.notify_all();
}

bool Workers::take(size_t& start) {
  const StartCandidate& c = queue_[out_.starts.size()];
  SearchStart s;
  s.kind = c.kind;
  s.description = c.description;
  start = out_.starts.size();
  bool prune = false;
  if (c.kind != "zero" && c.kind != "solo" && !out_.equilibria.empty()) {
    Trajectory t;
    t.U = c.U;
    rollout_.rollout(t.U, t.X);
    const InteractionMode m = interaction_mode(game_, t, options_.mode_margin);
    prune = std::any_of(out_.equilibria.begin(), out_.equilibria.end(), [&](const FoundEquilibrium& e) { return e.mode == m; });
  }
  s.pruned = prune;
  out_.pruned += prune;
  out_.starts.push_back(s);
  return !prune;
}

// The start solved with the lock released, then recorded under it.
void Workers::solve(std::unique_lock<std::mutex>& lock, size_t start) {
  ++running_;
  EquilibriumOptions o = each_;
  o.initial_controls = queue_[start].U;
  const bool sample = queue_[start].kind == "sample";
  if (sample && options_.sample_time_factor > 0 && slowest_structured_ms_ > 0)
    o.solver.time_budget_ms = options_.sample_time_factor * slowest_structured_ms_;
  lock.unlock();
  EquilibriumResult r;
  bool merged = false;
  long onto = -1;
  std::exception_ptr error;
  const auto t0 = std::chrono::steady_clock::now();
  {
    Gate gate(*this, start);
    try {
      r = solve_start(game_, o, &gate, &merged);
    } catch (...) {
      error = std::current_exception();
    }
    onto = gate.merged_onto();
  }
  const double ms = ms_since(t0);
  lock.lock();
  --running_;
  changed_.notify_all();
  if (error) {
    if (!error_) error_ = error;
    return;
  }
  out_.starts[start].time_ms = ms;
  if (!sample) slowest_structured_ms_ = std::max(slowest_structured_ms_, r.solve_time_ms);
  record(start, std::move(r), merged, onto);
  if (options_.progress) options_.progress({out_.solved, options_.starts, out_.pruned, static_cast<int>(out_.equilibria.size())});
}

void Workers::attach(size_t start, int equilibrium) {
  out_.starts[start].equilibrium = equilibrium;
  ++out_.equilibria[static_cast<size_t>(equilibrium)].reached_by;
}

// One solved start into the result: kept when converged and certified (or merged), merged with
// an equilibrium it duplicates; the starts merged onto it before it was recorded then follow.
void Workers::record(size_t start, EquilibriumResult r, bool merged, long merged_onto) {
  SearchStart& s = out_.starts[start];
  s.solved = true;
  s.status = r.status;
  s.inner_iterations = r.inner_iterations;
  s.solve_time_ms = r.solve_time_ms;
  s.merged = merged;
  s.certified = merged || r.ok();
  ++out_.solved;
  if (!s.certified) return;
  int e = duplicate_of(r.trajectory);
  if (e < 0 && merged) {  // onto a start that certified it and has not been recorded yet
    orphans_.emplace_back(start, static_cast<size_t>(merged_onto));
    return;
  }
  if (e >= 0 && (merged || static_cast<size_t>(out_.equilibria[static_cast<size_t>(e)].start) < start)) {
    attach(start, e);
  } else {
    r.initial_guess = s.description + (r.restarts ? "; " + r.initial_guess.substr(r.initial_guess.find("restarted")) : "");
    FoundEquilibrium f;
    f.mode = interaction_mode(game_, r.trajectory, options_.mode_margin);
    f.start = static_cast<int>(start);
    f.result = std::move(r);
    if (e >= 0) {  // a later start found it first: the earlier one's answer stands for it
      f.reached_by = out_.equilibria[static_cast<size_t>(e)].reached_by + 1;
      out_.equilibria[static_cast<size_t>(e)] = std::move(f);
    } else {
      e = static_cast<int>(out_.equilibria.size());
      out_.equilibria.push_back(std::move(f));
    }
    s.equilibrium = e;
  }
  for (auto o = orphans_.begin(); o != orphans_.end();)
    if (o->second == start) {
      attach(o->first, e);
      o = orphans_.erase(o);
    } else {
      ++o;
    }
}

void Workers::work() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!done()) {
    if (out_.starts.size() < queue_.size()) {
      size_t start = 0;
      if (take(start)) {
        solve(lock, start);
      } else if (options_.progress) {
        options_.progress({out_.solved, options_.starts, out_.pruned, static_cast<int>(out_.equilibria.size())});
      }
      continue;
    }
    // The queue ran out. The next phase builds on the equilibria found: with none yet and a
    // start still being solved, wait for it.
    if (running_ > 0 && out_.equilibria.empty()) {
      changed_.wait(lock);
      continue;
    }
    if (queue_.refill(out_)) continue;
    return;  // nothing more to try (the others finish what they hold)
  }
}

// With stop_at_first, the answer is the first certified start's: the starts after it (solved
// while it was) are dropped, with what they found.
void drop_after_first_certified(SearchResult& out) {
  const auto first = std::find_if(out.starts.begin(), out.starts.end(), [](const SearchStart& s) { return s.certified; });
  if (first == out.starts.end()) return;
  const size_t keep = static_cast<size_t>(first - out.starts.begin()) + 1;
  out.starts.resize(keep);
  std::vector<FoundEquilibrium> kept;
  std::vector<int> index(out.equilibria.size(), -1);
  for (size_t e = 0; e < out.equilibria.size(); ++e)
    if (static_cast<size_t>(out.equilibria[e].start) < keep) {
      index[e] = static_cast<int>(kept.size());
      kept.push_back(std::move(out.equilibria[e]));
      kept.back().reached_by = 0;
    }
  out.equilibria = std::move(kept);
  out.solved = out.pruned = 0;
  for (SearchStart& s : out.starts) {
    out.solved += s.solved;
    out.pruned += s.pruned;
    if (s.equilibrium >= 0) s.equilibrium = index[static_cast<size_t>(s.equilibrium)];
    if (s.equilibrium >= 0) ++out.equilibria[static_cast<size_t>(s.equilibrium)].reached_by;
  }
}

}  // namespace

void run_workers(const Game& game, const SearchOptions& options, const EquilibriumOptions& each, StartQueue& queue, int jobs,
                 SearchResult& out) {
  Workers workers(game, options, each, queue, out);
  run_parallel(
      jobs,
      [&](int) {
        try {
          workers.work();
        } catch (...) {
          workers.fail(std::current_exception());
        }
      },
      jobs);
  workers.rethrow();
  if (options.stop_at_first) drop_after_first_certified(out);
}

}  // namespace gameplan::detail
