#pragma once
// The equilibrium search's workers (internal to the library).
#include "queue.hpp"

namespace gameplan::detail {

/// Solves the queue's starts into `out` with `jobs` workers, each taking the next start as soon
/// as it is free (no worker waits for another's slower solve), until `options.starts` are solved
/// or the queue has nothing left. A start whose rollout is in the mode of an equilibrium found
/// already is pruned (zero and solo always run); a converged answer onto an equilibrium
/// certified already, or being certified by a start before it, is merged without a certificate
/// of its own; every other answer that converged and is certified is a new equilibrium.
/// With one job the run is reproducible; with more, which starts are pruned or merged can
/// depend on which solve finished first. With stop_at_first the starts after the first
/// certified one are dropped from `out`, so that the answer is the same whatever the timing.
/// `each`: every start's solve options (initial_controls set per start).
void run_workers(const Game& game, const SearchOptions& options, const EquilibriumOptions& each, StartQueue& queue, int jobs,
                 SearchResult& out);

}  // namespace gameplan::detail
