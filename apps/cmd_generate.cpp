// gameplan generate: scenario files for scaling studies (the circle swap of N unicycles, a grid
// of independent crossings).
#include <fmt/format.h>

#include <cmath>
#include <cstdio>

#include "cli_common.hpp"
#include "gameplan/io/generate.hpp"
#include "gameplan/io/scenario.hpp"

namespace gameplan::cli {

namespace {

struct CircleArgs : CircleSwapSpec {
  std::string out;
};

struct GridArgs : CrossingGridSpec {
  std::string out;
};

struct CrowdArgs : CrowdSpec {
  std::string out;
  bool mpc = false;
  int mpc_steps_given = 0;
};

// Writes a generated scenario after checking that it loads (e.g. a feasible start).
void emit(const std::string& text, const std::string& out, const char* what) {
  parse_scenario(text, what);
  if (out.empty()) {
    std::fputs(text.c_str(), stdout);
  } else {
    write_file_atomically(out, text);
    fmt::print(stderr, "wrote {}\n", out);
  }
}

}  // namespace

void register_generate(CLI::App& app, int& exit_code) {
  CLI::App* g = app.add_subcommand("generate", "Write scenario files for scaling studies.");
  g->require_subcommand(1);
  auto args = std::make_shared<CircleArgs>();
  CLI::App* c = g->add_subcommand(
      "circle", "N unicycles on a circle swapping to the antipodes (the many-agent benchmark).");
  c->add_option("--agents,-n", args->agents, "number of agents")->capture_default_str()
      ->check(CLI::Range(2, 1024));
  c->add_option("--radius", args->radius, "circle radius in m (default 4, or N/8 beyond N = 32)")
      ->check(CLI::PositiveNumber);
  c->add_option("--horizon", args->horizon, "steps")->capture_default_str()->check(CLI::Range(1, 20000));
  c->add_option("--dt", args->dt, "seconds per step")->capture_default_str()->check(CLI::PositiveNumber);
  c->add_option("--d-m", args->d_m, "proximity cost radius d_m (m)")->capture_default_str()
      ->check(CLI::PositiveNumber);
  c->add_option("--min-distance", args->min_distance, "minimum distance between every pair (m)")
      ->capture_default_str()->check(CLI::PositiveNumber);
  c->add_option("-o,--out", args->out, "write the scenario here (default: standard output)");
  c->callback([args, &exit_code] {
    if (!args->out.empty()) check_output_path(args->out, "-o");
    emit(circle_swap_scenario(*args), args->out, "generated circle scenario");
    exit_code = kOk;
  });
  auto grid = std::make_shared<GridArgs>();
  CLI::App* x = g->add_subcommand(
      "crossings", "G four-unicycle crossings on a grid, apart (independent interaction groups).");
  x->add_option("--groups,-g", grid->groups, "number of crossings (4 agents each)")->capture_default_str()
      ->check(CLI::Range(1, 256));
  x->add_option("--spacing", grid->spacing, "m between neighbouring crossings")->capture_default_str()
      ->check(CLI::Range(3.3, 1e6));
  x->add_option("-o,--out", grid->out, "write the scenario here (default: standard output)");
  x->callback([grid, &exit_code] {
    if (!grid->out.empty()) check_output_path(grid->out, "-o");
    emit(crossing_grid_scenario(*grid), grid->out, "generated crossings scenario");
    exit_code = kOk;
  });
  auto crowd = std::make_shared<CrowdArgs>();
  CLI::App* w = g->add_subcommand(
      "crowd", "A random crowd at constant density: starts and goals uniform in a square.");
  w->add_option("--agents,-n", crowd->agents, "number of agents")->capture_default_str()
      ->check(CLI::Range(2, 4096));
  w->add_option("--seed", crowd->seed, "random seed (the same seed, the same scene)")->capture_default_str();
  w->add_option("--density", crowd->density, "agents per m^2 (default 1/9: a 3 sqrt(N) m square)")
      ->check(CLI::PositiveNumber);
  w->add_option("--horizon", crowd->horizon, "steps")->capture_default_str()->check(CLI::Range(1, 20000));
  w->add_flag("--mpc", crowd->mpc, "add an mpc section: every agent plans in a loop (gameplan mpc runs it)");
  w->add_option("--mpc-steps", crowd->mpc_steps_given, "control steps of that loop (default twice the horizon)")
      ->check(CLI::Range(1, 1000000));
  w->add_option("-o,--out", crowd->out, "write the scenario here (default: standard output)");
  w->callback([crowd, &exit_code] {
    if (!crowd->out.empty()) check_output_path(crowd->out, "-o");
    if (crowd->mpc_steps_given > 0 && !crowd->mpc)
      throw CLI::ValidationError("--mpc-steps", "needs --mpc (it sets the steps of the mpc section)");
    crowd->mpc_steps = crowd->mpc ? (crowd->mpc_steps_given > 0 ? crowd->mpc_steps_given : 2 * crowd->horizon) : 0;
    emit(crowd_scenario(*crowd), crowd->out, "generated crowd scenario");
    exit_code = kOk;
  });
}

}  // namespace gameplan::cli
