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

/// G copies of the paper's four-unicycle crossing (examples/four_unicycles.yaml: corners of a
/// 3 m square to the opposite corners, 5 s, every pair >= 0.3 m apart, |omega|, |alpha| <= 3)
/// on a square grid `spacing` m apart: 4G agents whose groups never meet (a warehouse of
/// independent crossings), the many-agent scene that interaction groups split.
struct CrossingGridSpec {
  int groups = 4;
  double spacing = 10.0;  // m between neighbouring crossings' corners
};
std::string crossing_grid_scenario(const CrossingGridSpec& spec);

/// A random crowd at constant density: N unicycles whose starts and goals are uniform in a
/// square of area N / density (side 3 sqrt(N) m at the default 1/9 agent per m^2), starts at
/// least `separation` m apart and goals likewise, each heading for its goal; a proximity cost
/// within d_m with equal coefficients, a minimum distance between every pair and |u| <= 3.
/// The same seed gives the same scene on every platform (its own uniform mapping of mt19937_64).
struct CrowdSpec {
  int agents = 16;
  unsigned seed = 1;
  double density = 1.0 / 9.0;  // agents per m^2
  double separation = 0.5;     // m between starts, and between goals
  double d_m = 1.0;
  double min_distance = 0.3;
  double control_bound = 3.0;
  int horizon = 50;
  double dt = 0.1;
  int mpc_steps = 0;           // > 0: an mpc section, every agent planning for this many steps
};
/// Throws std::invalid_argument when the separation cannot be met in the square.
std::string crowd_scenario(const CrowdSpec& spec);

}  // namespace gameplan
