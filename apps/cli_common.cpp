#include "cli_common.hpp"

#include "gameplan/io/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

namespace gameplan::cli {

namespace fs = std::filesystem;

namespace {
double seconds_now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

ProgressLine::ProgressLine() : terminal_(isatty(STDERR_FILENO) != 0), started_s_(seconds_now()) {}

ProgressLine::~ProgressLine() {
  if (!shown_) return;
  std::fputs("\r\033[K", stderr);  // the line is erased: the report follows in its place
  std::fflush(stderr);
}

void ProgressLine::show(const std::string& text) {
  if (!terminal_) return;
  const double now = seconds_now();
  if (now - started_s_ < 0.5 || now - last_s_ < 0.2) return;
  last_s_ = now;
  shown_ = true;
  fmt::print(stderr, "\r\033[K  {}", text);
  std::fflush(stderr);
}

void check_output_path(const std::string& path, const std::string& option,
                       const std::vector<std::string>& extensions) {
  const fs::path target(path);
  auto bad = [&](const std::string& why) {
    throw UsageError(option + " " + path + ": cannot write it: " + why);
  };
  if (path.empty()) bad("the file name is empty");
  if (!extensions.empty()) {
    std::string ext = target.extension().string();
    for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    bool known = false;
    std::string list;
    for (const auto& e : extensions) {
      known = known || e == ext;
      list += (list.empty() ? "" : ", ") + e;
    }
    if (!known) bad("the file name must end in " + list);
  }
  std::error_code ec;
  if (fs::is_directory(target, ec)) bad("it is a folder");
  const fs::path folder = target.has_parent_path() ? target.parent_path() : fs::path(".");
  if (!fs::is_directory(folder, ec)) bad("the folder " + folder.string() + " does not exist");
  if (::access(folder.c_str(), W_OK) != 0) bad("the folder " + folder.string() + " is not writable");
  if (fs::exists(target, ec) && ::access(target.c_str(), W_OK) != 0) bad("the file is not writable");
}

Scenario load_scenario_warned(const std::string& path) {
  Scenario sc = load_scenario(path);
  for (const std::string& w : scenario_warnings(sc)) fmt::print(stderr, "warning: {}: {}\n", path, w);
  return sc;
}

void write_file_atomically(const std::string& path, const std::string& content) {
  const fs::path target(path);
  if (target.has_parent_path() && !fs::exists(target.parent_path()))
    throw UsageError("cannot write " + path + ": the folder " + target.parent_path().string() +
                     " does not exist");
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw UsageError("cannot write " + path + ": permission denied or bad path");
    out << content;
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      throw UsageError("cannot write " + path + ": write failed (disk full?)");
    }
  }
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw UsageError("cannot write " + path + ": " + ec.message());
  }
}

std::string temporary_path(const std::string& suffix) {
  const fs::path dir = fs::temp_directory_path();
  static int counter = 0;
  return (dir / ("gameplan-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + suffix))
      .string();
}

namespace {
std::string find_plot_script() {
  if (const char* env = std::getenv("GAMEPLAN_PLOT_SCRIPT")) return env;
  for (const char* dir : {GAMEPLAN_SOURCE_PYTHON_DIR, GAMEPLAN_INSTALL_PYTHON_DIR}) {
    const fs::path p = fs::path(dir) / "gameplan_plot.py";
    if (fs::exists(p)) return p.string();
  }
  throw UsageError("cannot find gameplan_plot.py (set GAMEPLAN_PLOT_SCRIPT to its path)");
}
}  // namespace

void run_plot_script(const std::vector<std::string>& args) {
  // Debian's interpreter has python3-matplotlib; the first python3 on PATH may not.
  const char* python = std::getenv("GAMEPLAN_PYTHON");
  std::vector<std::string> argv{python ? python : "/usr/bin/python3", find_plot_script()};
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<char*> cargv;
  for (auto& a : argv) cargv.push_back(a.data());
  cargv.push_back(nullptr);
  std::fflush(stdout);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("plot: cannot start python");
  if (pid == 0) {
    ::execv(cargv[0], cargv.data());
    std::fprintf(stderr, "error: cannot run %s (install python3-matplotlib)\n", cargv[0]);
    std::_Exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  // The script exits 2 on bad input (a malformed result, an unwritable path) after printing why.
  if (WIFEXITED(status) && WEXITSTATUS(status) == 2)
    throw UsageError("plot: no figure was written (the reason is printed above)");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error("plot: the plotting script failed (exit " +
                             std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")");
}

void plot_from_json(const std::string& kind, const std::string& json_file, const std::string& json_text,
                    const std::string& figure, const std::vector<std::string>& extra) {
  std::string data = json_file;
  if (data.empty()) {
    data = temporary_path(".json");
    write_file_atomically(data, json_text);
  }
  try {
    std::vector<std::string> args{kind, data, "-o", figure};
    args.insert(args.end(), extra.begin(), extra.end());
    run_plot_script(args);
  } catch (...) {
    if (json_file.empty()) std::remove(data.c_str());
    throw;
  }
  if (json_file.empty()) std::remove(data.c_str());
}

nlohmann::json time_stats(std::vector<double> t) {
  if (t.empty()) return nullptr;
  std::sort(t.begin(), t.end());
  auto q = [&](double p) { return t[static_cast<size_t>(std::min<double>(t.size() - 1, std::floor(p * (t.size() - 1) + 0.5)))]; };
  const double mean = std::accumulate(t.begin(), t.end(), 0.0) / static_cast<double>(t.size());
  return {{"mean", mean}, {"median", q(0.5)}, {"p90", q(0.9)}, {"max", t.back()}};
}

nlohmann::json matrix_json(const Mat& M) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < M.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < M.cols(); ++c) row.push_back(M(r, c));
    rows.push_back(row);
  }
  return rows;
}

std::string weights_text(const Game& g, const PotentialAnalysis& a) {
  if (!a.is_potential) return "-";
  std::string s;
  for (int i = 0; i < g.num_agents(); ++i) {
    s += (i ? ", " : "") + g.agents[static_cast<size_t>(i)].name + " ";
    s += fmt::format("{:.4g}", a.weights(i));
  }
  return s;
}

}  // namespace gameplan::cli
