// gameplan plot: figures of a result file, drawn by the matplotlib script.
#include <fmt/format.h>

#include "cli_common.hpp"

namespace gameplan::cli {

namespace {
struct PlotArgs {
  std::string result, out, gif;
  int snapshots = 4;
  bool json = false;
};
}  // namespace

void register_plot(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<PlotArgs>();
  CLI::App* c = app.add_subcommand(
      "plot", "Draw trajectory snapshots of a result (agents, start and goal, nominal paths, "
              "safety radii) as PNG, and optionally a GIF animation.");
  c->add_option("result", args->result, "result file (JSON) from gameplan solve")->required()
      ->check(CLI::ExistingFile);
  c->add_option("-o,--out", args->out, "figure to write (PNG)")->required();
  c->add_option("--gif", args->gif, "also write an animation (GIF)");
  c->add_option("--snapshots", args->snapshots, "number of time snapshots")->capture_default_str()
      ->check(CLI::Range(1, 12));
  c->add_flag("--json", args->json, "print the summary as one JSON object");
  c->callback([args, &exit_code] {
    check_output_path(args->out, "-o", kFigureExtensions);
    if (!args->gif.empty()) check_output_path(args->gif, "--gif", {".gif"});
    std::vector<std::string> argv{"trajectories", args->result, "-o", args->out, "--snapshots",
                                  std::to_string(args->snapshots)};
    if (!args->gif.empty()) {
      argv.push_back("--gif");
      argv.push_back(args->gif);
    }
    run_plot_script(argv);
    if (args->json) {
      nlohmann::json j = {{"command", "plot"}, {"result", args->result}, {"figure", args->out},
                          {"gif", args->gif.empty() ? nlohmann::json(nullptr) : nlohmann::json(args->gif)}};
      fmt::print("{}\n", j.dump(2));
    } else {
      fmt::print("wrote {}{}\n", args->out, args->gif.empty() ? "" : " and " + args->gif);
    }
    exit_code = kOk;
  });
}

}  // namespace gameplan::cli
