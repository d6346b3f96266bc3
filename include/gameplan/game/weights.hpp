#pragma once
// Positive weights from pairwise ratio constraints w_i / w_j = rho_ij: the cycle condition of a
// weighted potential game (DESIGN.md sec. 2). Propagate along a spanning tree; every remaining
// edge must agree, and the first that does not closes the cycle that is reported.
#include <optional>
#include <string>
#include <vector>

#include "gameplan/types.hpp"

namespace gameplan {

/// Requires w_i / w_j = numerator / denominator. `source` names where the ratio comes from.
struct RatioEdge {
  int i = 0, j = 0;
  double numerator = 1.0, denominator = 1.0;
  std::string source;
  int first_step = -1, last_step = -1;  // the time steps the requirement comes from (-1: none)
  double ratio() const { return numerator / denominator; }
};

/// A cycle i_0 -> i_1 -> ... -> i_0 whose ratios do not multiply to 1.
struct RatioConflict {
  std::vector<int> cycle;         // closed: front() == back()
  std::vector<RatioEdge> edges;   // oriented along the cycle
  double product = 1.0;           // product of the oriented ratios; 1 if consistent
};

struct WeightSolution {
  bool consistent = true;
  Vec weights;  // normalised to geometric mean 1 in every connected component
  std::optional<RatioConflict> conflict;
};

WeightSolution solve_weight_ratios(int n, const std::vector<RatioEdge>& edges,
                                   double relative_tolerance = 1e-9);

}  // namespace gameplan
