#pragma once
// The equilibrium search's starts (internal to the library).
#include <string>
#include <vector>

#include "gameplan/search.hpp"

namespace gameplan::detail {

/// What stands between a start's converged answer and its certificate: the search merges an
/// answer onto an equilibrium certified already (or being certified by another of its jobs)
/// instead of judging the same point again. Called from the solving thread.
class CertificateGate {
 public:
  virtual ~CertificateGate() = default;
  /// True when `t` is an equilibrium certified already: no certificate of its own runs.
  virtual bool certified_already(const Trajectory& t) = 0;
  /// The verdict of the certificate that then ran on the answer certified_already turned down.
  virtual void judged(bool certified) = 0;
};

/// solve_equilibrium's solve from its start with the certificate's restarts, without the
/// fallback search (src/equilibrium.cpp). With a gate, only a converged answer is certified
/// (the search keeps no other), and one the gate says is certified already is returned without a
/// certificate, *merged (when given) set.
EquilibriumResult solve_start(const Game& game, const EquilibriumOptions& options, CertificateGate* gate = nullptr,
                              bool* merged = nullptr);

/// The options for a solve the progress display does not follow (a solo optimum, a start's
/// detour): `options` without its outer-iteration callback.
inline AltroOptions without_progress(AltroOptions options) {
  options.on_outer_iteration = nullptr;
  return options;
}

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
/// seeded samples of them; none when the pairs outnumber `budget`: see flipped_starts): each
/// agent's solo optimum along a lane that detours by half the pair's range to the chosen side at
/// the closest approach.
std::vector<StartCandidate> structured_starts(const Game& game, const SearchOptions& options, int budget);

/// When the close pairs outnumber the mode starts (a crowd), structured_starts leaves them out and
/// the search asks for these once it has an equilibrium: one start per pair that comes close on
/// `base` (an equilibrium; closest pairs first, at most `budget`), its two agents moved across each
/// other at their closest approach (each its solo optimum along its path on the base, detoured),
/// every other agent as on the base.
std::vector<StartCandidate> flipped_starts(const Game& game, const SearchOptions& options, const Trajectory& base,
                                           const std::string& base_name, int budget);

/// Who passes first, once the search has an equilibrium: one start per pair whose paths cross on
/// `base` (the pairs nearest in time at their crossing point first, at most `budget`), the agent
/// that went first following its own path late by twice its lead (its solo optimum tracking
/// the delayed path), every other agent as on the base.
std::vector<StartCandidate> delayed_starts(const Game& game, const SearchOptions& options, const Trajectory& base,
                                           const std::string& base_name, int budget);

/// `count` sampled starts around `around` (the particle idea): smooth perturbations of their
/// controls, `options.particles` per start wanted, weighted by their rollouts' merit (the
/// potential, or the sum of the agents' costs; constraint violations count against them) and
/// resampled toward the low ones. Each perturbs one random agent and those that come close to it
/// on its base (the neighbourhood where a mode can change). `joint`: an Ocp over every agent
/// whose cost is the merit (the potential problem; for a direct solve, null: the agents' costs
/// and no constraints). `round` seeds the draws (each round of samples its own).
std::vector<StartCandidate> sampled_starts(const Game& game, const Ocp* joint,
                                           const std::vector<StartCandidate>& around, int count,
                                           const SearchOptions& options, int round);

}  // namespace gameplan::detail
