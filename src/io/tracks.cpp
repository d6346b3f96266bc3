#include "gameplan/io/tracks.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <numeric>
#include <sstream>

#include "gameplan/io/parameters.hpp"
#include "gameplan/io/scenario.hpp"

namespace gameplan {

Tracks read_eth_ucy(const std::string& text, const std::string& source, double dt) {
  Tracks t;
  t.source = source;
  t.dt = dt;
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream row(line);
    double frame = 0, id = 0, x = 0, y = 0;
    std::string extra;
    if (!(row >> frame >> id >> x >> y) || (row >> extra) || !std::isfinite(x) || !std::isfinite(y) ||
        frame != std::floor(frame) || id != std::floor(id) || frame < 0 || frame > 1e9 || std::abs(id) > 1e9)
      throw ScenarioError(fmt::format("{}:{}: expected 'frame pedestrian x y' (whole frame and pedestrian numbers, "
                                      "finite positions in metres)", source, line_no));
    auto& at = t.positions[static_cast<int>(frame)];
    if (!at.emplace(static_cast<int>(id), Eigen::Vector2d(x, y)).second)
      throw ScenarioError(fmt::format("{}:{}: pedestrian {} appears twice in frame {}", source, line_no,
                                      static_cast<int>(id), static_cast<int>(frame)));
  }
  if (t.positions.empty()) throw ScenarioError(source + ": no tracks");
  for (const auto& [f, _] : t.positions) t.frames.push_back(f);
  int step = 0;
  for (size_t i = 1; i < t.frames.size(); ++i) step = std::gcd(step, t.frames[i] - t.frames[i - 1]);
  t.frame_step = step > 0 ? step : 1;
  return t;
}

Tracks load_eth_ucy(const std::string& path, double dt) { return read_eth_ucy(read_text_file(path), path, dt); }

std::vector<TrackWindow> track_windows(const Tracks& t, int observe, int predict) {
  std::vector<TrackWindow> out;
  const int length = observe + predict;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int first : t.frames) {
    const int last_seen = first + (observe - 1) * t.frame_step;
    const auto at_last = t.positions.find(last_seen);
    if (at_last == t.positions.end()) continue;
    TrackWindow w;
    w.first_frame = first;
    for (const auto& [id, _] : at_last->second) {
      Mat P = Mat::Constant(2, length, nan);
      bool all = true;
      for (int k = 0; k < length; ++k) {
        const auto f = t.positions.find(first + k * t.frame_step);
        if (f == t.positions.end() || !f->second.count(id)) {
          all = false;
          continue;
        }
        P.col(k) = f->second.at(id);
      }
      w.pedestrians.push_back(id);
      w.positions.push_back(P);
      w.scored.push_back(all);
    }
    if (std::find(w.scored.begin(), w.scored.end(), true) != w.scored.end()) out.push_back(std::move(w));
  }
  return out;
}

}  // namespace gameplan
