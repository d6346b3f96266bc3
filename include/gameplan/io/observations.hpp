#pragma once
// Observed trajectories in (gameplan fit): CSV with a header, long form, one row per agent and
// observed step:
//     agent,step,x,y            positions alone (the common case: headings, speeds unknown)
//     agent,step,x,y,x2,x3      further state entries by index (x<r>: the agent's state entry r)
// `x`, `y` (and `z`) are the agent's position entries (its dynamics' position indices); steps
// may be missing; an empty cell is not observed.
#include <string>
#include <vector>

#include "gameplan/fit/fit.hpp"
#include "gameplan/game/game.hpp"

namespace gameplan {

/// Throws ScenarioError naming the file, line and column for anything that does not fit the
/// game (an unknown agent or column, a step outside 0..T, a number that is not one).
std::vector<Observation> read_observations_csv(const std::string& text, const std::string& source, const Game& game);
std::vector<Observation> load_observations(const std::string& path, const Game& game);

/// The positions of a joint trajectory in the same form (every agent with a position, every step).
std::string observations_csv(const Game& game, const Trajectory& joint);

}  // namespace gameplan
