#pragma once
// gameplan mpc --episodes (apps/mpc_replay.cpp): planning among recorded people.
#include <string>

#include "gameplan/io/scenario.hpp"

namespace gameplan::cli {

struct ReplayCliArgs {
  std::string scenario, out, backend, plot, gif;
  int episodes = 1, steps = 0;
  unsigned seed = 1;
  double time_budget_ms = -1;
  bool json = false;
};

/// Runs the episodes and prints them; exit 0 when every episode succeeded, 1 otherwise.
int run_replay_episodes(const Scenario& scenario, const ReplayCliArgs& args);

}  // namespace gameplan::cli
