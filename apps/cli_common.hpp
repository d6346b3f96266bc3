#pragma once
// Shared pieces of the gameplan command-line tool.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "gameplan/game/potential.hpp"

namespace gameplan {
struct Scenario;
}

namespace gameplan::cli {

/// Exit codes: 0 success; 1 the run worked but the asked-for result did not hold (not a
/// potential game, not certified, did not converge); 2 bad input or usage.
enum Exit { kOk = 0, kResultFailed = 1, kBadInput = 2 };

/// An error in what the user gave us; printed as "error: ..." with exit code 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Throws UsageError (exit 2) when `path` could not be written: a folder, a missing or
/// unwritable parent folder, or (when `extensions` is not empty) a name without one of them.
/// Called before any work, so a long solve never ends in a failed write.
void check_output_path(const std::string& path, const std::string& option,
                       const std::vector<std::string>& extensions = {});
inline const std::vector<std::string> kFigureExtensions{".png", ".pdf", ".svg", ".jpg"};

/// The scenario file, its warnings (scenario_warnings) printed on stderr before any work.
Scenario load_scenario_warned(const std::string& path);

/// Writes the whole file or nothing: a temporary next to it, renamed into place.
void write_file_atomically(const std::string& path, const std::string& content);

/// Runs the plotting script (Debian's /usr/bin/python3 with matplotlib) with the arguments.
void run_plot_script(const std::vector<std::string>& args);
/// Draws `figure` with the plot script's `kind` from a JSON document: from `json_file` when the
/// user asked for it to be written (it already holds `json_text`), else from a temporary copy
/// that is removed afterwards. `extra` are further arguments of the script (e.g. --gif).
void plot_from_json(const std::string& kind, const std::string& json_file, const std::string& json_text,
                    const std::string& figure, const std::vector<std::string>& extra = {});

/// A temporary file name in the system temp directory (removed by the caller).
std::string temporary_path(const std::string& suffix);

std::string weights_text(const Game& g, const PotentialAnalysis& a);
nlohmann::json matrix_json(const Mat& M);
/// A number for JSON, null when it is not finite (NaN: not measured).
/// A number >= 0 (finite): CLI11's NonNegativeNumber would print its range with the largest
/// double written out; this says what was expected, e.g. "a number of milliseconds".
inline CLI::Validator non_negative(const std::string& what = "a number") {
  return CLI::Validator(
      [what](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v) || v < 0)
          return "expected " + what + " >= 0, got '" + text + "'";
        return {};
      },
      "NONNEGATIVE");
}

inline nlohmann::json finite_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
/// Times' mean, median, 90th percentile and max (nearest rank), null when there are none.
nlohmann::json time_stats(std::vector<double> t);

/// One line of progress on stderr for work that takes more than a moment, rewritten in place at
/// most five times a second once the work has run half a second (quick runs print nothing),
/// and cleared when it goes out of scope. Silent unless stderr is a terminal. Not thread-safe:
/// one caller at a time.
class ProgressLine {
 public:
  ProgressLine();
  ~ProgressLine();
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;
  void show(const std::string& text);

 private:
  bool terminal_;
  bool shown_ = false;
  double started_s_, last_s_ = -1.0;
};

/// Registers each command; the callback stores the command's exit code in `exit_code`.
void register_lq_check(CLI::App& app, int& exit_code);
void register_analyze(CLI::App& app, int& exit_code);
void register_solve(CLI::App& app, int& exit_code);
void register_equilibria(CLI::App& app, int& exit_code);
void register_plot(CLI::App& app, int& exit_code);
void register_generate(CLI::App& app, int& exit_code);
void register_bench(CLI::App& app, int& exit_code);
void register_mpc(CLI::App& app, int& exit_code);
void register_fit(CLI::App& app, int& exit_code);
void register_predict(CLI::App& app, int& exit_code);
void register_reference(CLI::App& app, int& exit_code);
/// Every command's --help ends with its example and the docs page to read.
void add_help_footers(CLI::App& app);

}  // namespace gameplan::cli
