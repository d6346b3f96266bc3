#include "gameplan/io/schema.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gameplan {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Builders that read as the table they make.
SchemaKey key(std::string name, std::string type, std::string help) {
  SchemaKey k;
  k.name = std::move(name);
  k.type = std::move(type);
  k.help = std::move(help);
  return k;
}
SchemaKey required(SchemaKey k) {
  k.required = true;
  return k;
}
SchemaKey by_default(SchemaKey k, std::string value) {
  k.default_value = std::move(value);
  return k;
}
SchemaKey in_unit(SchemaKey k, std::string unit) {
  k.unit = std::move(unit);
  return k;
}
SchemaKey ranged(SchemaKey k, double lower, double upper, bool lower_open = false, bool upper_open = false) {
  k.lower = lower;
  k.upper = upper;
  k.lower_open = lower_open;
  k.upper_open = upper_open;
  return k;
}
SchemaKey whole(SchemaKey k) {
  k.integer = true;
  return k;
}
SchemaKey one_of(std::string name, std::vector<std::string> choices, std::string help) {
  SchemaKey k = key(std::move(name), "one of", std::move(help));
  k.choices = std::move(choices);
  return k;
}
SchemaKey only_for(SchemaKey k, std::vector<std::string> types) {
  k.types = std::move(types);
  return k;
}

const std::vector<std::string> kDynamics = {"linear", "unicycle", "kinematic_unicycle", "car", "single_integrator"};
const std::vector<std::string> kConstraints = {"min_distance",   "distance_equality", "control_bounds",
                                               "state_bounds",   "speed_limit",       "cylinder_clearance"};

std::vector<SchemaSection> make_schema() {
  std::vector<SchemaSection> s;
  s.push_back({"", "The top level of a scenario file.",
               {
                   by_default(key("name", "string", "the scenario's name in outputs"), "the file's name"),
                   key("description", "string", "free text about the scene, kept with it"),
                   required(in_unit(whole(ranged(key("horizon", "integer", "T, the number of steps"), 1, 20000)), "steps")),
                   required(in_unit(ranged(key("dt", "number", "the length of a step"), 0, kInf, true), "s")),
                   by_default(one_of("integrator", {"euler", "rk4"},
                                     "the continuous-time models' integrator (unicycle, car); a model may set its own"),
                              "euler"),
                   required(key("agents", "list of agents", "the players, each a section `agents[]`; at least one")),
                   key("interactions", "list", "pair costs between agents, each a section `interactions[]`"),
                   key("constraints", "list", "shared constraints, each a section `constraints[]`"),
                   key("solve", "mapping", "how `gameplan solve` solves (section `solve`)"),
                   key("mpc", "mapping", "a receding-horizon run, `gameplan mpc` (section `mpc`)"),
                   key("fit", "mapping", "what `gameplan fit` estimates (section `fit`)"),
               }});
  s.push_back({"agents[]", "One player.",
               {
                   required(key("name", "string", "unique; no control characters, no surrounding spaces")),
                   required(key("dynamics", "mapping", "section `agents[].dynamics`")),
                   required(key("initial_state", "list of numbers", "x_0, one entry per state")),
                   required(key("cost", "mapping", "section `agents[].cost`")),
               }});
  s.push_back(
      {"agents[].dynamics",
       "The agent's model: `linear` x' = A x + B u; `unicycle` (x, y, heading, speed; turn rate and acceleration"
       "); `kinematic_unicycle` (a walking person: x, y, z, heading; speed and turn rate, z constant); `car` (a kinematic bicycle: x, y, "
       "heading, steering angle, speed; steering rate and acceleration); `single_integrator` (position; velocity).",
       {
           required(one_of("type", kDynamics, "the model")),
           required(only_for(key("A", "matrix", "n x n, the discrete-time state matrix"), {"linear"})),
           required(only_for(key("B", "matrix", "n x m, the control matrix"), {"linear"})),
           only_for(key("position", "list of integers", "the state indices of the agent's position (0-based), for "
                                                        "distances"),
                    {"linear"}),
           required(only_for(whole(ranged(key("dimension", "integer", "the position's dimension"), 1, kInf)),
                             {"single_integrator"})),
           by_default(only_for(whole(key("position_dims", "integer", "how many leading entries are a position, "
                                                                     "0..dimension")),
                               {"single_integrator"}),
                      "min(dimension, 3)"),
           required(only_for(in_unit(ranged(key("wheelbase", "number", "the car's wheelbase"), 0, kInf, true), "m"),
                             {"car"})),
           by_default(only_for(one_of("integrator", {"euler", "rk4"}, "this model's integrator"),
                               {"unicycle", "kinematic_unicycle", "car"}),
                      "the top level's"),
       }});
  s.push_back(
      {"agents[].cost",
       "1/2 (x_k - r_k)' Q (x_k - r_k) + 1/2 u_k' R u_k at every step, 1/2 (x_T - r_T)' Q_terminal (x_T - r_T) "
       "at the end, plus lanes. A weight matrix is a number (that times I), a list (a diagonal) or a full "
       "symmetric matrix.",
       {
           key("Q", "weight matrix", "n x n, positive semidefinite: the state's weight at every step"),
           required(key("R", "weight matrix", "m x m, positive definite: the control's weight")),
           key("Q_terminal", "weight matrix", "n x n, positive semidefinite: the state's weight at the end"),
           key("goal", "list of numbers", "the reference r_k = goal at every step; required with Q or Q_terminal "
                                          "unless `reference` is given"),
           key("reference", "rows or mapping", "T+1 rows of n numbers, or `{from: [...], to: [...]}` for the "
                                               "straight line between them; instead of `goal`"),
           key("lanes", "list", "lane-keeping costs, each a section `agents[].cost.lanes[]`"),
           key("joint_Q", "weight matrix", "an LQ cost on the joint state of all agents (sum of their n), "
                                           "positive semidefinite on the agent's own block"),
           by_default(key("joint_Q_terminal", "weight matrix", "its terminal weight; needs joint_Q"), "joint_Q"),
       }});
  s.push_back({"agents[].cost.lanes[]",
               "w/2 times the squared distance from the agent's position to a polyline, at every step.",
               {
                   required(key("points", "list of [x, y]", "the polyline, at least two distinct points")),
                   required(ranged(key("weight", "number", "w"), 0, kInf)),
               }});
  s.push_back(
      {"interactions[]",
       "The paper's proximity cost: c^ij 1{d < d_m} (d - d_m)^2 between every pair of the interaction's agents, "
       "d their distance. An exact potential game needs c^ij = c^i (form `treats_others_alike`, Lemma 4) or "
       "c^ij = c^j (`treated_alike`, Lemma 5); a matrix may be anything >= 0 with a zero diagonal, and "
       "`gameplan analyze` says whether it is a WCPDG.",
       {
           required(one_of("type", {"proximity"}, "the kind of interaction")),
           required(in_unit(ranged(key("d_m", "number", "the range: no cost beyond it"), 0, kInf, true), "m")),
           by_default(key("agents", "list of agent names", "who interacts; at least two"), "every agent"),
           key("coefficients", "matrix or mapping",
               "c^ij, a matrix in the order of `agents` (>= 0, zero diagonal), or `{agent: c > 0}` with `form`; "
               "required unless `schedule` is given"),
           one_of("form", {"treats_others_alike", "treated_alike"},
                  "with per-agent coefficients: c^ij = c^i, or c^ij = c^j"),
           key("schedule", "list", "coefficients that change with time, each a section `interactions[].schedule[]`; "
                                   "instead of `coefficients`"),
       }});
  s.push_back({"interactions[].schedule[]", "Coefficients from a step on, until the next entry's step.",
               {
                   required(whole(key("from_step", "integer", "the first step: 0 for the first entry, then increasing, "
                                                              "at most the horizon"))),
                   required(key("coefficients", "matrix or mapping", "as the interaction's `coefficients`")),
                   one_of("form", {"treats_others_alike", "treated_alike"}, "as the interaction's `form`"),
               }});
  s.push_back(
      {"constraints[]",
       "Hard constraints shared by agents. Distance constraints are written on the squared distance divided "
       "by 2d, so their values and violations are in metres.",
       {
           required(one_of("type", kConstraints, "the constraint")),
           by_default(key("agents", "list of agent names", "who is constrained (every pair of them for a distance)"),
                      "every agent"),
           required(only_for(in_unit(ranged(key("distance", "number", "min_distance: at least this apart; "
                                                                       "distance_equality: exactly (a rod)"),
                                             0, kInf, true),
                                     "m"),
                             {"min_distance", "distance_equality"})),
           only_for(key("lower", "number or list", "a bound for every entry, or one per entry (`none`: unbounded)"),
                    {"control_bounds", "state_bounds"}),
           only_for(key("upper", "number or list", "as lower"), {"control_bounds", "state_bounds"}),
           required(only_for(in_unit(ranged(key("max", "number", "the largest norm of the entries"), 0, kInf, true),
                                     "m/s"),
                             {"speed_limit"})),
           only_for(key("controls", "list of integers", "the control entries whose norm is limited"), {"speed_limit"}),
           only_for(key("states", "list of integers", "or the state entries"), {"speed_limit"}),
           required(only_for(key("around", "list of agent names", "the agents that are cylinders (people)"),
                             {"cylinder_clearance"})),
           required(only_for(in_unit(ranged(key("radius", "number", "the cylinder's radius"), 0, kInf, true), "m"),
                             {"cylinder_clearance"})),
           required(only_for(in_unit(ranged(key("height", "number", "the cylinder's height"), 0, kInf, true), "m"),
                             {"cylinder_clearance"})),
       }});
  s.push_back(
      {"solve", "How `gameplan solve` (and `equilibria`, `bench`) solve; every entry optional.",
       {
           by_default(whole(ranged(key("max_iterations", "integer", "outer iterations of the constrained solver"), 1,
                                   1000)),
                      "30"),
           by_default(ranged(key("constraint_tolerance", "number", "the largest violation accepted"), 0, kInf, true),
                      "1e-6"),
           by_default(whole(ranged(key("seed", "integer", "the symmetry-breaking perturbation's seed"), 0,
                                   4294967295.0)),
                      "1"),
           by_default(ranged(key("perturbation", "number", "the size of that perturbation of the cold start (0: none)"),
                             0, kInf),
                      "0.001"),
           by_default(one_of("second_order_dynamics", {"true", "false"},
                             "DDP steps (the dynamics' curvature) instead of iLQR: for cars"),
                      "false"),
           by_default(one_of("solver", {"potential", "algames", "mcp", "auto"},
                             "the potential solver, or a direct Nash solver for games that are not WCPDGs; auto: "
                             "the potential where the game is one"),
                      "auto"),
           by_default(one_of("backend", {"altro", "ipopt"}, "who minimises the potential"), "altro"),
           by_default(one_of("initial_guess", {"auto", "zero", "solo"},
                             "the cold start (solo: every agent's optimum alone)"),
                      "auto"),
           by_default(one_of("linear_solver", {"riccati", "sparse", "auto"},
                             "the potential solver's Newton step: the Riccati recursion or a sparse Cholesky (crowds)"),
                      "auto"),
       }});
  s.push_back(
      {"mpc", "`gameplan mpc`'s receding-horizon run; every entry optional.",
       {
           by_default(whole(ranged(key("steps", "integer", "world steps"), 1, 100000)), "100"),
           by_default(one_of("backend", {"altro", "ipopt"}, "who solves each step's potential"), "altro"),
           by_default(in_unit(ranged(key("time_budget_ms", "number", "per solve; 0: none"), 0, kInf), "ms"), "0"),
           by_default(in_unit(ranged(key("ipopt_time_budget_ms", "number", "the IPOPT backend's instead"), 0, kInf),
                              "ms"),
                      "time_budget_ms"),
           by_default(in_unit(ranged(key("goal_tolerance", "number", "a robot within this of its goal is there"), 0,
                                     kInf),
                              "m"),
                      "0.1"),
           by_default(in_unit(ranged(key("clearance_margin", "number",
                                         "added to every collision constraint of the plan"),
                                     0, kInf),
                              "m"),
                      "0"),
           by_default(key("reference_speed", "mapping", "`{agent: m/s}`: the reference moves along the start-goal "
                                                        "line at this speed; 0: the goal itself"),
                      "0"),
           key("people", "list or mapping",
               "agents the world moves by its social-force model, not by the plan (a list, each a section "
               "`mpc.people[]`), or recorded people replayed as they walked (a mapping: section `mpc.people`)"),
           by_default(in_unit(ranged(key("robot_radius", "number", "a robot's radius against replayed people"), 0,
                                     kInf),
                              "m"),
                      "0.3"),
           by_default(one_of("prediction", {"constant_velocity", "game", "recorded", "social_force"},
                             "how the planner predicts the people: extrapolated from their last two observations, "
                             "as agents of the planner's game, pedestrians of a fitted model (`model`, `people_share`), "
                             "by the recording's own future (a replay's upper bound: what no predictor can beat), "
                             "or the file's own people as agents of the game (social_force: the world's model moves "
                             "them)"),
                      "social_force; constant_velocity with a replay"),
           by_default(in_unit(ranged(key("prediction_radius", "number", "replayed people nearer a robot than this are "
                                                                       "predicted (at most 12, nearest first)"),
                                     0, kInf, true),
                              "m"),
                      "6"),
           by_default(key("model", "path", "a pedestrian model (`gameplan fit --tracks` writes one) for "
                                           "`prediction: game`, relative to the scenario file"),
                      "the built-in model"),
           by_default(ranged(key("people_share", "number",
                                 "with `prediction: game`: the people's share of keeping clear of the robots in the "
                                 "planner's game (1: they make way as much as the robots; 0: they do not yield, as "
                                 "recorded people, who do not see the robot)"),
                             0, 1),
                      "0"),
           key("goal_changes", "list", "goals that move during the run: each a section `mpc.goal_changes[]`"),
       }});
  s.push_back({"mpc.people", "Recorded people instead of the file's own (`gameplan mpc --episodes`): they walk as "
                             "recorded and do not react to the robots; the file's agents are the robots.",
               {
                   required(key("replay", "mapping", "section `mpc.people.replay`")),
                   by_default(in_unit(ranged(key("radius", "number", "a person's radius"), 0, kInf), "m"), "0.3"),
               }});
  s.push_back({"mpc.people.replay", "The recording.",
               {
                   required(key("file", "path", "the tracks, relative to the scenario file (or absolute)")),
                   by_default(one_of("format", {"eth-ucy"}, "`frame pedestrian x y` rows, 0.4 s between frames"),
                              "eth-ucy"),
                   by_default(whole(key("start_frame", "integer", "the first frame episodes may start at")),
                              "the recording's first"),
               }});
  s.push_back({"mpc.people[]", "A person of the world, moved toward its goal by social forces.",
               {
                   required(key("agent", "agent name", "a kinematic_unicycle or single_integrator agent")),
                   by_default(in_unit(ranged(key("preferred_speed", "number", ""), 0, kInf), "m/s"), "1.2"),
                   by_default(in_unit(ranged(key("max_speed", "number", ""), 0, kInf), "m/s"), "1.5"),
                   by_default(in_unit(ranged(key("relaxation_time", "number", "how fast it turns to its goal"), 0, kInf,
                                             true),
                                      "s"),
                              "0.5"),
                   by_default(ranged(key("repulsion", "number", "the strength of its push from others"), 0, kInf), "2"),
                   by_default(in_unit(ranged(key("range", "number", "the push's decay length"), 0, kInf, true), "m"),
                              "0.3"),
                   by_default(in_unit(ranged(key("body_radius", "number", ""), 0, kInf), "m"), "0.3"),
                   by_default(in_unit(ranged(key("robot_clearance", "number", "how far it keeps from robots"), 0, kInf),
                                      "m"),
                              "0.9"),
               }});
  s.push_back({"mpc.goal_changes[]", "A goal that changes at a step of the run.",
               {
                   required(whole(key("step", "integer", "the world step, 0..steps-1"))),
                   required(key("agent", "agent name", "")),
                   required(key("goal", "list of numbers", "the agent's new goal state")),
               }});
  s.push_back(
      {"fit",
       "What `gameplan fit scene.yaml observations.csv` estimates when no `--fit` flag is given (see "
       "[people.md](people.md)); every entry optional. `examples/fit/three_unicycles.yaml` has one.",
       {
           key("parameters", "list of paths", "the parameters to estimate, by their paths (below)"),
           key("bounds", "mapping", "`{PATH: [lower, upper]}`; `null` or `none` for no bound on that side. Weights, "
                                    "coefficients and `d_m` are bounded below by 0 without it"),
           key("shared", "list of lists of paths", "paths that share one value (the first path names it)"),
           by_default(in_unit(ranged(key("noise", "number", "the observations' standard deviation, for the "
                                                             "standard errors"),
                                     0, kInf),
                              "m"),
                      "estimated from the residual"),
       }});
  return s;
}

std::string join_or(const std::vector<std::string>& v) {
  std::string out;
  for (size_t i = 0; i < v.size(); ++i) out += (i == 0 ? "" : i + 1 == v.size() ? " or " : ", ") + v[i];
  return out;
}

std::string number_text(double v) {
  return v == std::floor(v) && std::abs(v) < 1e15 ? fmt::format("{:.0f}", v) : fmt::format("{:g}", v);
}

/// The key's "type" cell: the choices of a one-of key, the type otherwise.
std::string type_text(const SchemaKey& k) {
  if (k.choices.empty()) return k.type;
  std::string out;
  for (const auto& c : k.choices) out += (out.empty() ? "" : " \\| ") + ("`" + c + "`");
  return out;
}

std::string markdown_cell(std::string s) {
  std::string out;
  for (char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
  return out;
}

}  // namespace

std::string SchemaKey::bounds() const {
  const bool lo = std::isfinite(lower), hi = std::isfinite(upper);
  if (lo && hi && !lower_open && !upper_open) return number_text(lower) + ".." + number_text(upper);
  std::string out;
  if (lo) out += (lower_open ? "> " : ">= ") + number_text(lower);
  if (hi) out += (out.empty() ? "" : ", ") + std::string(upper_open ? "< " : "<= ") + number_text(upper);
  return out;
}

bool SchemaKey::in_range(double v) const {
  if (lower_open ? !(v > lower) : !(v >= lower)) return false;
  if (upper_open ? !(v < upper) : !(v <= upper)) return false;
  return !integer || v == std::floor(v);
}

bool SchemaKey::applies_to(const std::string& type) const {
  return types.empty() || std::find(types.begin(), types.end(), type) != types.end();
}

const SchemaKey& SchemaSection::key(const std::string& name) const {
  for (const auto& k : keys)
    if (k.name == name) return k;
  throw std::logic_error("schema: section '" + path + "' has no key '" + name + "'");
}

bool SchemaSection::has(const std::string& name) const {
  return std::any_of(keys.begin(), keys.end(), [&](const SchemaKey& k) { return k.name == name; });
}

std::string SchemaSection::names(const std::string& type) const {
  std::vector<std::string> v;
  for (const auto& k : keys)
    if (type.empty() || k.applies_to(type)) v.push_back(k.name);
  std::sort(v.begin(), v.end());
  std::string out;
  for (const auto& n : v) out += (out.empty() ? "" : ", ") + n;
  return out;
}

const std::vector<SchemaSection>& scenario_schema() {
  static const std::vector<SchemaSection> schema = make_schema();
  return schema;
}

const SchemaSection& schema_section(const std::string& path) {
  for (const auto& s : scenario_schema())
    if (s.path == path) return s;
  throw std::logic_error("schema: no section '" + path + "'");
}

std::string schema_markdown() {
  std::string out =
      "# Scenario files\n\n"
      "[Back to the README](../README.md). The reference of the YAML a scenario file is, section by section; "
      "`examples/` has a file for each feature. This page is printed by `gameplan schema --markdown` from the "
      "table the parser checks files with, and a test fails when the two differ.\n\n"
      "Every key is checked. An unknown key, a key that does not apply to its type (`distance` on "
      "`control_bounds`), a duplicate key, a number outside its range, an indefinite weight (Q, R, Q_terminal; "
      "`joint_Q` on the agent's own state), an empty name or one with control characters, or a start that "
      "violates a constraint is an error naming the file, the line and the key (exit 2). Numbers beyond 1e150 in "
      "magnitude are refused (their squares overflow). A key inside a list is named with its index: "
      "`agents[0].cost.R`.\n\n"
      "What is valid but will likely not mean what was meant gets a warning on stderr before any solve "
      "(and `Scenario.warnings` in Python), naming the entries: cost weights that span more than 1e12 (the "
      "small terms below the round-off of the large ones), a lane that turns back on itself, a weighted goal "
      "entry outside the agent's state bounds.\n\n"
      "A minimal file:\n\n"
      "```yaml\n"
      "horizon: 50\n"
      "dt: 0.1\n"
      "agents:\n"
      "  - name: robot\n"
      "    dynamics: {type: unicycle}\n"
      "    initial_state: [0, 0, 0.78, 0]\n"
      "    cost: {goal: [3, 3, 0.78, 0], Q: [0.1, 0.1, 0, 0], R: [1, 1], Q_terminal: [50, 50, 0, 5]}\n"
      "  - name: human\n"
      "    dynamics: {type: unicycle}\n"
      "    initial_state: [3, 0, 2.36, 0]\n"
      "    cost: {goal: [0, 3, 2.36, 0], Q: [0.1, 0.1, 0, 0], R: [1, 1], Q_terminal: [50, 50, 0, 5]}\n"
      "interactions:\n"
      "  - {type: proximity, d_m: 1.0, form: treats_others_alike, coefficients: {robot: 10, human: 1}}\n"
      "constraints:\n"
      "  - {type: control_bounds, lower: -3, upper: 3}\n"
      "```\n";
  for (const auto& s : scenario_schema()) {
    const bool typed = std::any_of(s.keys.begin(), s.keys.end(), [](const SchemaKey& k) { return !k.types.empty(); });
    out += "\n## " + (s.path.empty() ? std::string("The top level") : "`" + s.path + "`") + "\n\n" + s.help + "\n\n";
    out += typed ? "| key | for `type` | type | default | range | unit | meaning |\n|---|---|---|---|---|---|---|\n"
                 : "| key | type | default | range | unit | meaning |\n|---|---|---|---|---|---|\n";
    for (const auto& k : s.keys) {
      std::string row = "| `" + k.name + "` | ";
      if (typed) {
        std::string types;
        for (const auto& t : k.types) types += (types.empty() ? "" : ", ") + t;
        row += (types.empty() ? "all" : types) + " | ";
      }
      row += type_text(k) + " | " + (k.required ? "**required**" : markdown_cell(k.default_value)) + " | " +
             markdown_cell(k.bounds()) + " | " + k.unit + " | " + markdown_cell(k.help) + " |\n";
      out += row;
    }
  }
  out +=
      "\n## Parameter paths\n\n"
      "Any number a scenario file writes is named by its path: the keys from the top of the file joined by dots; "
      "a list entry by its index or, in `agents`, by the agent's name: `agents.agent1.cost.goal.0`, "
      "`agents.agent2.cost.R.1` (`.R.1.1` for a full matrix), `agents.agent1.initial_state.2`, "
      "`agents.car1.cost.lanes.0.weight`, `interactions.0.d_m`, `interactions.0.coefficients.agent3` "
      "(`.coefficients.1.2` for a matrix), `constraints.0.distance`. A default the file does not write is not a "
      "parameter: write it. `gameplan solve --sensitivity`, `gameplan fit`, the Python module "
      "(`Scenario.parameter`, `with_parameters`, `solve(..., sensitivities=...)`) and `gameplan.torch` all use "
      "these paths; a fitted file is the input's text with the numbers rewritten in place (comments kept).\n";
  return out;
}

std::string schema_text() {
  std::string out = "The scenario file's keys (gameplan schema --markdown: the reference page).\n";
  for (const auto& s : scenario_schema()) {
    out += "\n" + (s.path.empty() ? std::string("(top level)") : s.path) + "\n";
    for (const auto& k : s.keys) {
      std::string what = k.choices.empty() ? k.type : join_or(k.choices);
      if (!k.types.empty()) {
        std::string t;
        for (const auto& ty : k.types) t += (t.empty() ? "" : ", ") + ty;
        what += " [" + t + "]";
      }
      const std::string range = k.bounds().empty() ? "" : " " + k.bounds();
      const std::string unit = k.unit.empty() ? "" : " " + k.unit;
      const std::string dflt = k.required ? "required" : k.default_value.empty() ? "optional" : "default " + k.default_value;
      out += fmt::format("  {:<22} {}{}{} ({})", k.name, what, range, unit, dflt);
      out += k.help.empty() ? "\n" : ": " + k.help + "\n";
    }
  }
  return out;
}

}  // namespace gameplan
