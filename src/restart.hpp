#pragma once
// Restarts of the equilibrium solve after the certificate found an agent that can gain.
#include "gameplan/ocp/ocp.hpp"
#include "gameplan/verify/certificate.hpp"

namespace gameplan::detail {

/// Puts the best responses of the agents that can gain into t.U and returns how many (0: the
/// certificate found no better controls for anyone). In a potential game each lowers the
/// potential by its weighted gain, and two agents that no pair term joins, at the candidate or
/// with both changed, lower it by the sum: so every such agent is re-seeded in one restart
/// instead of one agent per restart (the one that gains most first; one within range of an
/// agent already re-seeded waits for the next restart). Without the potential's problem
/// (`ocp` null: the direct solvers) only the one that gains most. t.X must be t.U's rollout.
int reseed_gainers(const Game& game, const Ocp* ocp, const Certificate& c, Trajectory& t);

}  // namespace gameplan::detail
