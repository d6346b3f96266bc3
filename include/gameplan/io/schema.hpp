#pragma once
// The scenario file's schema as data: every section's keys with their type, default, bounds,
// unit and meaning. The parser takes from it the keys each section accepts, the choices of
// every one-of key, the range of every plain number and which keys are required, and words
// its errors from it; `gameplan schema --markdown` prints it as docs/scenarios.md, and a test
// fails when that page and the parser disagree.
#include <limits>
#include <string>
#include <vector>

namespace gameplan {

struct SchemaKey {
  std::string name;
  /// What the value is, in words: "integer", "number", "string", "one of", "list of numbers",
  /// "weight matrix", "mapping", ...
  std::string type;
  bool required = false;
  std::string default_value;  // in words; empty: none (optional and absent means off)
  std::string unit;           // "s", "m", "m/s", ... or empty
  std::string help;
  /// A one-of key's values, in the order its errors list them.
  std::vector<std::string> choices;
  /// A typed section's (dynamics, constraints) keys apply to these values of its `type` only;
  /// empty: to every type.
  std::vector<std::string> types;
  /// A plain number's range, checked by the parser (NaN-free; open ends exclude the bound).
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();
  bool lower_open = false, upper_open = false;
  bool integer = false;  // a whole number
  /// The range in words ("> 0", "1..20000", ">= 0"), empty when unbounded.
  std::string bounds() const;
  bool in_range(double v) const;
  bool applies_to(const std::string& type) const;
};

struct SchemaSection {
  /// Where the section is in the file: "" (the top level), "agents[]", "agents[].cost", ...
  std::string path;
  std::string help;
  std::vector<SchemaKey> keys;
  /// Throws std::logic_error for a key the section does not have (a parser bug).
  const SchemaKey& key(const std::string& name) const;
  bool has(const std::string& name) const;
  /// Its keys' names, sorted, comma-separated (for "allowed: ..."); with `type`, those that
  /// apply to it.
  std::string names(const std::string& type = "") const;
};

const std::vector<SchemaSection>& scenario_schema();
/// Throws std::logic_error for a section the schema does not have.
const SchemaSection& schema_section(const std::string& path);

/// The reference page (docs/scenarios.md).
std::string schema_markdown();
/// The same as plain text for a terminal: one line per key.
std::string schema_text();

}  // namespace gameplan
