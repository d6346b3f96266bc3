#pragma once
// The equilibrium search's queue of starts, phase by phase (internal to the library).
#include <string>
#include <vector>

#include "starts.hpp"

namespace gameplan::detail {

/// "the equilibrium of potential 95.109888" (of total cost, for the direct solvers).
std::string equilibrium_name(const FoundEquilibrium& e);

/// The starts in the order they are tried: the structured ones (half the budget for the ways of
/// passing), then, each time they run out, the next phase's, built from what was found: the
/// crowd's flips (when due), the order starts, then rounds of samples, as many as the budget
/// left (to stand in for pruned ones).
class StartQueue {
 public:
  /// `potential`: the potential problem the samples are weighted on; null for a direct solve.
  StartQueue(const Game& game, const SearchOptions& options, const Ocp* potential);
  size_t size() const { return starts_.size(); }
  const StartCandidate& operator[](size_t s) const { return starts_[s]; }
  /// The next phase's starts appended, built from `found`; false when no phase has any left.
  bool refill(const SearchResult& found);

 private:
  enum class Phase { Flips, Orders, Samples };
  static constexpr int kSampleRounds = 3;
  const Game& game_;
  const SearchOptions& options_;
  const Ocp* potential_;
  int mode_budget_;
  std::vector<StartCandidate> starts_, structured_;
  bool flips_due_ = false;
  Phase phase_ = Phase::Flips;
  int sample_rounds_ = 0;
};

}  // namespace gameplan::detail
