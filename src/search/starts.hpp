#pragma once
// The equilibrium search's starts (internal to the library).
#include <string>
#include <vector>

#include "gameplan/search.hpp"

namespace gameplan::detail {

struct StartCandidate {
  std::string kind, description;
  Mat U;  // joint controls (nu x T)
};

/// Adds the cold start's seeded tie-breaking perturbation (EquilibriumOptions::perturbation, seed)
/// to U: one generator, one order, so that the search's zero start is solve_equilibrium's.
void add_tie_breaking(const EquilibriumOptions& o, Mat& U);

/// Zero controls and every agent's solo optimum (both with the solve's seeded tie-breaking
/// perturbation, as solve_equilibrium's cold start), then one start per way the pairs that come
/// close along the solo paths can pass each other (every combination of sides, or `budget`
/// seeded samples of them): each agent's solo optimum along a lane that detours by half the pair's
/// range to the chosen side at the closest approach.
std::vector<StartCandidate> structured_starts(const Game& game, const SearchOptions& options, int budget);

/// `count` sampled starts around `around` (the particle idea): smooth perturbations of their
/// controls, `options.particles` per start wanted, weighted by their rollouts' merit (the
/// potential, or the sum of the agents' costs; constraint violations count against them) and
/// resampled toward the low ones. `joint`: an Ocp over every agent whose cost is the merit (the
/// potential problem; for a direct solve, null: the agents' costs and no constraints).
std::vector<StartCandidate> sampled_starts(const Game& game, const Ocp* joint,
                                           const std::vector<StartCandidate>& around, int count,
                                           const SearchOptions& options);

}  // namespace gameplan::detail
