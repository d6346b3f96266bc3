// gameplan: equilibria of multi-agent trajectory games through potential games.
#include <fmt/format.h>

#include <cstdio>

#include "cli_common.hpp"
#include "gameplan/io/scenario.hpp"

int main(int argc, char** argv) {
  using namespace gameplan::cli;
  CLI::App app{
      "gameplan: open-loop generalized Nash equilibria of multi-agent trajectory games, found by "
      "recognising weighted constrained potential games and solving one optimal-control problem."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "gameplan 0.1.0");
  int exit_code = kOk;
  register_lq_check(app, exit_code);
  register_analyze(app, exit_code);
  register_solve(app, exit_code);
  register_equilibria(app, exit_code);
  register_plot(app, exit_code);
  register_generate(app, exit_code);
  register_bench(app, exit_code);
  register_mpc(app, exit_code);
  register_fit(app, exit_code);
  register_predict(app, exit_code);
  register_reference(app, exit_code);
  add_help_footers(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kBadInput;
  } catch (const gameplan::ScenarioError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return kBadInput;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return kBadInput;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return kBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return kResultFailed;
  }
  return exit_code;
}
