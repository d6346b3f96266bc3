#pragma once
// A family of games G(theta) around theta0, each parameter named (by its path in the scenario
// file: gameplan/io/parameters.hpp), for sensitivities and fits.
#include <functional>
#include <string>
#include <vector>

#include "gameplan/game/game.hpp"

namespace gameplan {

/// names[p] is parameter p's name; `game` builds G(theta) and throws (std::exception) for a
/// theta outside what the game allows (a negative weight).
struct ParameterizedGame {
  std::vector<std::string> names;
  Vec values;
  std::function<Game(const Vec& theta)> game;
};

}  // namespace gameplan
