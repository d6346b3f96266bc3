#include "queue.hpp"

#include <algorithm>
#include <cmath>

namespace gameplan::detail {

std::string equilibrium_name(const FoundEquilibrium& e) {
  return "the equilibrium of " + std::string(std::isfinite(e.result.potential_value) ? "potential " : "total cost ") +
         std::to_string(ranking_value(e.result));
}

namespace {

// The bases of the next round of samples: the equilibria found so far (a sample near one is a
// start near a mode, a few steps from the next; the crowd's other agents stay at an
// equilibrium), or the structured starts while none is found.
std::vector<StartCandidate> sample_bases(const SearchResult& out, const std::vector<StartCandidate>& structured) {
  if (out.equilibria.empty()) return structured;
  std::vector<StartCandidate> bases;
  for (const FoundEquilibrium& e : out.equilibria) bases.push_back({"equilibrium", equilibrium_name(e), e.result.trajectory.U});
  return bases;
}

const FoundEquilibrium& best(const SearchResult& out) {
  return *std::min_element(out.equilibria.begin(), out.equilibria.end(), [](const auto& a, const auto& b) {
    return ranking_value(a.result) < ranking_value(b.result);
  });
}

}  // namespace

StartQueue::StartQueue(const Game& game, const SearchOptions& options, const Ocp* potential)
    : game_(game), options_(options), potential_(potential), mode_budget_(std::max(1, options.starts / 2)) {
  starts_ = structured_starts(game, options, mode_budget_);
  if (options.skip_zero)
    starts_.erase(std::remove_if(starts_.begin(), starts_.end(), [](const auto& c) { return c.kind == "zero"; }), starts_.end());
  structured_ = starts_;
  // A crowd's ways of passing (more close pairs than mode starts): one pair flipped at a time on
  // the best equilibrium the first starts found.
  flips_due_ = std::none_of(starts_.begin(), starts_.end(), [](const auto& c) { return c.kind == "mode"; });
}

bool StartQueue::refill(const SearchResult& out) {
  for (;;) {
    std::vector<StartCandidate> next;
    const FoundEquilibrium* lowest = out.equilibria.empty() ? nullptr : &best(out);
    if (phase_ == Phase::Flips) {
      phase_ = Phase::Orders;
      if (flips_due_ && lowest)
        next = flipped_starts(game_, options_, lowest->result.trajectory, equilibrium_name(*lowest), mode_budget_);
    } else if (phase_ == Phase::Orders) {
      phase_ = Phase::Samples;
      const int budget = static_cast<int>(std::floor(options_.order_share * options_.starts));
      if (lowest) next = delayed_starts(game_, options_, lowest->result.trajectory, equilibrium_name(*lowest), budget);
    } else {
      if (sample_rounds_ == kSampleRounds) return false;
      next = sampled_starts(game_, potential_, sample_bases(out, structured_), options_.starts - out.solved, options_,
                            sample_rounds_++);
    }
    if (next.empty()) continue;
    starts_.insert(starts_.end(), next.begin(), next.end());
    return true;
  }
}

}  // namespace gameplan::detail
