#pragma once
// Scenario files generated for scaling studies (`gameplan generate`, the benchmarks).
#include <string>

namespace gameplan {

struct CircleSwapSpec {
  int agents = 8;
  double radius = -1;  // <= 0: 4 m, or N/8 m beyond N = 32 (neighbours then start 0.78 m apart)
  int horizon = 50;
  double dt = 0.1;
  double d_m = 1.0;           // proximity cost radius, unit coefficients
  double min_distance = 0.5;  // between every pair
};

/// N unicycles evenly on a circle, each driving to the antipode, as scenario YAML text.
std::string circle_swap_scenario(const CircleSwapSpec& spec);

}  // namespace gameplan
