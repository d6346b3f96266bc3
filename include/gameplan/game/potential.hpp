#pragma once
// Deciding whether a game is a weighted constrained potential dynamic game (WCPDG), with which
// weights, and building the potential OCP whose solutions are open-loop GNEs (Theorem 1).
#include <string>

#include "gameplan/game/game.hpp"
#include "gameplan/game/weights.hpp"

namespace gameplan {

enum class PotentialStructure {
  Decoupled,             // no coupling costs: any positive weights work
  Dyadic,                // Lemma 3: two agents, always a WCPDG
  TreatsOthersAlike,     // Lemma 4: c^ij = c^i,  w^i proportional to c^i
  TreatedAlikeByOthers,  // Lemma 5: c^ij = c^j,  w^i proportional to 1/c^i
  AllCoefficientsEqual,  // Lemmas 4 and 5 together: an exact potential game up to scale
  GeneralWeighted,       // coefficients consistent on every cycle of the interaction graph
  LinearQuadratic,       // Lemma 1 on the cost matrices of an LQ game
  NotPotential
};

std::string to_string(PotentialStructure s);

struct PotentialAnalysis {
  bool is_potential = false;
  PotentialStructure structure = PotentialStructure::NotPotential;
  /// w^i, one per agent for the whole horizon: agent i's cost gradient is w^i times the
  /// potential's (Lemma 1). Constant in time because Theorem 1's proof needs it (DESIGN.md
  /// sec. 2); a game whose ratios c^ij/c^ji change between steps is not a WCPDG.
  Vec weights;
  /// When not a WCPDG: the pair or cycle whose coefficients are inconsistent, with the numbers.
  std::string diagnosis;
  int conflict_step = -1;
  std::optional<RatioConflict> conflict;
};

PotentialAnalysis analyze_potential(const Game& game, double relative_tolerance = 1e-9);

/// The potential OCP: min sum_k P_k + P_T with
/// P_k = sum_i L^ii_k / w^i + sum_{i<j} (c^ij_k / w^i) L^ij_k  (+ LQ blocks Q^i[i,:] / w^i),
/// subject to the agents' dynamics and the shared constraints.
/// Throws std::logic_error when the analysis says the game is not a WCPDG.
Ocp make_potential_ocp(const Game& game, const PotentialAnalysis& analysis);

}  // namespace gameplan
