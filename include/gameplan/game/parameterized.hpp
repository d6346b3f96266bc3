#pragma once
// A family of games G(theta) around theta0, each parameter named (by its path in the scenario
// file: gameplan/io/parameters.hpp), for sensitivities and fits.
#include <functional>
#include <string>
#include <vector>

#include "gameplan/game/game.hpp"

namespace gameplan {

/// names[p] is parameter p's name; `game` builds G(theta) and throws (std::exception) for a
/// theta outside what the game allows (a negative weight). `unchecked_game`, when given, builds
/// the same game faster and without those checks: for difference quotients, whose theta +- h
/// may step outside (a weight at 0) where the game is still the same formula.
struct ParameterizedGame {
  std::vector<std::string> names;
  Vec values;
  std::function<Game(const Vec& theta)> game;
  std::function<Game(const Vec& theta)> unchecked_game;
};

/// Every number of a game's description (initial states, cost matrices, references, lanes,
/// interaction ranges and coefficients, constraint distances and bounds), in a fixed order;
/// not its dynamics, horizon or dt.
std::vector<double*> game_numbers(Game& game);

}  // namespace gameplan
