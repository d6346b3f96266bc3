#pragma once
// Interaction groups: agents that cannot interact need not share one problem. Every pair term of
// a game (a proximity cost within d_m, a minimum distance) is identically zero, with a zero
// gradient, while the pair is farther apart than its range. When the agents split into groups
// whose members never come within range of another group's, the joint problem is the sum of the
// groups' problems: each group is a game of its own (a WCPDG's subgame is one, with the same
// weights), solved alone, and the joint trajectory of the group solutions is a solution of the
// whole game. The grouping is a guess from the agents' initial guess and their straight paths to their goals;
// cross_group_contacts() checks the answer, and a group that met another is merged with it and
// solved again.
#include <map>
#include <utility>
#include <vector>

#include "gameplan/game/game.hpp"

namespace gameplan {

/// Whether the agent has a goal position: its cost weighs its position (Q or Q_terminal) against
/// a reference. A lane-following car with only a speed reference has none. The goal is the
/// reference's last column.
bool has_goal_position(const Agent& agent);

/// Every pair of agents (i < j) that a pair term joins, with the largest range among its terms
/// (beyond it the terms and their gradients vanish): d_m of a proximity cost (zero for d >= d_m),
/// the distance of a minimum-distance constraint (inactive for d > d_min, so its multiplier is
/// 0). A rod or a cylinder clearance has no such range: infinity.
std::map<std::pair<int, int>, double> pair_ranges(const Game& game);

/// Agents (indices into game.agents, ascending) of each group; groups ordered by their first
/// agent. Two agents share a group when they share a pair term and, at the same step, come within
/// its range plus `margin` (m) along `guess` (its states must be a rollout of its controls) or
/// along their straight paths (start position moved uniformly to the goal position over the
/// horizon, the last column of the reference when the cost weights the position). Paths that
/// cross at different times do not join. An agent without a goal position, a pair term without
/// a range (a rod: a distance equality; a cylinder clearance) and a game with joint-state costs
/// (LQ games) put everyone concerned in one group.
std::vector<std::vector<int>> interaction_groups(const Game& game, const Trajectory& guess,
                                                 double margin);

/// Pairs of agents (i < j) in different groups that some pair term joins and that come within
/// its range at some step of `joint`: empty when the groups' solutions make one solution of the
/// whole game.
std::vector<std::pair<int, int>> cross_group_contacts(const Game& game,
                                                      const std::vector<std::vector<int>>& groups,
                                                      const Trajectory& joint);

/// The groups of a given joint trajectory (e.g. a result to verify): two agents share a group
/// when a pair term joins them and they come within its range + `margin` (m) at some step.
std::vector<std::vector<int>> trajectory_groups(const Game& game, const Trajectory& joint,
                                                double margin);

/// Merges the groups that contain the two agents of each contact.
std::vector<std::vector<int>> merge_groups(const std::vector<std::vector<int>>& groups,
                                           const std::vector<std::pair<int, int>>& contacts);

/// The game of the agents `members` (ascending) alone: their dynamics, costs, the interactions
/// and shared constraints among them; the rest do not exist.
Game subgame(const Game& game, const std::vector<int>& members);

/// Copies between a joint trajectory of the whole game and the joint trajectory of a subgame.
void extract_group(const Game& game, const std::vector<int>& members, const Trajectory& joint,
                   Trajectory& group);
void insert_group(const Game& game, const std::vector<int>& members, const Trajectory& group,
                  Trajectory& joint);

}  // namespace gameplan
