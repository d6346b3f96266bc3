#include "gameplan/io/scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <Eigen/Eigenvalues>

#include "gameplan/equilibrium.hpp"
#include "gameplan/io/schema.hpp"
#include "gameplan/model/dynamics.hpp"

namespace gameplan {

namespace {

/// The rows and columns [offset, offset + size) of a matrix; size -1 means all of it.
struct Block {
  int offset = 0, size = -1;
};

class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const YAML::Node& node, const std::string& key,
                         const std::string& what) const {
    std::ostringstream os;
    os << source_;
    if (node.IsDefined() && node.Mark().line >= 0) os << ":" << node.Mark().line + 1;
    os << ": " << key << ": " << what;
    throw ScenarioError(os.str());
  }

  /// A mapping with plain, distinct keys (yaml-cpp keeps the first of two equal keys silently).
  void check_unique_keys(const YAML::Node& map, const std::string& key) const {
    if (!map.IsMap()) fail(map, key, "expected a mapping (key: value pairs)");
    std::set<std::string> seen;
    for (const auto& kv : map) {
      if (!kv.first.IsScalar()) fail(kv.first, key.empty() ? "(top level)" : key, "keys must be plain names");
      const std::string k = kv.first.as<std::string>();
      if (!seen.insert(k).second)
        fail(kv.first, key.empty() ? k : key + "." + k,
             "duplicate key (YAML would silently keep the first value)");
    }
  }

  void check_keys(const YAML::Node& map, const std::string& key,
                  const std::set<std::string>& allowed) const {
    check_unique_keys(map, key);
    for (const auto& kv : map) {
      const std::string k = kv.first.as<std::string>();
      if (!allowed.count(k)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(kv.first, key.empty() ? k : key + "." + k, "unknown key (allowed: " + list + ")");
      }
    }
  }

  /// A section of the schema: distinct plain keys, each one the section has (and, with `type`,
  /// one that applies to that type), every required one present.
  void section(const YAML::Node& map, const std::string& key, const SchemaSection& sec, const std::string& type = "") const {
    check_unique_keys(map, key);
    for (const auto& kv : map) {
      const std::string k = kv.first.as<std::string>();
      if (!sec.has(k)) fail(kv.first, join(key, k), "unknown key (allowed: " + sec.names() + ")");
      if (!type.empty() && !sec.key(k).applies_to(type))
        fail(kv.first, join(key, k), "unknown key for type " + type + " (its keys: " + sec.names(type) + ")");
    }
    for (const auto& k : sec.keys)
      if (k.required && (type.empty() || k.applies_to(type))) (void)require(map, k.name, key);
  }

  /// A one-of key's value; `what` names the kind in the message ("unknown dynamics 'x'").
  std::string choice(const YAML::Node& n, const std::string& key, const SchemaKey& spec,
                     const std::string& what = "") const {
    const std::string v = string(n, key);
    if (std::find(spec.choices.begin(), spec.choices.end(), v) != spec.choices.end()) return v;
    std::string list;
    for (size_t i = 0; i < spec.choices.size(); ++i)
      list += (i == 0 ? "" : i + 1 == spec.choices.size() ? " or " : ", ") + spec.choices[i];
    fail(n, key, what.empty() ? "expected " + list : "unknown " + what + " '" + v + "' (expected " + list + ")");
  }

  /// A plain number in the range the schema gives it.
  double bounded(const YAML::Node& n, const std::string& key, const SchemaKey& spec) const {
    const double v = number(n, key);
    if (!spec.in_range(v))
      fail(n, key, "must be " + std::string(spec.integer ? "an integer " : "") +
                       (spec.bounds().find("..") != std::string::npos ? "in " : "") + spec.bounds() +
                       (spec.unit.empty() ? "" : " (" + spec.unit + ")"));
    return v;
  }

  YAML::Node require(const YAML::Node& map, const std::string& name, const std::string& key) const {
    const YAML::Node n = map[name];
    if (!n.IsDefined() || n.IsNull()) fail(map, join(key, name), "is required");
    return n;
  }

  double number(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(n, key, "expected a number");
    double v = 0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(n, key, "expected a number, got '" + n.Scalar() + "'");
    }
    if (!std::isfinite(v)) fail(n, key, "expected a finite number, got '" + n.Scalar() + "'");
    // Costs square these numbers: beyond 1e150 the squares overflow to infinity.
    if (std::abs(v) > 1e150)
      fail(n, key, "'" + n.Scalar() + "' is too large to compute with (at most 1e150 in magnitude)");
    return v;
  }

  int integer(const YAML::Node& n, const std::string& key) const {
    const double v = number(n, key);
    if (v != std::floor(v) || std::abs(v) > 1e9) fail(n, key, "expected an integer");
    return static_cast<int>(v);
  }

  std::string string(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(n, key, "expected a string");
    return n.Scalar();
  }

  Vec vector(const YAML::Node& n, const std::string& key, int size = -1) const {
    if (!n.IsSequence()) fail(n, key, "expected a list of numbers");
    Vec v(static_cast<Eigen::Index>(n.size()));
    for (size_t r = 0; r < n.size(); ++r)
      v(static_cast<Eigen::Index>(r)) = number(n[r], key + "[" + std::to_string(r) + "]");
    if (size >= 0 && v.size() != size)
      fail(n, key, "expected " + std::to_string(size) + " entries, got " + std::to_string(v.size()));
    return v;
  }

  /// A matrix as a list of rows. With square_weight, a number means number * I and a flat list
  /// means a diagonal matrix.
  Mat matrix(const YAML::Node& n, const std::string& key, int rows, int cols,
             bool square_weight = false) const {
    if (square_weight && n.IsScalar()) return number(n, key) * Mat::Identity(rows, cols);
    if (!n.IsSequence() || n.size() == 0) fail(n, key, "expected a matrix (list of rows)");
    if (square_weight && n[0].IsScalar()) {
      const Vec d = vector(n, key, rows);
      return d.asDiagonal();
    }
    const int r = static_cast<int>(n.size());
    if (!n[0].IsSequence()) fail(n, key, "expected a matrix (list of rows)");
    const int c = static_cast<int>(n[0].size());
    if ((rows >= 0 && r != rows) || (cols >= 0 && c != cols))
      fail(n, key, "expected a " + dims(rows, cols) + " matrix, got " + dims(r, c));
    Mat M(r, c);
    for (int i = 0; i < r; ++i) {
      const Vec row = vector(n[static_cast<size_t>(i)], key + "[" + std::to_string(i) + "]", c);
      M.row(i) = row.transpose();
    }
    return M;
  }

  /// A name as a label: not empty, no control characters (newlines), no surrounding spaces.
  std::string name(const YAML::Node& n, const std::string& key) const {
    const std::string v = string(n, key);
    if (v.empty()) fail(n, key, "must not be empty");
    for (unsigned char ch : v)
      if (ch < 0x20 || ch == 0x7f) fail(n, key, "must not contain control characters such as newlines");
    if (v.front() == ' ' || v.back() == ' ') fail(n, key, "must not begin or end with a space");
    return v;
  }

  /// A symmetric weight matrix that is positive semidefinite (or definite), on `block`.
  void check_weight(const YAML::Node& n, const std::string& key, const Mat& M, bool definite,
                    Block block = {}) const {
    if ((M - M.transpose()).cwiseAbs().maxCoeff() > 1e-12 * M.cwiseAbs().maxCoeff())
      fail(n, key, "must be symmetric");
    const int size = block.size < 0 ? static_cast<int>(M.rows()) : block.size;
    const Mat S = 0.5 * (M + M.transpose()).block(block.offset, block.offset, size, size);
    const std::string where = block.size < 0 ? "" : " on the agent's own state (rows and columns " +
                                                        std::to_string(block.offset) + ".." +
                                                        std::to_string(block.offset + size - 1) + ")";
    const double scale = S.cwiseAbs().maxCoeff();
    Eigen::SelfAdjointEigenSolver<Mat> es(S, Eigen::EigenvaluesOnly);
    if (es.info() != Eigen::Success || !es.eigenvalues().allFinite())
      fail(n, key, "its eigenvalues cannot be computed (entries too large?)");
    const double lo = es.eigenvalues().minCoeff();
    if (definite && !(lo > 1e-14 * scale))
      fail(n, key, "must be positive definite" + where + " (smallest eigenvalue " + std::to_string(lo) + ")");
    if (!definite && lo < -1e-12 * scale)
      fail(n, key, "must be positive semidefinite" + where + " (smallest eigenvalue " +
                       std::to_string(lo) + "): the agent's own problem would be unbounded below");
  }

  static std::string join(const std::string& a, const std::string& b) {
    return a.empty() ? b : a + "." + b;
  }
  static std::string dims(int r, int c) {
    return (r < 0 ? std::string("?") : std::to_string(r)) + "x" +
           (c < 0 ? std::string("?") : std::to_string(c));
  }

 private:
  std::string source_;
};

// A per-step reference: T+1 rows of the agent's state, or {from: x_a, to: x_b} for the
// straight line between them over the horizon.
Mat read_reference(const Reader& rd, const YAML::Node& n, const std::string& key, int nx, int T) {
  if (n.IsMap()) {
    rd.check_keys(n, key, {"from", "to"});
    const Vec a = rd.vector(rd.require(n, "from", key), key + ".from", nx);
    const Vec b = rd.vector(rd.require(n, "to", key), key + ".to", nx);
    Mat R(nx, T + 1);
    for (int k = 0; k <= T; ++k) R.col(k) = a + (b - a) * (static_cast<double>(k) / T);
    return R;
  }
  if (!n.IsSequence() || static_cast<int>(n.size()) != T + 1)
    rd.fail(n, key, "expected T+1 = " + std::to_string(T + 1) + " rows of " + std::to_string(nx) +
                        " numbers, or {from: [...], to: [...]}");
  return rd.matrix(n, key, T + 1, nx).transpose();
}

Integrator read_integrator(const Reader& rd, const YAML::Node& n, const std::string& key) {
  return rd.choice(n, key, schema_section("").key("integrator")) == "rk4" ? Integrator::RK4 : Integrator::Euler;
}

DynamicsPtr read_dynamics(const Reader& rd, const YAML::Node& n, const std::string& key, double dt,
                          Integrator default_integrator) {
  const SchemaSection& sec = schema_section("agents[].dynamics");
  rd.check_unique_keys(n, key);
  const std::string type = rd.choice(rd.require(n, "type", key), key + ".type", sec.key("type"), "dynamics");
  rd.section(n, key, sec, type);  // keys of another model are errors, not ignored
  const Integrator integrator = n["integrator"].IsDefined()
                                    ? read_integrator(rd, n["integrator"], key + ".integrator")
                                    : default_integrator;
  try {
    if (type == "linear") {
      const Mat A = rd.matrix(rd.require(n, "A", key), key + ".A", -1, -1);
      if (A.rows() != A.cols()) rd.fail(n["A"], key + ".A", "must be square");
      const Mat B = rd.matrix(rd.require(n, "B", key), key + ".B", static_cast<int>(A.rows()), -1);
      std::vector<int> pos;
      if (n["position"].IsDefined()) {
        const Vec p = rd.vector(n["position"], key + ".position");
        for (int r = 0; r < p.size(); ++r) {
          if (p(r) < 0 || p(r) >= A.rows() || p(r) != std::floor(p(r)))
            rd.fail(n["position"], key + ".position", "entries must be state indices (0-based)");
          if (std::find(pos.begin(), pos.end(), static_cast<int>(p(r))) != pos.end())
            rd.fail(n["position"], key + ".position",
                    "state index " + std::to_string(static_cast<int>(p(r))) + " is listed twice");
          pos.push_back(static_cast<int>(p(r)));
        }
      }
      return std::make_shared<LinearDynamics>(A, B, pos);
    }
    if (type == "unicycle") {
      return std::make_shared<UnicycleDynamics>(dt, integrator);
    }
    if (type == "kinematic_unicycle") {
      return std::make_shared<KinematicUnicycleDynamics>(dt, integrator);
    }
    if (type == "car") {
      const double L = rd.bounded(n["wheelbase"], key + ".wheelbase", sec.key("wheelbase"));
      return std::make_shared<CarDynamics>(dt, L, integrator);
    }
    if (type == "single_integrator") {
      const int dim = static_cast<int>(rd.bounded(n["dimension"], key + ".dimension", sec.key("dimension")));
      const int pd = n["position_dims"].IsDefined()
                         ? rd.integer(n["position_dims"], key + ".position_dims")
                         : std::min(dim, 3);
      if (pd < 0 || pd > dim) rd.fail(n["position_dims"], key + ".position_dims", "must be in [0, dimension]");
      return std::make_shared<SingleIntegratorDynamics>(dim, dt, pd);
    }
  } catch (const std::invalid_argument& e) {
    rd.fail(n, key, e.what());
  }
  rd.fail(n["type"], key + ".type", "dynamics '" + type + "' is in the schema but not read (a parser bug)");
}

std::vector<int> read_agent_list(const Reader& rd, const YAML::Node& n, const std::string& key,
                                 const std::map<std::string, int>& index) {
  if (!n.IsSequence()) rd.fail(n, key, "expected a list of agent names");
  std::vector<int> out;
  for (size_t r = 0; r < n.size(); ++r) {
    const std::string nm = rd.string(n[r], key);
    auto it = index.find(nm);
    if (it == index.end()) rd.fail(n[r], key, "no agent named '" + nm + "'");
    if (std::find(out.begin(), out.end(), it->second) != out.end())
      rd.fail(n[r], key, "agent '" + nm + "' is listed twice");
    out.push_back(it->second);
  }
  return out;
}

// c^ij among the interaction's agents `who` (in that order), as a |who| x |who| matrix, from
// either a matrix or per-agent values with a named form.
Mat read_coefficients(const Reader& rd, const YAML::Node& n, const std::string& key,
                      const std::map<std::string, int>& index, const std::vector<int>& who,
                      const std::vector<std::string>& names, const YAML::Node& form_node,
                      const std::string& form_key) {
  const int M = static_cast<int>(who.size());
  auto label = [&](int local) { return names[static_cast<size_t>(who[static_cast<size_t>(local)])]; };
  if (n.IsSequence()) {
    if (form_node.IsDefined()) rd.fail(form_node, form_key, "only applies to per-agent coefficients");
    const Mat C = rd.matrix(n, key, M, M);
    for (int i = 0; i < M; ++i)
      for (int j = 0; j < M; ++j) {
        const std::string where = "c[" + label(i) + "][" + label(j) + "] = " + std::to_string(C(i, j));
        if (i == j && C(i, j) != 0.0)
          rd.fail(n, key, where + ": the diagonal must be 0 (an agent has no interaction with itself)");
        if (C(i, j) < 0.0) rd.fail(n, key, where + ": coefficients must be >= 0");
      }
    return C;
  }
  if (!n.IsMap())
    rd.fail(n, key, "expected a " + std::to_string(M) + "x" + std::to_string(M) +
                        " matrix or a mapping agent: value");
  if (!form_node.IsDefined())
    rd.fail(n, form_key, "per-agent coefficients need form: treats_others_alike (c^ij = c^i, "
                         "Lemma 4) or treated_alike (c^ij = c^j, Lemma 5)");
  const std::string form = rd.choice(form_node, form_key, schema_section("interactions[]").key("form"));
  rd.check_unique_keys(n, key);
  Vec c = Vec::Constant(M, std::nan(""));
  for (const auto& kv : n) {
    const std::string nm = kv.first.as<std::string>();
    auto it = index.find(nm);
    if (it == index.end()) rd.fail(kv.first, key, "no agent named '" + nm + "'");
    const auto pos = std::find(who.begin(), who.end(), it->second);
    if (pos == who.end()) rd.fail(kv.first, key + "." + nm, "agent '" + nm + "' is not one of this interaction's agents");
    const double v = rd.number(kv.second, key + "." + nm);
    if (!(v > 0)) rd.fail(kv.second, key + "." + nm, "must be > 0");
    c(static_cast<int>(pos - who.begin())) = v;
  }
  for (int i = 0; i < M; ++i)
    if (std::isnan(c(i))) rd.fail(n, key, "no coefficient for agent '" + label(i) + "'");
  Mat C(M, M);
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < M; ++j) C(i, j) = i == j ? 0.0 : (form == "treats_others_alike" ? c(i) : c(j));
  return C;
}

}  // namespace

namespace {
Scenario parse_checked(const std::string& text, const std::string& source);
}  // namespace

Scenario parse_scenario(const std::string& text, const std::string& source) {
  // yaml-cpp throws on conversions we did not anticipate (a mapping used as a key, ...):
  // report those like every other input error.
  try {
    return parse_checked(text, source);
  } catch (const YAML::Exception& e) {
    throw ScenarioError(source + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
}

namespace {
// fit: parameters (paths), bounds {path: [lo, hi]} (null or none: no bound), shared groups,
// noise. The paths are resolved against the file by the fit itself (ScenarioDocument).
void read_fit_section(const Reader& rd, const YAML::Node& f, FitSettings& fs) {
  const SchemaSection& sec = schema_section("fit");
  rd.section(f, "fit", sec);
  const auto paths = [&](const YAML::Node& n, const std::string& key) {
    if (!n.IsSequence()) rd.fail(n, key, "expected a list of parameter paths (agents.agent1.cost.goal.0, ...)");
    std::vector<std::string> out;
    for (size_t i = 0; i < n.size(); ++i) out.push_back(rd.string(n[i], key + "[" + std::to_string(i) + "]"));
    return out;
  };
  if (f["parameters"].IsDefined()) fs.parameters = paths(f["parameters"], "fit.parameters");
  if (f["shared"].IsDefined()) {
    const YAML::Node sh = f["shared"];
    if (!sh.IsSequence()) rd.fail(sh, "fit.shared", "expected a list of lists of paths");
    for (size_t i = 0; i < sh.size(); ++i) {
      const std::string key = "fit.shared[" + std::to_string(i) + "]";
      fs.shared.push_back(paths(sh[i], key));
      if (fs.shared.back().size() < 2) rd.fail(sh[i], key, "a shared value needs at least two paths");
    }
  }
  if (f["bounds"].IsDefined()) {
    const YAML::Node b = f["bounds"];
    rd.check_unique_keys(b, "fit.bounds");
    for (const auto& kv : b) {
      const std::string path = kv.first.as<std::string>(), key = "fit.bounds." + path;
      if (!kv.second.IsSequence() || kv.second.size() != 2) rd.fail(kv.second, key, "expected [lower, upper]");
      double lu[2];
      for (size_t e = 0; e < 2; ++e) {
        const YAML::Node v = kv.second[e];
        lu[e] = v.IsNull() || (v.IsScalar() && v.Scalar() == "none") ? std::nan("") : rd.number(v, key);
      }
      if (lu[0] > lu[1]) rd.fail(kv.second, key, "lower bound above the upper");
      fs.bounds.push_back({path, {lu[0], lu[1]}});
    }
  }
  if (f["noise"].IsDefined()) fs.noise = rd.bounded(f["noise"], "fit.noise", sec.key("noise"));
}

// mpc.people: the agents the world moves by its social-force model, with its parameters.
/// A path in the file, relative to the file's folder (or absolute).
std::string resolved(const std::string& path, const std::string& source) {
  if (path.empty() || path.front() == '/') return path;
  const size_t slash = source.rfind('/');
  return slash == std::string::npos ? path : source.substr(0, slash + 1) + path;
}

// mpc.people as a mapping: recorded people replayed.
void read_mpc_replay(const Reader& rd, const YAML::Node& n, const std::string& source, MpcSettings& ms) {
  const SchemaSection& sec = schema_section("mpc.people");
  rd.section(n, "mpc.people", sec);
  MpcReplaySettings r;
  if (n["radius"].IsDefined()) r.radius = rd.bounded(n["radius"], "mpc.people.radius", sec.key("radius"));
  const SchemaSection& rs = schema_section("mpc.people.replay");
  const YAML::Node rp = n["replay"];
  rd.section(rp, "mpc.people.replay", rs);
  r.file = rd.string(rp["file"], "mpc.people.replay.file");
  r.path = resolved(r.file, source);
  if (rp["format"].IsDefined()) r.format = rd.choice(rp["format"], "mpc.people.replay.format", rs.key("format"));
  if (rp["start_frame"].IsDefined())
    r.start_frame = static_cast<int>(rd.bounded(rp["start_frame"], "mpc.people.replay.start_frame", rs.key("start_frame")));
  ms.replay = r;
}

void read_mpc_people(const Reader& rd, const YAML::Node& m, const Game& g, const std::map<std::string, int>& index,
                     MpcSettings& ms) {
  if (!m["people"].IsDefined()) return;
  const YAML::Node list = m["people"];
  if (!list.IsSequence()) rd.fail(list, "mpc.people", "expected a list");
  for (size_t r = 0; r < list.size(); ++r) {
    const std::string key = "mpc.people[" + std::to_string(r) + "]";
    const YAML::Node n = list[r];
    const SchemaSection& sec = schema_section("mpc.people[]");
    rd.section(n, key, sec);
    MpcPersonSettings p;
    const std::string nm = rd.string(rd.require(n, "agent", key), key + ".agent");
    auto f = index.find(nm);
    if (f == index.end()) rd.fail(n["agent"], key + ".agent", "no agent named '" + nm + "'");
    p.agent = f->second;
    const std::string type = g.agents[static_cast<size_t>(p.agent)].dynamics->type_name();
    if (type != "kinematic_unicycle" && type != "single_integrator")
      rd.fail(n["agent"], key + ".agent", "a person needs kinematic_unicycle or single_integrator dynamics");
    for (const auto& ps : ms.people)
      if (ps.agent == p.agent) rd.fail(n["agent"], key + ".agent", "'" + nm + "' is listed twice");
    auto positive = [&](const char* name, double& out) {
      if (n[name].IsDefined()) out = rd.bounded(n[name], key + "." + name, sec.key(name));
    };
    positive("preferred_speed", p.preferred_speed);
    positive("max_speed", p.max_speed);
    positive("relaxation_time", p.relaxation_time);
    positive("repulsion", p.repulsion);
    positive("range", p.range);
    positive("body_radius", p.body_radius);
    positive("robot_clearance", p.robot_clearance);
    ms.people.push_back(p);
  }
}

// mpc.goal_changes: goals that move during the run.
void read_mpc_goal_changes(const Reader& rd, const YAML::Node& m, const Game& g,
                           const std::map<std::string, int>& index, MpcSettings& ms) {
  if (!m["goal_changes"].IsDefined()) return;
  const YAML::Node list = m["goal_changes"];
  if (!list.IsSequence()) rd.fail(list, "mpc.goal_changes", "expected a list");
  for (size_t r = 0; r < list.size(); ++r) {
    const std::string key = "mpc.goal_changes[" + std::to_string(r) + "]";
    const YAML::Node n = list[r];
    rd.section(n, key, schema_section("mpc.goal_changes[]"));
    MpcGoalChangeSettings c;
    c.step = rd.integer(rd.require(n, "step", key), key + ".step");
    if (c.step < 0 || c.step >= ms.steps)
      rd.fail(n["step"], key + ".step", "must be in 0.." + std::to_string(ms.steps - 1) + " (mpc.steps)");
    const std::string nm = rd.string(rd.require(n, "agent", key), key + ".agent");
    auto f = index.find(nm);
    if (f == index.end()) rd.fail(n["agent"], key + ".agent", "no agent named '" + nm + "'");
    c.agent = f->second;
    const int dim = g.agents[static_cast<size_t>(c.agent)].dynamics->state_dim();
    c.goal = rd.vector(rd.require(n, "goal", key), key + ".goal");
    if (c.goal.size() != dim)
      rd.fail(n["goal"], key + ".goal", "expected " + std::to_string(dim) + " entries (the agent's state)");
    ms.goal_changes.push_back(c);
  }
}

// The mpc: section (gameplan mpc's receding-horizon run), into sc.mpc.
void read_mpc_section(const Reader& rd, const YAML::Node& m, const Game& g, const std::map<std::string, int>& index,
                      const std::string& source, MpcSettings& ms) {
  const int N = g.num_agents();
  const SchemaSection& sec = schema_section("mpc");
  rd.section(m, "mpc", sec);
  if (m["steps"].IsDefined()) ms.steps = static_cast<int>(rd.bounded(m["steps"], "mpc.steps", sec.key("steps")));
  if (m["backend"].IsDefined()) ms.backend = rd.choice(m["backend"], "mpc.backend", sec.key("backend"));
  auto non_negative = [&](const char* name, double& out) {
    if (m[name].IsDefined()) out = rd.bounded(m[name], std::string("mpc.") + name, sec.key(name));
  };
  non_negative("time_budget_ms", ms.time_budget_ms);
  non_negative("ipopt_time_budget_ms", ms.ipopt_time_budget_ms);
  non_negative("goal_tolerance", ms.goal_tolerance);
  non_negative("clearance_margin", ms.clearance_margin);
  ms.reference_speed.assign(static_cast<size_t>(N), 0.0);
  if (m["reference_speed"].IsDefined()) {
    const YAML::Node rs = m["reference_speed"];
    if (!rs.IsMap()) rd.fail(rs, "mpc.reference_speed", "expected a map from agent name to m/s");
    for (auto it = rs.begin(); it != rs.end(); ++it) {
      const std::string nm = it->first.as<std::string>();
      auto f = index.find(nm);
      if (f == index.end()) rd.fail(it->first, "mpc.reference_speed", "no agent named '" + nm + "'");
      const double v = rd.number(it->second, "mpc.reference_speed." + nm);
      if (!(v >= 0)) rd.fail(it->second, "mpc.reference_speed." + nm, "must be >= 0 (m/s)");
      ms.reference_speed[static_cast<size_t>(f->second)] = v;
    }
  }
  if (m["robot_radius"].IsDefined()) ms.robot_radius = rd.bounded(m["robot_radius"], "mpc.robot_radius", sec.key("robot_radius"));
  if (m["prediction"].IsDefined()) ms.prediction = rd.choice(m["prediction"], "mpc.prediction", sec.key("prediction"));
  if (m["prediction_radius"].IsDefined())
    ms.prediction_radius = rd.bounded(m["prediction_radius"], "mpc.prediction_radius", sec.key("prediction_radius"));
  if (m["model"].IsDefined()) ms.model = resolved(rd.string(m["model"], "mpc.model"), source);
  if (m["people_share"].IsDefined()) {
    ms.people_share = rd.bounded(m["people_share"], "mpc.people_share", sec.key("people_share"));
    if (ms.prediction != "game")
      rd.fail(m["people_share"], "mpc.people_share", "applies to the people of the planner's game (prediction: game)");
  }
  if (m["people"].IsDefined() && m["people"].IsMap()) {
    read_mpc_replay(rd, m["people"], source, ms);
    if (ms.prediction == "social_force")
      rd.fail(m["prediction"], "mpc.prediction", "social_force moves the file's own people; with a replay: "
                                                 "constant_velocity, game or recorded");
  } else {
    read_mpc_people(rd, m, g, index, ms);
    if (!ms.prediction.empty() && ms.prediction != "social_force")
      rd.fail(m["prediction"], "mpc.prediction", "the file's own people are agents of the game, moved by social forces "
                                                 "(social_force); " + ms.prediction + " predicts replayed people "
                                                 "(mpc.people: {replay: ...})");
  }
  if (!ms.model.empty() && ms.prediction != "game") rd.fail(m["model"], "mpc.model", "applies to prediction: game");
  read_mpc_goal_changes(rd, m, g, index, ms);
}

/// name, description, horizon and dt; returns the default integrator of the continuous-time
/// models (unicycle, car), which a model may override.
Integrator read_header(const Reader& rd, const YAML::Node& root, const std::string& source, Scenario& sc) {
  const SchemaSection& sec = schema_section("");
  Game& g = sc.game;
  g.name = root["name"].IsDefined() ? rd.name(root["name"], "name") : source;
  if (root["description"].IsDefined()) sc.description = rd.string(root["description"], "description");
  g.horizon = static_cast<int>(rd.bounded(root["horizon"], "horizon", sec.key("horizon")));
  g.dt = rd.bounded(root["dt"], "dt", sec.key("dt"));
  return root["integrator"].IsDefined() ? read_integrator(rd, root["integrator"], "integrator") : Integrator::Euler;
}

void read_lanes(const Reader& rd, const YAML::Node& lanes, const std::string& ck, Agent& ag) {
  if (!lanes.IsSequence()) rd.fail(lanes, ck + ".lanes", "expected a list of {points, weight}");
  if (ag.dynamics->position_indices().size() < 2)
    rd.fail(lanes, ck + ".lanes", "a lane needs an agent with a planar position");
  for (size_t l = 0; l < lanes.size(); ++l) {
    const std::string lk = ck + ".lanes[" + std::to_string(l) + "]";
    const SchemaSection& sec = schema_section("agents[].cost.lanes[]");
    rd.section(lanes[l], lk, sec);
    Lane lane;
    lane.points = rd.matrix(rd.require(lanes[l], "points", lk), lk + ".points", -1, 2).transpose();
    if (lane.points.cols() < 2) rd.fail(lanes[l]["points"], lk + ".points", "needs at least two points");
    for (int p = 0; p + 1 < lane.points.cols(); ++p)
      if ((lane.points.col(p + 1) - lane.points.col(p)).norm() == 0.0)
        rd.fail(lanes[l]["points"], lk + ".points",
                "points " + std::to_string(p) + " and " + std::to_string(p + 1) + " coincide");
    lane.weight = rd.bounded(lanes[l]["weight"], lk + ".weight", sec.key("weight"));
    ag.cost.lanes.push_back(lane);
  }
}

/// The agent's own cost (its joint-state terms wait for every agent: read_joint_costs).
void read_cost(const Reader& rd, const YAML::Node& c, const std::string& ck, int horizon, Agent& ag) {
  const int nx = ag.dynamics->state_dim(), nu = ag.dynamics->control_dim();
  rd.section(c, ck, schema_section("agents[].cost"));
  if (c["Q"].IsDefined()) {
    ag.cost.Q = rd.matrix(c["Q"], ck + ".Q", nx, nx, true);
    rd.check_weight(c["Q"], ck + ".Q", ag.cost.Q, false);
  }
  ag.cost.R = rd.matrix(rd.require(c, "R", ck), ck + ".R", nu, nu, true);
  rd.check_weight(c["R"], ck + ".R", ag.cost.R, true);
  if (c["Q_terminal"].IsDefined()) {
    ag.cost.Q_terminal = rd.matrix(c["Q_terminal"], ck + ".Q_terminal", nx, nx, true);
    rd.check_weight(c["Q_terminal"], ck + ".Q_terminal", ag.cost.Q_terminal, false);
  }
  if (c["goal"].IsDefined() && c["reference"].IsDefined())
    rd.fail(c["reference"], ck + ".reference", "give either goal or reference");
  if (c["goal"].IsDefined()) {
    ag.cost.reference = rd.vector(c["goal"], ck + ".goal", nx);
  } else if (c["reference"].IsDefined()) {
    ag.cost.reference = read_reference(rd, c["reference"], ck + ".reference", nx, horizon);
  } else if (ag.cost.Q.size() || ag.cost.Q_terminal.size()) {
    // An implicit origin is a silent guess; say where the agent is meant to go.
    rd.fail(c, ck + ".goal", "is required with Q or Q_terminal (write goal: [0, ...] for the origin)");
  }
  if (c["lanes"].IsDefined()) read_lanes(rd, c["lanes"], ck, ag);
}

/// Joint-state (LQ) costs need the joint dimension, known once all agents are read.
void read_joint_costs(const Reader& rd, const std::vector<YAML::Node>& cost_nodes, Game& g) {
  const int N = g.num_agents(), nx = g.joint_state_dim();
  for (int a = 0; a < N; ++a) {
    const YAML::Node c = cost_nodes[static_cast<size_t>(a)];
    const std::string ck = "agents[" + std::to_string(a) + "].cost";
    if (c["joint_Q"].IsDefined()) {
      JointStateCost jc;
      jc.agent = a;
      jc.Q = rd.matrix(c["joint_Q"], ck + ".joint_Q", nx, nx, true);
      jc.Q_terminal = c["joint_Q_terminal"].IsDefined()
                          ? rd.matrix(c["joint_Q_terminal"], ck + ".joint_Q_terminal", nx, nx, true)
                          : jc.Q;
      // Symmetric, and positive semidefinite on the agent's own state: with the others held
      // fixed that block is what makes its own problem bounded below (the cross blocks enter
      // linearly, the others' block is a constant).
      const int off = g.state_offsets()[static_cast<size_t>(a)];
      const int own = g.agents[static_cast<size_t>(a)].dynamics->state_dim();
      rd.check_weight(c["joint_Q"], ck + ".joint_Q", jc.Q, false, {off, own});
      if (c["joint_Q_terminal"].IsDefined())
        rd.check_weight(c["joint_Q_terminal"], ck + ".joint_Q_terminal", jc.Q_terminal, false, {off, own});
      g.joint_costs.push_back(jc);
    } else if (c["joint_Q_terminal"].IsDefined()) {
      rd.fail(c["joint_Q_terminal"], ck + ".joint_Q_terminal", "needs joint_Q as well");
    }
  }
}

/// The agents, their names indexed.
void read_agents(const Reader& rd, const YAML::Node& root, Integrator integrator, Game& g,
                 std::map<std::string, int>& index) {
  const YAML::Node agents = rd.require(root, "agents", "");
  if (!agents.IsSequence() || agents.size() == 0) rd.fail(agents, "agents", "expected a non-empty list");
  std::vector<YAML::Node> cost_nodes;
  for (size_t a = 0; a < agents.size(); ++a) {
    const std::string key = "agents[" + std::to_string(a) + "]";
    const YAML::Node n = agents[a];
    rd.section(n, key, schema_section("agents[]"));
    Agent ag;
    ag.name = rd.name(rd.require(n, "name", key), key + ".name");
    if (index.count(ag.name)) rd.fail(n["name"], key + ".name", "duplicate agent name '" + ag.name + "'");
    index[ag.name] = static_cast<int>(a);
    ag.dynamics = read_dynamics(rd, rd.require(n, "dynamics", key), key + ".dynamics", g.dt, integrator);
    ag.initial_state = rd.vector(rd.require(n, "initial_state", key), key + ".initial_state", ag.dynamics->state_dim());
    const YAML::Node c = rd.require(n, "cost", key);
    read_cost(rd, c, key + ".cost", g.horizon, ag);
    cost_nodes.push_back(c);
    g.agents.push_back(std::move(ag));
  }
  read_joint_costs(rd, cost_nodes, g);
}

/// The per-step coefficient matrices of an interaction (among `who`, in that order): one set,
/// or a schedule of sets each applying from a step on.
std::vector<Mat> read_interaction_coefficients(const Reader& rd, const YAML::Node& n, const std::string& key,
                                               const Game& g, const std::map<std::string, int>& index,
                                               const std::vector<int>& who) {
  std::vector<Mat> per_step(static_cast<size_t>(g.horizon + 1));
  std::vector<std::string> names;
  for (const auto& ag : g.agents) names.push_back(ag.name);
  if (!n["schedule"].IsDefined()) {
    const Mat C = read_coefficients(rd, rd.require(n, "coefficients", key), key + ".coefficients", index, who, names,
                                    n["form"], key + ".form");
    for (auto& m : per_step) m = C;
    return per_step;
  }
  if (n["coefficients"].IsDefined())
    rd.fail(n["coefficients"], key + ".coefficients", "give either coefficients or schedule");
  if (n["form"].IsDefined())
    rd.fail(n["form"], key + ".form", "does not apply beside schedule (give form in each schedule entry)");
  const YAML::Node s = n["schedule"];
  if (!s.IsSequence() || s.size() == 0) rd.fail(s, key + ".schedule", "expected a non-empty list");
  int prev = -1;
  std::vector<std::pair<int, Mat>> entries;
  for (size_t e = 0; e < s.size(); ++e) {
    const std::string sk = key + ".schedule[" + std::to_string(e) + "]";
    rd.section(s[e], sk, schema_section("interactions[].schedule[]"));
    const int from = rd.integer(rd.require(s[e], "from_step", sk), sk + ".from_step");
    if (e == 0 && from != 0) rd.fail(s[e], sk + ".from_step", "the first entry must start at 0");
    if (from <= prev || from > g.horizon)
      rd.fail(s[e], sk + ".from_step", "steps must increase and stay within 0..horizon");
    prev = from;
    entries.emplace_back(from, read_coefficients(rd, rd.require(s[e], "coefficients", sk), sk + ".coefficients",
                                                 index, who, names, s[e]["form"], sk + ".form"));
  }
  for (size_t e = 0; e < entries.size(); ++e) {
    const int end = e + 1 < entries.size() ? entries[e + 1].first : g.horizon + 1;
    for (int k = entries[e].first; k < end; ++k) per_step[static_cast<size_t>(k)] = entries[e].second;
  }
  return per_step;
}

/// One interaction: a pair term for every pair of its agents with a non-zero coefficient.
void read_interaction(const Reader& rd, const YAML::Node& n, const std::string& key, Game& g,
                      const std::map<std::string, int>& index) {
  const int N = g.num_agents();
  const SchemaSection& sec = schema_section("interactions[]");
  rd.section(n, key, sec);
  (void)rd.choice(n["type"], key + ".type", sec.key("type"), "interaction");
  const double d_m = rd.bounded(n["d_m"], key + ".d_m", sec.key("d_m"));
  std::vector<int> who(static_cast<size_t>(N));
  for (int i = 0; i < N; ++i) who[static_cast<size_t>(i)] = i;
  if (n["agents"].IsDefined()) who = read_agent_list(rd, n["agents"], key + ".agents", index);
  if (who.size() < 2) rd.fail(n, key + ".agents", "an interaction needs at least two agents");
  const std::vector<Mat> per_step = read_interaction_coefficients(rd, n, key, g, index, who);
  for (size_t a = 0; a < who.size(); ++a)
    for (size_t b = a + 1; b < who.size(); ++b) {
      // per_step is indexed like `who`; the Interaction stores the pair with i < j.
      const bool swapped = who[a] > who[b];
      Interaction in;
      in.i = std::min(who[a], who[b]);
      in.j = std::max(who[a], who[b]);
      in.d_m = d_m;
      bool any = false;
      for (const Mat& C : per_step) {
        const double ab = C(static_cast<int>(a), static_cast<int>(b));
        const double ba = C(static_cast<int>(b), static_cast<int>(a));
        in.c_ij.push_back(swapped ? ba : ab);
        in.c_ji.push_back(swapped ? ab : ba);
        any = any || ab > 0 || ba > 0;
      }
      if (!any) continue;  // c = 0 both ways at every step: the pair does not interact
      g.interactions.push_back(std::move(in));
    }
}

using Kind = SharedConstraint::Kind;

void read_distance_constraint(const Reader& rd, const YAML::Node& n, const std::string& key, const std::string& type,
                              const std::vector<int>& who, Game& g) {
  const double d = rd.bounded(n["distance"], key + ".distance", schema_section("constraints[]").key("distance"));
  if (type == "distance_equality" && who.size() != 2)
    rd.fail(n, key + ".agents", "a distance equality (rod) joins exactly two agents");
  if (who.size() < 2) rd.fail(n, key + ".agents", "a distance constraint needs at least two agents");
  for (size_t a = 0; a < who.size(); ++a)
    for (size_t b = a + 1; b < who.size(); ++b) {
      SharedConstraint c;
      c.kind = type == "min_distance" ? Kind::MinDistance : Kind::DistanceEquality;
      c.agents = {who[a], who[b]};
      c.distance = d;
      for (int ag : c.agents)
        if (g.agents[static_cast<size_t>(ag)].dynamics->position_indices().empty())
          rd.fail(n, key, "agent '" + g.agents[static_cast<size_t>(ag)].name + "' has no position");
      g.constraints.push_back(c);
    }
}

void read_bounds_constraint(const Reader& rd, const YAML::Node& n, const std::string& key, const std::string& type,
                            const std::vector<int>& who, Game& g) {
  for (int a : who) {
    const auto& d = *g.agents[static_cast<size_t>(a)].dynamics;
    const int dim = type == "control_bounds" ? d.control_dim() : d.state_dim();
    SharedConstraint c;
    c.kind = type == "control_bounds" ? Kind::ControlBounds : Kind::StateBounds;
    c.agents = {a};
    c.lower = Vec::Constant(dim, -INFINITY);
    c.upper = Vec::Constant(dim, INFINITY);
    auto read_bound = [&](const char* name, Vec& out) {
      if (!n[name].IsDefined()) return;
      const YAML::Node b = n[name];
      if (b.IsScalar()) {
        out.setConstant(rd.number(b, key + "." + name));
        return;
      }
      if (!b.IsSequence() || static_cast<int>(b.size()) != dim)
        rd.fail(b, key + "." + name, "expected a number or " + std::to_string(dim) + " entries");
      for (int e = 0; e < dim; ++e) {
        const YAML::Node v = b[static_cast<size_t>(e)];
        if (v.IsNull() || (v.IsScalar() && v.Scalar() == "none")) continue;  // unbounded
        out(e) = rd.number(v, key + "." + name + "[" + std::to_string(e) + "]");
      }
    };
    read_bound("lower", c.lower);
    read_bound("upper", c.upper);
    if (!n["lower"].IsDefined() && !n["upper"].IsDefined()) rd.fail(n, key, "bounds need lower, upper or both");
    if (!c.lower.array().isFinite().any() && !c.upper.array().isFinite().any())
      rd.fail(n, key, "every bound is none: the constraint bounds nothing (remove it)");
    for (int e = 0; e < dim; ++e)
      if (c.lower(e) > c.upper(e)) rd.fail(n, key, "lower bound above upper bound at entry " + std::to_string(e));
    g.constraints.push_back(c);
  }
}

void read_speed_limit(const Reader& rd, const YAML::Node& n, const std::string& key, const std::vector<int>& who,
                      Game& g) {
  const double vmax = rd.bounded(n["max"], key + ".max", schema_section("constraints[]").key("max"));
  if (n["controls"].IsDefined() == n["states"].IsDefined())
    rd.fail(n, key, "give the entries of the speed as either controls: [...] or states: [...]");
  const bool on_u = n["controls"].IsDefined();
  const std::string which = on_u ? "controls" : "states";
  const Vec e = rd.vector(n[which], key + "." + which);
  for (int a : who) {
    const auto& d = *g.agents[static_cast<size_t>(a)].dynamics;
    const int dim = on_u ? d.control_dim() : d.state_dim();
    SharedConstraint c;
    c.kind = Kind::SpeedLimit;
    c.agents = {a};
    c.distance = vmax;
    c.on_controls = on_u;
    for (int r = 0; r < e.size(); ++r) {
      if (e(r) < 0 || e(r) >= dim || e(r) != std::floor(e(r)))
        rd.fail(n[which], key + "." + which,
                "entries must be " + which + " indices 0.." + std::to_string(dim - 1) + " of agent '" +
                    g.agents[static_cast<size_t>(a)].name + "'");
      c.entries.push_back(static_cast<int>(e(r)));
    }
    if (c.entries.empty()) rd.fail(n[which], key + "." + which, "needs at least one entry");
    g.constraints.push_back(c);
  }
}

/// agents: the ones kept out; around: the agents that are cylinders (people).
void read_cylinder_clearance(const Reader& rd, const YAML::Node& n, const std::string& key,
                             const std::vector<int>& who, const std::map<std::string, int>& index, Game& g) {
  const std::vector<int> around = read_agent_list(rd, rd.require(n, "around", key), key + ".around", index);
  const SchemaSection& sec = schema_section("constraints[]");
  const double r = rd.bounded(n["radius"], key + ".radius", sec.key("radius"));
  const double h = rd.bounded(n["height"], key + ".height", sec.key("height"));
  for (int a : who)
    for (int b : around) {
      if (a == b) rd.fail(n, key, "agent '" + g.agents[static_cast<size_t>(a)].name + "' is in both agents and around");
      for (int ag : {a, b})
        if (g.agents[static_cast<size_t>(ag)].dynamics->position_indices().size() != 3)
          rd.fail(n, key, "agent '" + g.agents[static_cast<size_t>(ag)].name +
                              "' needs a 3-D position (x, y, z) for a cylinder clearance");
      SharedConstraint c;
      c.kind = Kind::CylinderClearance;
      c.agents = {a, b};
      c.distance = r;
      c.height = h;
      g.constraints.push_back(c);
    }
}

void read_constraint(const Reader& rd, const YAML::Node& n, const std::string& key, Game& g,
                     const std::map<std::string, int>& index) {
  const int N = g.num_agents();
  const SchemaSection& sec = schema_section("constraints[]");
  rd.check_unique_keys(n, key);
  const std::string type = rd.choice(rd.require(n, "type", key), key + ".type", sec.key("type"), "constraint");
  rd.section(n, key, sec, type);  // keys that do not apply to the type are errors, not ignored
  std::vector<int> who(static_cast<size_t>(N));
  for (int i = 0; i < N; ++i) who[static_cast<size_t>(i)] = i;
  if (n["agents"].IsDefined()) who = read_agent_list(rd, n["agents"], key + ".agents", index);
  if (type == "min_distance" || type == "distance_equality")
    read_distance_constraint(rd, n, key, type, who, g);
  else if (type == "control_bounds" || type == "state_bounds")
    read_bounds_constraint(rd, n, key, type, who, g);
  else if (type == "speed_limit")
    read_speed_limit(rd, n, key, who, g);
  else if (type == "cylinder_clearance")
    read_cylinder_clearance(rd, n, key, who, index, g);
  else
    rd.fail(n["type"], key + ".type", "constraint '" + type + "' is in the schema but not read (a parser bug)");
}

/// A list section (interactions, constraints): each entry by `read`, its key with its index.
template <class Read>
void read_list(const Reader& rd, const YAML::Node& root, const char* name, Read read) {
  if (!root[name].IsDefined()) return;
  const YAML::Node list = root[name];
  if (!list.IsSequence()) rd.fail(list, name, "expected a list");
  for (size_t r = 0; r < list.size(); ++r) read(list[r], std::string(name) + "[" + std::to_string(r) + "]");
}

/// The solve: section, into sc.solve.
void read_solve_section(const Reader& rd, const YAML::Node& s, SolveSettings& out) {
  const SchemaSection& sec = schema_section("solve");
  rd.section(s, "solve", sec);
  // Every key is a choice or a number in its range: read as the schema says.
  const auto choice = [&](const char* name, std::string& to) {
    if (s[name].IsDefined()) to = rd.choice(s[name], std::string("solve.") + name, sec.key(name));
  };
  const auto number = [&](const char* name, auto& to) {
    if (s[name].IsDefined())
      to = static_cast<std::decay_t<decltype(to)>>(rd.bounded(s[name], std::string("solve.") + name, sec.key(name)));
  };
  choice("linear_solver", out.linear_solver);
  choice("initial_guess", out.initial_guess);
  choice("backend", out.backend);
  choice("solver", out.solver);
  std::string second_order = out.second_order_dynamics ? "true" : "false";
  choice("second_order_dynamics", second_order);
  out.second_order_dynamics = second_order == "true";
  number("max_iterations", out.max_iterations);
  number("constraint_tolerance", out.constraint_tolerance);
  number("seed", out.seed);
  number("perturbation", out.perturbation);
}

Scenario parse_checked(const std::string& text, const std::string& source) {
  Reader rd(source);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ScenarioError(source + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  if (!root.IsMap()) throw ScenarioError(source + ": expected a mapping at the top level");
  rd.section(root, "", schema_section(""));
  Scenario sc;
  sc.source = source;
  Game& g = sc.game;
  const Integrator integrator = read_header(rd, root, source, sc);
  std::map<std::string, int> index;
  read_agents(rd, root, integrator, g, index);
  read_list(rd, root, "interactions",
            [&](const YAML::Node& n, const std::string& key) { read_interaction(rd, n, key, g, index); });
  read_list(rd, root, "constraints",
            [&](const YAML::Node& n, const std::string& key) { read_constraint(rd, n, key, g, index); });
  if (root["solve"].IsDefined()) read_solve_section(rd, root["solve"], sc.solve);
  if (root["mpc"].IsDefined()) read_mpc_section(rd, root["mpc"], g, index, source, sc.mpc);
  if (root["fit"].IsDefined()) read_fit_section(rd, root["fit"], sc.fit);

  try {
    g.validate();
  } catch (const std::invalid_argument& e) {
    throw ScenarioError(source + ": " + e.what());
  }
  const std::string bad_start = initial_state_violations(g);
  if (!bad_start.empty()) throw ScenarioError(source + ": infeasible start: " + bad_start);
  return sc;
}
}  // namespace

Scenario load_scenario(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ScenarioError(path + ": cannot open the scenario file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_scenario(ss.str(), path);
}

}  // namespace gameplan
