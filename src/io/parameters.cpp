#include "gameplan/io/parameters.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>

#include "text.hpp"

namespace gameplan {

namespace {

bool is_index(const std::string& key) {
  return !key.empty() && key.size() < 10 &&
         std::all_of(key.begin(), key.end(), [](unsigned char c) { return std::isdigit(c); });
}

std::string joined(const std::vector<std::string>& keys, size_t n) {
  std::string out;
  for (size_t i = 0; i < n; ++i) out += (i ? "." : "") + keys[i];
  return out;
}

/// The names a list's entries go by (their `name` keys), for a message.
std::string entry_names(const YAML::Node& list) {
  std::string names;
  for (size_t i = 0; i < list.size(); ++i)
    if (list[i].IsMap() && list[i]["name"].IsScalar())
      names += (names.empty() ? "" : ", ") + list[i]["name"].Scalar();
  return names;
}

}  // namespace

std::string number_text(double value) { return fmt::format("{}", value); }

NumberDocument::NumberDocument(std::string yaml_text, std::string source)
    : original_(std::move(yaml_text)), source_(std::move(source)) {
  try {
    (void)YAML::Load(original_);
  } catch (const YAML::Exception& e) {
    throw ScenarioError(source_ + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
}

ScenarioDocument::ScenarioDocument(std::string yaml_text, std::string source)
    : NumberDocument(std::move(yaml_text), std::move(source)) {
  (void)scenario();  // a document is a scenario, or fails as one
}

std::string read_text_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ScenarioError(path + ": cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

ScenarioDocument ScenarioDocument::load(const std::string& path) { return ScenarioDocument(read_text_file(path), path); }

NumberDocument::Location NumberDocument::locate(const std::string& path) const {
  const std::vector<std::string> keys = detail::split(path, '.');
  const auto fail = [&](size_t depth, const std::string& what) -> Location {
    const std::string at = depth ? " (at '" + joined(keys, depth) + "')" : "";
    throw ScenarioError(source_ + ": parameter '" + path + "'" + at + ": " + what);
  };
  YAML::Node node = YAML::Load(original_);
  for (size_t d = 0; d < keys.size(); ++d) {
    const std::string& key = keys[d];
    if (key.empty()) return fail(d, "empty key (two dots, or a dot at an end)");
    if (node.IsMap()) {
      const YAML::Node next = static_cast<const YAML::Node&>(node)[key];
      if (!next.IsDefined()) {
        std::string have;
        for (const auto& kv : node) have += (have.empty() ? "" : ", ") + kv.first.as<std::string>();
        return fail(d, "no key '" + key + "' in the file (it has: " + have +
                           "); a default the file does not write cannot be a parameter: write it");
      }
      node.reset(next);
    } else if (node.IsSequence()) {
      if (is_index(key)) {
        const size_t i = std::stoul(key);
        if (i >= node.size())
          return fail(d, fmt::format("index {} past the end of a list of {}", i, node.size()));
        node.reset(node[i]);
      } else {
        size_t found = node.size();
        for (size_t i = 0; i < node.size() && found == node.size(); ++i) {
          const YAML::Node entry = node[i];
          if (entry.IsMap() && entry["name"].IsScalar() && entry["name"].Scalar() == key) found = i;
        }
        if (found == node.size()) {
          const std::string names = entry_names(node);
          return fail(d, "no entry named '" + key + "' in the list" +
                             (names.empty() ? " (its entries have no names: use an index)"
                                            : " (names: " + names + ")"));
        }
        node.reset(node[found]);
      }
    } else {
      return fail(d, "'" + joined(keys, d) + "' is a single value, it has no key '" + key + "'");
    }
  }
  if (!node.IsScalar()) return fail(keys.size(), "names a list or a mapping, not a number");
  double value = 0.0;
  try {
    value = node.as<double>();
  } catch (const YAML::Exception&) {
    return fail(keys.size(), "is '" + node.Scalar() + "', not a number");
  }
  (void)value;
  const auto pos = static_cast<size_t>(node.Mark().pos);
  const std::string& text = node.Scalar();
  if (original_.compare(pos, text.size(), text) != 0)
    return fail(keys.size(), "the number is quoted or spread over lines: write it plainly to use it as a parameter");
  return {pos, text.size()};
}

double NumberDocument::get(const std::string& path) const {
  const Location at = locate(path);
  for (const Change& c : changes_)
    if (c.position == at.position) return std::stod(c.text);
  return YAML::Load(original_.substr(at.position, at.length)).as<double>();
}

void NumberDocument::set(const std::string& path, double value) {
  if (!std::isfinite(value))
    throw ScenarioError(source_ + ": parameter '" + path + "': the value must be finite");
  set(locate(path), value);
}

void NumberDocument::set(const Location& at, double value) {
  if (!std::isfinite(value)) throw ScenarioError(source_ + ": a parameter's value must be finite");
  const Change change{at.position, at.length, number_text(value)};
  const auto it = std::lower_bound(changes_.begin(), changes_.end(), change,
                                   [](const Change& a, const Change& b) { return a.position < b.position; });
  if (it != changes_.end() && it->position == at.position)
    *it = change;
  else
    changes_.insert(it, change);
}

std::string NumberDocument::text() const {
  std::string out;
  out.reserve(original_.size() + 16 * changes_.size());
  size_t from = 0;
  for (const Change& c : changes_) {
    out.append(original_, from, c.position - from);
    out += c.text;
    from = c.position + c.length;
  }
  out.append(original_, from, std::string::npos);
  return out;
}

Scenario ScenarioDocument::scenario() const { return parse_scenario(text(), source()); }

}  // namespace gameplan

namespace gameplan {

namespace {

/// The numbers of `base` that the document's numbers at `at` (one parameter: one path, or the
/// paths that share it) are copied into, found by writing a probe value there and parsing:
/// every number of the game that changes must become the probe itself. False when that does
/// not hold (a number the game derives, the dynamics, a change of structure): such a parameter
/// is only ever built by parsing.
bool copied_into(const ScenarioDocument& doc, const std::vector<ScenarioDocument::Location>& at,
                 const std::vector<std::string>& paths, double value, Game& base, std::vector<double*>& fields) {
  bool outside_game = true;  // every path in solve: or mpc:
  for (const std::string& path : paths) {
    const std::string first = path.substr(0, path.find('.'));
    if (first == "horizon" || first == "dt" || path.find(".dynamics.") != std::string::npos) return false;
    outside_game = outside_game && (first == "solve" || first == "mpc" || first == "fit");
  }
  const double probe = value + 0.5 * std::max(std::abs(value), 1.0) + 0.0123456789;
  ScenarioDocument probed = doc;
  for (const auto& l : at) probed.set(l, probe);
  Game g;
  try {
    g = probed.scenario().game;
  } catch (const ScenarioError&) {
    return false;
  }
  const std::vector<double*> before = game_numbers(base), after = game_numbers(g);
  if (before.size() != after.size() || g.agents.size() != base.agents.size()) return false;
  fields.clear();
  for (size_t i = 0; i < before.size(); ++i) {
    if (*after[i] == *before[i] || (std::isnan(*after[i]) && std::isnan(*before[i]))) continue;
    if (*after[i] != probe) return false;
    fields.push_back(before[i]);
  }
  return !fields.empty() || outside_game;  // a number the game does not hold changes nothing
}

}  // namespace

ParameterizedGame parameterized_game(const ScenarioDocument& document, const std::vector<std::string>& paths) {
  std::vector<std::vector<std::string>> groups;
  for (const auto& p : paths) groups.push_back({p});
  return parameterized_game(document, groups);
}

ParameterizedGame parameterized_game(const ScenarioDocument& document,
                                     const std::vector<std::vector<std::string>>& groups) {
  ParameterizedGame family;
  const size_t P = groups.size();
  family.values.resize(static_cast<Eigen::Index>(P));
  std::vector<std::vector<ScenarioDocument::Location>> at(P);
  for (size_t p = 0; p < P; ++p) {
    if (groups[p].empty()) throw ScenarioError(document.source() + ": a parameter needs a path");
    family.names.push_back(groups[p].front());
    for (const auto& path : groups[p]) at[p].push_back(document.locate(path));
    family.values(static_cast<Eigen::Index>(p)) = document.get(groups[p].front());
  }
  family.game = [document, at](const Vec& theta) {
    ScenarioDocument d = document;
    for (size_t p = 0; p < at.size(); ++p)
      for (const auto& l : at[p]) d.set(l, theta(static_cast<Eigen::Index>(p)));
    return d.scenario().game;
  };
  // The fast form: the document's game with theta copied into the numbers each parameter
  // fills. A parameter the probe cannot map must keep its document value, or the game is parsed.
  auto base = std::make_shared<Game>(document.scenario().game);
  std::vector<std::vector<size_t>> fields(P);
  std::vector<bool> mapped(P);
  {
    const std::vector<double*> numbers = game_numbers(*base);
    for (size_t p = 0; p < P; ++p) {
      std::vector<double*> f;
      mapped[p] = copied_into(document, at[p], groups[p], family.values(static_cast<Eigen::Index>(p)), *base, f);
      for (double* q : f)
        fields[p].push_back(static_cast<size_t>(std::find(numbers.begin(), numbers.end(), q) - numbers.begin()));
    }
  }
  const Vec values0 = family.values;
  const auto parse = family.game;
  family.unchecked_game = [base, fields, mapped, values0, parse](const Vec& theta) {
    for (size_t p = 0; p < mapped.size(); ++p)
      if (!mapped[p] && theta(static_cast<Eigen::Index>(p)) != values0(static_cast<Eigen::Index>(p))) return parse(theta);
    Game g = *base;
    const std::vector<double*> numbers = game_numbers(g);
    for (size_t p = 0; p < fields.size(); ++p)
      for (size_t i : fields[p]) *numbers[i] = theta(static_cast<Eigen::Index>(p));
    return g;
  };
  return family;
}

}  // namespace gameplan
