#pragma once
// Internal: turning a Game's descriptions into cost terms of an Ocp with a given layout.
#include "gameplan/game/game.hpp"

namespace gameplan::detail {

std::vector<int> state_indices(const Game& g, const AgentLayout& l, int agent);
std::vector<int> position_indices(const Game& g, const AgentLayout& l, int agent);
/// Which positions of a pair term get derivatives: those of agents whose controls are free in
/// the layout (a best response's partner is replayed data).
PairDerivatives pair_derivatives(const AgentLayout& l, int a, int b);
std::vector<int> control_indices(const Game& g, const AgentLayout& l, int agent);

/// L^ii of `agent`, multiplied by scale[k].
void add_own_cost(const Game& g, const AgentLayout& l, int agent, TimeScale scale, Ocp& ocp);
/// The proximity penalty of one interaction, multiplied by scale[k].
void add_proximity(const Game& g, const AgentLayout& l, const Interaction& in, TimeScale scale,
                   Ocp& ocp);
/// Agent i's own cost J^i: L^ii + its joint-state costs + sum_j c^ij L^ij.
void add_agent_cost(const Game& g, const AgentLayout& l, int agent, Ocp& ocp);

AgentLayout all_free_layout(const Game& g);

}  // namespace gameplan::detail
