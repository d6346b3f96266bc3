#include "gameplan/io/observations.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "gameplan/io/parameters.hpp"
#include "gameplan/io/scenario.hpp"
#include "text.hpp"

namespace gameplan {

namespace {

/// A CSV line's cells, blanks and a carriage return trimmed.
std::vector<std::string> cells(const std::string& line) {
  std::vector<std::string> out = detail::split(line, ',');
  for (auto& s : out) {
    const auto b = s.find_first_not_of(" \t\r"), e = s.find_last_not_of(" \t\r");
    s = b == std::string::npos ? "" : s.substr(b, e - b + 1);
  }
  return out;
}

}  // namespace

std::vector<Observation> read_observations_csv(const std::string& text, const std::string& source, const Game& game) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  const auto fail = [&](const std::string& what) -> void {
    throw ScenarioError(fmt::format("{}:{}: {}", source, line_no, what));
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") != std::string::npos) break;
  }
  const std::vector<std::string> header = cells(line);
  if (header.size() < 3 || header[0] != "agent" || header[1] != "step")
    fail("expected a header 'agent,step,x,y[,...]' (long form: one row per agent and step)");
  // Each further column: a position axis (x, y, z) or a state entry x<r>.
  struct Column {
    int axis = -1, entry = -1;
  };
  std::vector<Column> columns;
  for (size_t c = 2; c < header.size(); ++c) {
    const std::string& h = header[c];
    Column col;
    if (h == "x" || h == "y" || h == "z") {
      col.axis = h == "x" ? 0 : h == "y" ? 1 : 2;
    } else if (h.size() > 1 && h[0] == 'x' && h.find_first_not_of("0123456789", 1) == std::string::npos) {
      col.entry = std::stoi(h.substr(1));
    } else {
      fail("column '" + h + "': expected x, y, z (the position) or x<r> (state entry r)");
    }
    columns.push_back(col);
  }
  std::map<std::string, int> agents;
  for (int i = 0; i < game.num_agents(); ++i) agents[game.agents[static_cast<size_t>(i)].name] = i;
  std::vector<Observation> out;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::vector<std::string> row = cells(line);
    if (row.size() != header.size())
      fail(fmt::format("{} cells, the header has {}", row.size(), header.size()));
    const auto who = agents.find(row[0]);
    if (who == agents.end()) fail("agent '" + row[0] + "' is not in the scenario");
    const Agent& agent = game.agents[static_cast<size_t>(who->second)];
    int step = -1;
    const auto [p, ec] = std::from_chars(row[1].data(), row[1].data() + row[1].size(), step);
    if (ec != std::errc() || p != row[1].data() + row[1].size() || step < 0 || step > game.horizon)
      fail(fmt::format("step '{}': expected a whole number in 0..{} (the horizon)", row[1], game.horizon));
    for (size_t c = 0; c < columns.size(); ++c) {
      const std::string& cell = row[c + 2];
      if (cell.empty()) continue;
      int entry = columns[c].entry;
      if (columns[c].axis >= 0) {
        const auto& pos = agent.dynamics->position_indices();
        if (columns[c].axis >= static_cast<int>(pos.size()))
          fail(fmt::format("column '{}': {} has no such position axis ({} dynamics)", header[c + 2], agent.name,
                           agent.dynamics->type_name()));
        entry = pos[static_cast<size_t>(columns[c].axis)];
      }
      if (entry >= agent.dynamics->state_dim())
        fail(fmt::format("column '{}': {} has {} state entries", header[c + 2], agent.name, agent.dynamics->state_dim()));
      double v = 0.0;
      const auto [q, ec2] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
      if (ec2 != std::errc() || q != cell.data() + cell.size() || !(std::abs(v) < 1e100))
        fail(fmt::format("column '{}': '{}' is not a finite number (of at most 1e100)", header[c + 2], cell));
      out.push_back({who->second, step, entry, v});
    }
  }
  if (out.empty()) throw ScenarioError(source + ": no observations (only a header)");
  return out;
}

std::vector<Observation> load_observations(const std::string& path, const Game& game) {
  return read_observations_csv(read_text_file(path), path, game);
}

std::string observations_csv(const Game& game, const Trajectory& joint) {
  std::string out = "agent,step,x,y\n";
  for (int i = 0; i < game.num_agents(); ++i) {
    const Agent& a = game.agents[static_cast<size_t>(i)];
    const auto& pos = a.dynamics->position_indices();
    if (pos.size() < 2) continue;
    const Trajectory t = agent_trajectory(game, joint, i);
    for (int k = 0; k < t.X.cols(); ++k)
      out += fmt::format("{},{},{},{}\n", a.name, k, t.X(pos[0], k), t.X(pos[1], k));
  }
  return out;
}

}  // namespace gameplan
