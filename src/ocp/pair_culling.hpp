#pragma once
// Internal: which terms of a problem with many agents can act at a stage. A pair term (PairReach:
// a proximity cost, a minimum-distance constraint) is exactly zero, with zero derivatives, while
// its two positions are at least its range apart, so a broad phase over the positions at a stage
// finds the only pair terms that can be non-zero there: a sweep along one axis, O(N log N) to
// sort and then each position against those within one range on that axis (O(sqrt N) each in
// a crowd at constant density), instead of all N^2 / 2 pairs. Skipping the others is exact:
// the culled problem takes the same iterates as the whole one, bit for bit (test), because the
// terms are still summed in their own order and a skipped term would have added zero.
//
// Built once per problem (Ocp::pair_culling); queries are const and thread-safe (their scratch
// is per thread, sized by the first queries and reused after).
#include <utility>
#include <vector>

#include "gameplan/types.hpp"

namespace gameplan {
class Ocp;
}

namespace gameplan::detail {

/// A pair of blocks (indices into Ocp::blocks(), first < second) whose entries a term couples.
using BlockPair = std::pair<int, int>;

class PairCulling {
 public:
  /// Culling pays only with many agents and many pairs: it is enabled from this many positions
  /// on, when the pair terms of one kind are at least twice as many as the positions (a joint
  /// problem's N (N - 1) / 2, not a best response's N - 1).
  static constexpr int kMinPositions = 8;

  explicit PairCulling(const Ocp& ocp);
  bool enabled() const { return enabled_; }

  /// The cost terms to evaluate at x, in increasing order: the terms that are not pair terms
  /// and the pair terms whose positions are closer than their range. False when a position is
  /// not finite or too large for the grid: then every term must be evaluated (a NaN must
  /// reach the solver).
  bool costs_at(const CVecRef& x, std::vector<int>& terms) const { return at(costs_, x, nullptr, terms); }
  /// The same for the constraint terms, with the pair terms in `priced` (sorted; those with a
  /// non-zero multiplier at the stage, whose augmented term is not zero out of range) added.
  bool constraints_at(const CVecRef& x, const std::vector<int>* priced, std::vector<int>& terms) const {
    return at(constraints_, x, priced, terms);
  }
  /// The blocks a cost or constraint term couples, or (-1, -1) for a term within one block or
  /// one that is always evaluated (its pairs are in static_*_pairs).
  BlockPair cost_pair(int term) const { return costs_.pair_of[static_cast<size_t>(term)]; }
  BlockPair constraint_pair(int term) const { return constraints_.pair_of[static_cast<size_t>(term)]; }
  /// The block pairs the always-evaluated terms couple (their supports'), when known:
  /// false when a term declares no support (it may couple any two blocks).
  bool static_pairs_known() const { return static_known_; }
  const std::vector<BlockPair>& static_cost_pairs() const { return costs_.static_pairs; }
  const std::vector<BlockPair>& static_constraint_pairs() const { return constraints_.static_pairs; }
  /// The constraint terms that are pair terms (sorted).
  const std::vector<int>& pair_constraints() const { return constraints_.pair_terms; }

 private:
  struct Kind {
    std::vector<int> other;        // always evaluated, sorted
    std::vector<int> pair_terms;   // culled, sorted
    std::vector<BlockPair> pair_of;  // per term
    std::vector<BlockPair> static_pairs;
    // Per position p: the pair terms with a position q > p, as (q, term), sorted.
    std::vector<std::vector<std::pair<int, int>>> partners;
    std::vector<double> range2;    // per term: the squared range, with a round-off margin
  };
  bool at(const Kind& kind, const CVecRef& x, const std::vector<int>* priced, std::vector<int>& terms) const;
  void add_pairs(const Ocp& ocp, bool is_cost);

  bool enabled_ = false;
  bool static_known_ = true;
  std::vector<std::vector<int>> positions_;  // each distinct position's entries of x
  double cell_ = 0.0;                        // the largest range (with its margin)
  Kind costs_, constraints_;
};

}  // namespace gameplan::detail
