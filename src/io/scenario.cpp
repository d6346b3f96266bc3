#include "gameplan/io/scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "gameplan/model/dynamics.hpp"

namespace gameplan {

namespace {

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

  void check_keys(const YAML::Node& map, const std::string& key,
                  const std::set<std::string>& allowed) const {
    if (!map.IsMap()) fail(map, key, "expected a mapping (key: value pairs)");
    for (const auto& kv : map) {
      if (!kv.first.IsScalar()) fail(kv.first, key.empty() ? "(top level)" : key, "keys must be plain names");
      const std::string k = kv.first.as<std::string>();
      if (!allowed.count(k)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(kv.first, key.empty() ? k : key + "." + k, "unknown key (allowed: " + list + ")");
      }
    }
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

DynamicsPtr read_dynamics(const Reader& rd, const YAML::Node& n, const std::string& key, double dt) {
  rd.check_keys(n, key, {"type", "A", "B", "position", "dimension", "position_dims"});
  const std::string type = rd.string(rd.require(n, "type", key), key + ".type");
  auto forbid = [&](std::initializer_list<const char*> keys) {
    for (const char* k : keys)
      if (n[k].IsDefined()) rd.fail(n[k], key + "." + k, "does not apply to " + type + " dynamics");
  };
  try {
    if (type == "linear") {
      forbid({"dimension", "position_dims"});
      const Mat A = rd.matrix(rd.require(n, "A", key), key + ".A", -1, -1);
      if (A.rows() != A.cols()) rd.fail(n["A"], key + ".A", "must be square");
      const Mat B = rd.matrix(rd.require(n, "B", key), key + ".B", static_cast<int>(A.rows()), -1);
      std::vector<int> pos;
      if (n["position"].IsDefined()) {
        const Vec p = rd.vector(n["position"], key + ".position");
        for (int r = 0; r < p.size(); ++r) {
          if (p(r) < 0 || p(r) >= A.rows() || p(r) != std::floor(p(r)))
            rd.fail(n["position"], key + ".position", "entries must be state indices (0-based)");
          pos.push_back(static_cast<int>(p(r)));
        }
      }
      return std::make_shared<LinearDynamics>(A, B, pos);
    }
    if (type == "unicycle") {
      forbid({"A", "B", "position", "dimension", "position_dims"});
      return std::make_shared<UnicycleDynamics>(dt);
    }
    if (type == "single_integrator") {
      forbid({"A", "B", "position"});
      const int dim = rd.integer(rd.require(n, "dimension", key), key + ".dimension");
      if (dim < 1) rd.fail(n["dimension"], key + ".dimension", "must be >= 1");
      const int pd = n["position_dims"].IsDefined()
                         ? rd.integer(n["position_dims"], key + ".position_dims")
                         : std::min(dim, 3);
      if (pd < 0 || pd > dim) rd.fail(n["position_dims"], key + ".position_dims", "must be in [0, dimension]");
      return std::make_shared<SingleIntegratorDynamics>(dim, dt, pd);
    }
  } catch (const std::invalid_argument& e) {
    rd.fail(n, key, e.what());
  }
  rd.fail(n["type"], key + ".type",
          "unknown dynamics '" + type + "' (expected linear, unicycle or single_integrator)");
}

std::vector<int> read_agent_list(const Reader& rd, const YAML::Node& n, const std::string& key,
                                 const std::map<std::string, int>& index) {
  if (!n.IsSequence()) rd.fail(n, key, "expected a list of agent names");
  std::vector<int> out;
  for (size_t r = 0; r < n.size(); ++r) {
    const std::string nm = rd.string(n[r], key);
    auto it = index.find(nm);
    if (it == index.end()) rd.fail(n[r], key, "no agent named '" + nm + "'");
    out.push_back(it->second);
  }
  return out;
}

// c^ij as an N x N matrix from either a matrix or per-agent values with a named form.
Mat read_coefficients(const Reader& rd, const YAML::Node& n, const std::string& key,
                      const std::map<std::string, int>& index, const YAML::Node& form_node,
                      const std::string& form_key) {
  const int N = static_cast<int>(index.size());
  if (n.IsSequence()) {
    if (form_node.IsDefined()) rd.fail(form_node, form_key, "only applies to per-agent coefficients");
    Mat C = rd.matrix(n, key, N, N);
    for (int i = 0; i < N; ++i) C(i, i) = 0.0;
    return C;
  }
  if (!n.IsMap()) rd.fail(n, key, "expected an NxN matrix or a mapping agent: value");
  if (!form_node.IsDefined())
    rd.fail(n, form_key, "per-agent coefficients need form: treats_others_alike (c^ij = c^i, "
                         "Lemma 4) or treated_alike (c^ij = c^j, Lemma 5)");
  const std::string form = rd.string(form_node, form_key);
  if (form != "treats_others_alike" && form != "treated_alike")
    rd.fail(form_node, form_key, "expected treats_others_alike or treated_alike");
  Vec c = Vec::Constant(N, std::nan(""));
  for (const auto& kv : n) {
    const std::string nm = kv.first.as<std::string>();
    auto it = index.find(nm);
    if (it == index.end()) rd.fail(kv.first, key, "no agent named '" + nm + "'");
    c(it->second) = rd.number(kv.second, key + "." + nm);
  }
  for (const auto& [nm, i] : index)
    if (std::isnan(c(i))) rd.fail(n, key, "no coefficient for agent '" + nm + "'");
  Mat C(N, N);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) C(i, j) = i == j ? 0.0 : (form == "treats_others_alike" ? c(i) : c(j));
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
Scenario parse_checked(const std::string& text, const std::string& source) {
  Reader rd(source);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ScenarioError(source + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  if (!root.IsMap()) throw ScenarioError(source + ": expected a mapping at the top level");
  rd.check_keys(root, "", {"name", "description", "horizon", "dt", "agents", "interactions",
                           "constraints", "solve"});
  Scenario sc;
  sc.source = source;
  Game& g = sc.game;
  g.name = root["name"].IsDefined() ? rd.string(root["name"], "name") : source;
  if (root["description"].IsDefined()) sc.description = rd.string(root["description"], "description");
  g.horizon = rd.integer(rd.require(root, "horizon", ""), "horizon");
  if (g.horizon < 1) rd.fail(root["horizon"], "horizon", "must be >= 1 (number of steps)");
  g.dt = rd.number(rd.require(root, "dt", ""), "dt");
  if (!(g.dt > 0)) rd.fail(root["dt"], "dt", "must be > 0 (seconds per step)");

  const YAML::Node agents = rd.require(root, "agents", "");
  if (!agents.IsSequence() || agents.size() == 0) rd.fail(agents, "agents", "expected a non-empty list");
  std::map<std::string, int> index;
  std::vector<YAML::Node> cost_nodes;
  for (size_t a = 0; a < agents.size(); ++a) {
    const std::string key = "agents[" + std::to_string(a) + "]";
    const YAML::Node n = agents[a];
    rd.check_keys(n, key, {"name", "dynamics", "initial_state", "cost"});
    Agent ag;
    ag.name = rd.string(rd.require(n, "name", key), key + ".name");
    if (index.count(ag.name)) rd.fail(n["name"], key + ".name", "duplicate agent name '" + ag.name + "'");
    index[ag.name] = static_cast<int>(a);
    ag.dynamics = read_dynamics(rd, rd.require(n, "dynamics", key), key + ".dynamics", g.dt);
    const int nx = ag.dynamics->state_dim(), nu = ag.dynamics->control_dim();
    ag.initial_state = rd.vector(rd.require(n, "initial_state", key), key + ".initial_state", nx);
    const YAML::Node c = rd.require(n, "cost", key);
    const std::string ck = key + ".cost";
    rd.check_keys(c, ck, {"Q", "R", "Q_terminal", "goal", "joint_Q", "joint_Q_terminal"});
    if (c["Q"].IsDefined()) ag.cost.Q = rd.matrix(c["Q"], ck + ".Q", nx, nx, true);
    ag.cost.R = rd.matrix(rd.require(c, "R", ck), ck + ".R", nu, nu, true);
    if (c["Q_terminal"].IsDefined())
      ag.cost.Q_terminal = rd.matrix(c["Q_terminal"], ck + ".Q_terminal", nx, nx, true);
    if (c["goal"].IsDefined()) ag.cost.reference = rd.vector(c["goal"], ck + ".goal", nx);
    cost_nodes.push_back(c);
    g.agents.push_back(std::move(ag));
  }
  const int N = g.num_agents(), nx = g.joint_state_dim();
  // Joint-state (LQ) costs need the joint dimension, known once all agents are read.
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
      if ((jc.Q - jc.Q.transpose()).cwiseAbs().maxCoeff() > 1e-12)
        rd.fail(c["joint_Q"], ck + ".joint_Q", "must be symmetric");
      g.joint_costs.push_back(jc);
    } else if (c["joint_Q_terminal"].IsDefined()) {
      rd.fail(c["joint_Q_terminal"], ck + ".joint_Q_terminal", "needs joint_Q as well");
    }
  }

  if (root["interactions"].IsDefined()) {
    const YAML::Node list = root["interactions"];
    if (!list.IsSequence()) rd.fail(list, "interactions", "expected a list");
    for (size_t r = 0; r < list.size(); ++r) {
      const std::string key = "interactions[" + std::to_string(r) + "]";
      const YAML::Node n = list[r];
      rd.check_keys(n, key, {"type", "d_m", "agents", "coefficients", "form", "schedule"});
      const std::string type = rd.string(rd.require(n, "type", key), key + ".type");
      if (type != "proximity") rd.fail(n["type"], key + ".type", "unknown interaction (expected proximity)");
      const double d_m = rd.number(rd.require(n, "d_m", key), key + ".d_m");
      if (!(d_m > 0)) rd.fail(n["d_m"], key + ".d_m", "must be > 0 (metres)");
      std::vector<int> who(static_cast<size_t>(N));
      for (int i = 0; i < N; ++i) who[static_cast<size_t>(i)] = i;
      if (n["agents"].IsDefined()) who = read_agent_list(rd, n["agents"], key + ".agents", index);
      if (who.size() < 2) rd.fail(n, key + ".agents", "an interaction needs at least two agents");
      // Coefficients: one set, or a schedule of sets each applying from a step on.
      std::vector<Mat> per_step(static_cast<size_t>(g.horizon + 1));
      if (n["schedule"].IsDefined()) {
        if (n["coefficients"].IsDefined())
          rd.fail(n["coefficients"], key + ".coefficients", "give either coefficients or schedule");
        const YAML::Node s = n["schedule"];
        if (!s.IsSequence() || s.size() == 0) rd.fail(s, key + ".schedule", "expected a non-empty list");
        int prev = -1;
        std::vector<std::pair<int, Mat>> entries;
        for (size_t e = 0; e < s.size(); ++e) {
          const std::string sk = key + ".schedule[" + std::to_string(e) + "]";
          rd.check_keys(s[e], sk, {"from_step", "coefficients", "form"});
          const int from = rd.integer(rd.require(s[e], "from_step", sk), sk + ".from_step");
          if (e == 0 && from != 0) rd.fail(s[e], sk + ".from_step", "the first entry must start at 0");
          if (from <= prev || from > g.horizon)
            rd.fail(s[e], sk + ".from_step", "steps must increase and stay within 0..horizon");
          prev = from;
          entries.emplace_back(from, read_coefficients(rd, rd.require(s[e], "coefficients", sk),
                                                       sk + ".coefficients", index, s[e]["form"],
                                                       sk + ".form"));
        }
        for (size_t e = 0; e < entries.size(); ++e) {
          const int end = e + 1 < entries.size() ? entries[e + 1].first : g.horizon + 1;
          for (int k = entries[e].first; k < end; ++k) per_step[static_cast<size_t>(k)] = entries[e].second;
        }
      } else {
        const Mat C = read_coefficients(rd, rd.require(n, "coefficients", key), key + ".coefficients",
                                        index, n["form"], key + ".form");
        for (auto& m : per_step) m = C;
      }
      for (size_t a = 0; a < who.size(); ++a)
        for (size_t b = a + 1; b < who.size(); ++b) {
          Interaction in;
          in.i = std::min(who[a], who[b]);
          in.j = std::max(who[a], who[b]);
          in.d_m = d_m;
          for (const Mat& C : per_step) {
            for (const auto& [x, y] : {std::pair{in.i, in.j}, std::pair{in.j, in.i}})
              if (!(C(x, y) > 0))
                rd.fail(n, key + ".coefficients",
                        "c[" + g.agents[static_cast<size_t>(x)].name + "][" +
                            g.agents[static_cast<size_t>(y)].name + "] = " + std::to_string(C(x, y)) +
                            " must be > 0 for interacting agents");
            in.c_ij.push_back(C(in.i, in.j));
            in.c_ji.push_back(C(in.j, in.i));
          }
          g.interactions.push_back(std::move(in));
        }
    }
  }

  if (root["constraints"].IsDefined()) {
    const YAML::Node list = root["constraints"];
    if (!list.IsSequence()) rd.fail(list, "constraints", "expected a list");
    using K = SharedConstraint::Kind;
    for (size_t r = 0; r < list.size(); ++r) {
      const std::string key = "constraints[" + std::to_string(r) + "]";
      const YAML::Node n = list[r];
      rd.check_keys(n, key, {"type", "agents", "distance", "lower", "upper"});
      const std::string type = rd.string(rd.require(n, "type", key), key + ".type");
      std::vector<int> who(static_cast<size_t>(N));
      for (int i = 0; i < N; ++i) who[static_cast<size_t>(i)] = i;
      if (n["agents"].IsDefined()) who = read_agent_list(rd, n["agents"], key + ".agents", index);
      if (type == "min_distance" || type == "distance_equality") {
        const double d = rd.number(rd.require(n, "distance", key), key + ".distance");
        if (!(d > 0)) rd.fail(n["distance"], key + ".distance", "must be > 0");
        if (type == "distance_equality" && who.size() != 2)
          rd.fail(n, key + ".agents", "a distance equality (rod) joins exactly two agents");
        if (who.size() < 2) rd.fail(n, key + ".agents", "a distance constraint needs at least two agents");
        for (size_t a = 0; a < who.size(); ++a)
          for (size_t b = a + 1; b < who.size(); ++b) {
            SharedConstraint c;
            c.kind = type == "min_distance" ? K::MinDistance : K::DistanceEquality;
            c.agents = {who[a], who[b]};
            c.distance = d;
            for (int ag : c.agents)
              if (g.agents[static_cast<size_t>(ag)].dynamics->position_indices().empty())
                rd.fail(n, key, "agent '" + g.agents[static_cast<size_t>(ag)].name + "' has no position");
            g.constraints.push_back(c);
          }
      } else if (type == "control_bounds" || type == "state_bounds") {
        for (int a : who) {
          const auto& d = *g.agents[static_cast<size_t>(a)].dynamics;
          const int dim = type == "control_bounds" ? d.control_dim() : d.state_dim();
          SharedConstraint c;
          c.kind = type == "control_bounds" ? K::ControlBounds : K::StateBounds;
          c.agents = {a};
          c.lower = Vec::Constant(dim, -INFINITY);
          c.upper = Vec::Constant(dim, INFINITY);
          auto read_bound = [&](const char* name, Vec& out) {
            if (!n[name].IsDefined()) return;
            const YAML::Node b = n[name];
            if (b.IsScalar()) { out.setConstant(rd.number(b, key + "." + name)); return; }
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
          if (!n["lower"].IsDefined() && !n["upper"].IsDefined())
            rd.fail(n, key, "bounds need lower, upper or both");
          for (int e = 0; e < dim; ++e)
            if (c.lower(e) > c.upper(e)) rd.fail(n, key, "lower bound above upper bound at entry " + std::to_string(e));
          g.constraints.push_back(c);
        }
      } else {
        rd.fail(n["type"], key + ".type",
                "unknown constraint '" + type +
                    "' (expected min_distance, distance_equality, control_bounds or state_bounds)");
      }
    }
  }

  if (root["solve"].IsDefined()) {
    const YAML::Node s = root["solve"];
    rd.check_keys(s, "solve", {"max_iterations", "constraint_tolerance", "seed", "perturbation"});
    if (s["max_iterations"].IsDefined()) {
      sc.solve.max_iterations = rd.integer(s["max_iterations"], "solve.max_iterations");
      if (sc.solve.max_iterations < 1) rd.fail(s["max_iterations"], "solve.max_iterations", "must be >= 1");
    }
    if (s["constraint_tolerance"].IsDefined()) {
      sc.solve.constraint_tolerance = rd.number(s["constraint_tolerance"], "solve.constraint_tolerance");
      if (!(sc.solve.constraint_tolerance > 0))
        rd.fail(s["constraint_tolerance"], "solve.constraint_tolerance", "must be > 0");
    }
    if (s["seed"].IsDefined()) sc.solve.seed = static_cast<unsigned>(rd.integer(s["seed"], "solve.seed"));
    if (s["perturbation"].IsDefined()) {
      sc.solve.perturbation = rd.number(s["perturbation"], "solve.perturbation");
      if (sc.solve.perturbation < 0) rd.fail(s["perturbation"], "solve.perturbation", "must be >= 0");
    }
  }

  try {
    g.validate();
  } catch (const std::invalid_argument& e) {
    throw ScenarioError(source + ": " + e.what());
  }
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
