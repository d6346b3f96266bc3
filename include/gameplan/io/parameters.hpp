#pragma once
// A scenario's numbers named by their paths in the file, so that sensitivities, `gameplan fit`,
// the Python module and the docs speak of the same parameter. A path is the keys from the top of
// the file joined by dots; in a list an entry is named by its index or, in a list of named
// entries (agents), by its name:
//     agents.agent1.cost.goal.0        interactions.0.d_m        agents.agent1.initial_state.2
//     interactions.0.coefficients.agent3   (or .coefficients.1.2 for a matrix)
// A changed document keeps the file's text, comments and layout: only the changed numbers are
// rewritten in place, so a fitted scenario reads like the one it came from.
#include <string>
#include <vector>

#include "gameplan/game/parameterized.hpp"
#include "gameplan/io/scenario.hpp"

namespace gameplan {

/// A YAML file's numbers by path (any file: a scenario, a pedestrian model).
class NumberDocument {
 public:
  /// Throws ScenarioError when the text is not YAML.
  NumberDocument(std::string yaml_text, std::string source);

  /// The number at `path`. Throws ScenarioError naming the path and the key where it stops
  /// being one (a key not in the file, an index past a list, an entry that is not a number).
  double get(const std::string& path) const;
  /// Sets the number at `path` (same errors); the value must be finite.
  void set(const std::string& path, double value);
  /// Where a path's number is in the text, found once for many sets (a located set skips
  /// parsing the file again).
  struct Location {
    size_t position = 0, length = 0;  // of the number's text in the original file
  };
  Location locate(const std::string& path) const;
  void set(const Location& at, double value);

  /// The document's text with the changed numbers written in.
  std::string text() const;
  const std::string& source() const { return source_; }

 private:
  std::string original_, source_;
  struct Change {
    size_t position, length;
    std::string text;
  };
  std::vector<Change> changes_;  // sorted by position, one per number
};

/// A scenario file's numbers by path.
class ScenarioDocument : public NumberDocument {
 public:
  /// Throws ScenarioError when the text is not a scenario (as parse_scenario).
  ScenarioDocument(std::string yaml_text, std::string source);
  static ScenarioDocument load(const std::string& path);
  /// The document as a scenario (parsed anew: every check of the parser applies to the values).
  Scenario scenario() const;
};

/// A file's text (ScenarioError when it cannot be read).
std::string read_text_file(const std::string& path);

/// The document's numbers at `paths` as a family of games: G(theta) is the document with
/// theta written at the paths, parsed (the parser's checks refuse a theta it would refuse in a
/// file). Throws ScenarioError for a path that names no number.
ParameterizedGame parameterized_game(const ScenarioDocument& document, const std::vector<std::string>& paths);
/// The same with parameters that several paths share: groups[p] are written with theta_p (its
/// first path names it, and its value starts it).
ParameterizedGame parameterized_game(const ScenarioDocument& document,
                                     const std::vector<std::vector<std::string>>& groups);

/// The shortest text that reads back as exactly `value` (YAML and JSON alike).
std::string number_text(double value);

}  // namespace gameplan
