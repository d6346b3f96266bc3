#include "gameplan/game/game.hpp"
#include "gameplan/game/parameterized.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "game_terms.hpp"

namespace gameplan {

namespace {

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

void check_symmetric(const Mat& M, const std::string& what) {
  if (!M.allFinite()) fail(what + " has non-finite entries");
  if ((M - M.transpose()).cwiseAbs().maxCoeff() > 1e-9 * M.cwiseAbs().maxCoeff())
    fail(what + " must be symmetric");
}

double min_eigenvalue(const Mat& M) {
  Eigen::SelfAdjointEigenSolver<Mat> es(M, Eigen::EigenvaluesOnly);
  return es.eigenvalues().minCoeff();
}

}  // namespace

std::string SharedConstraint::describe(const std::vector<Agent>& a) const {
  auto nm = [&](int i) { return a.at(static_cast<size_t>(i)).name; };
  switch (kind) {
    case Kind::MinDistance:
      return "min_distance(" + nm(agents[0]) + ", " + nm(agents[1]) + ")";
    case Kind::DistanceEquality:
      return "distance_equality(" + nm(agents[0]) + ", " + nm(agents[1]) + ")";
    case Kind::ControlBounds: return "control_bounds(" + nm(agents[0]) + ")";
    case Kind::StateBounds: return "state_bounds(" + nm(agents[0]) + ")";
    case Kind::SpeedLimit: return "speed_limit(" + nm(agents[0]) + ")";
    case Kind::CylinderClearance:
      return "cylinder_clearance(" + nm(agents[0]) + ", " + nm(agents[1]) + ")";
  }
  return "constraint";
}

int Game::joint_state_dim() const {
  int n = 0;
  for (const auto& a : agents) n += a.dynamics->state_dim();
  return n;
}

int Game::joint_control_dim() const {
  int m = 0;
  for (const auto& a : agents) m += a.dynamics->control_dim();
  return m;
}

std::vector<int> Game::state_offsets() const {
  std::vector<int> off;
  int n = 0;
  for (const auto& a : agents) {
    off.push_back(n);
    n += a.dynamics->state_dim();
  }
  return off;
}

std::vector<int> Game::control_offsets() const {
  std::vector<int> off;
  int m = 0;
  for (const auto& a : agents) {
    off.push_back(m);
    m += a.dynamics->control_dim();
  }
  return off;
}

Vec Game::step_agents(const Vec& x, const Vec& u) const {
  Vec next(x.size());
  const std::vector<int> xo = state_offsets(), uo = control_offsets();
  for (size_t i = 0; i < agents.size(); ++i) {
    const Dynamics& d = *agents[i].dynamics;
    d.step(x.segment(xo[i], d.state_dim()), u.segment(uo[i], d.control_dim()), next.segment(xo[i], d.state_dim()));
  }
  return next;
}

Vec Game::joint_initial_state() const {
  Vec x0(joint_state_dim());
  int n = 0;
  for (const auto& a : agents) {
    x0.segment(n, a.dynamics->state_dim()) = a.initial_state;
    n += a.dynamics->state_dim();
  }
  return x0;
}

void Game::validate() const {
  if (agents.empty()) fail("game: there are no agents");
  if (horizon < 1) fail("game: horizon must be >= 1 step");
  if (!(dt > 0) || !std::isfinite(dt)) fail("game: dt must be a positive number");
  const int N = num_agents();
  const int nx = joint_state_dim();
  for (const auto& a : agents) {
    const std::string who = "agent '" + a.name + "'";
    if (!a.dynamics) fail(who + ": no dynamics");
    const int n = a.dynamics->state_dim(), m = a.dynamics->control_dim();
    if (a.initial_state.size() != n)
      fail(who + ": initial_state needs " + std::to_string(n) + " entries");
    if (!a.initial_state.allFinite()) fail(who + ": initial_state has non-finite entries");
    const OwnCost& c = a.cost;
    auto check_square = [&](const Mat& M, int dim, const std::string& key) {
      if (M.size() == 0) return;
      if (M.rows() != dim || M.cols() != dim)
        fail(who + ": cost." + key + " must be " + std::to_string(dim) + "x" + std::to_string(dim));
      check_symmetric(M, who + ": cost." + key);
    };
    check_square(c.Q, n, "Q");
    check_square(c.Q_terminal, n, "Q_terminal");
    check_square(c.R, m, "R");
    if (c.R.size() == 0) fail(who + ": cost.R (control weight) is required");
    // Relative to the matrix's own size: a game with its costs times 1e12 is the same game.
    auto negative = [](const Mat& M) { return min_eigenvalue(M) < -1e-12 * M.cwiseAbs().maxCoeff(); };
    if (min_eigenvalue(c.R) <= 0) fail(who + ": cost.R must be positive definite");
    if (c.Q.size() && negative(c.Q)) fail(who + ": cost.Q must be positive semidefinite");
    if (c.Q_terminal.size() && negative(c.Q_terminal))
      fail(who + ": cost.Q_terminal must be positive semidefinite");
    for (const auto& lane : c.lanes) {
      if (a.dynamics->position_indices().size() < 2) fail(who + ": a lane needs a planar position");
      if (lane.points.rows() != 2 || lane.points.cols() < 2 || !lane.points.allFinite())
        fail(who + ": a lane needs at least two finite points (x, y)");
      if (!(lane.weight >= 0) || !std::isfinite(lane.weight)) fail(who + ": lane weight must be >= 0");
    }
    if (c.reference.size() != 0) {
      if (c.reference.rows() != n || (c.reference.cols() != 1 && c.reference.cols() != horizon + 1))
        fail(who + ": the goal/reference must have " + std::to_string(n) +
             " entries (or T+1 columns)");
      if (!c.reference.allFinite()) fail(who + ": goal/reference has non-finite entries");
    }
  }
  const auto xoff = state_offsets();
  for (const auto& jc : joint_costs) {
    if (jc.agent < 0 || jc.agent >= N) fail("joint state cost: agent index out of range");
    const std::string who = "agent '" + agents[static_cast<size_t>(jc.agent)].name + "'";
    const int off = xoff[static_cast<size_t>(jc.agent)];
    const int own = agents[static_cast<size_t>(jc.agent)].dynamics->state_dim();
    for (const Mat* M : {&jc.Q, &jc.Q_terminal}) {
      if (M->rows() != nx || M->cols() != nx)
        fail(who + ": the joint state cost matrices must be " + std::to_string(nx) + "x" +
             std::to_string(nx) + " (all agents' states)");
      check_symmetric(*M, who + ": joint state cost");
      // Its own block bounds the agent's own problem below (the others' states are fixed).
      const Mat B = M->block(off, off, own, own);
      if (min_eigenvalue(B) < -1e-12 * M->cwiseAbs().maxCoeff())
        fail(who + ": the joint state cost must be positive semidefinite on the agent's own state");
    }
  }
  for (const auto& in : interactions) {
    if (in.i < 0 || in.j < 0 || in.i >= N || in.j >= N || in.i == in.j)
      fail("interaction: agent indices out of range");
    const auto& ai = agents[static_cast<size_t>(in.i)];
    const auto& aj = agents[static_cast<size_t>(in.j)];
    const std::string who = "interaction " + ai.name + "-" + aj.name;
    if (ai.dynamics->position_indices().empty() ||
        ai.dynamics->position_indices().size() != aj.dynamics->position_indices().size())
      fail(who + ": both agents need positions of the same dimension");
    if (!(in.d_m > 0) || !std::isfinite(in.d_m)) fail(who + ": d_m must be a positive number");
    for (const auto* c : {&in.c_ij, &in.c_ji}) {
      if (static_cast<int>(c->size()) != horizon + 1)
        fail(who + ": coefficients need T+1 = " + std::to_string(horizon + 1) + " entries");
      for (double v : *c)
        if (!(v >= 0) || !std::isfinite(v))
          fail(who + ": coefficients must be finite numbers >= 0 (got " + std::to_string(v) + ")");
    }
  }
  for (const auto& sc : constraints) {
    for (int a : sc.agents)
      if (a < 0 || a >= N) fail("constraint: agent index out of range");
    const bool pair = sc.kind == SharedConstraint::Kind::MinDistance ||
                      sc.kind == SharedConstraint::Kind::DistanceEquality ||
                      sc.kind == SharedConstraint::Kind::CylinderClearance;
    if (sc.kind == SharedConstraint::Kind::SpeedLimit) {
      if (sc.agents.size() != 1) fail("constraint: a speed limit applies to one agent");
      const auto& d = *agents[static_cast<size_t>(sc.agents[0])].dynamics;
      const int dim = sc.on_controls ? d.control_dim() : d.state_dim();
      if (sc.entries.empty()) fail(sc.describe(agents) + ": needs at least one entry");
      for (int e : sc.entries)
        if (e < 0 || e >= dim)
          fail(sc.describe(agents) + ": entry " + std::to_string(e) + " is not in 0.." +
               std::to_string(dim - 1));
      if (!(sc.distance > 0) || !std::isfinite(sc.distance))
        fail(sc.describe(agents) + ": the speed limit must be a positive number");
    } else if (pair) {
      if (sc.agents.size() != 2 || sc.agents[0] == sc.agents[1])
        fail("constraint: a distance constraint needs two different agents");
      const auto& pa = agents[static_cast<size_t>(sc.agents[0])].dynamics->position_indices();
      const auto& pb = agents[static_cast<size_t>(sc.agents[1])].dynamics->position_indices();
      if (pa.empty() || pa.size() != pb.size())
        fail(sc.describe(agents) + ": both agents need positions of the same dimension");
      if (!(sc.distance > 0) || !std::isfinite(sc.distance))
        fail(sc.describe(agents) + ": distance must be a positive number");
      if (sc.kind == SharedConstraint::Kind::CylinderClearance) {
        if (pa.size() != 3) fail(sc.describe(agents) + ": a cylinder needs 3-D positions (x, y, z)");
        if (!(sc.height > 0) || !std::isfinite(sc.height))
          fail(sc.describe(agents) + ": the cylinder height must be a positive number");
      }
    } else {
      if (sc.agents.size() != 1) fail("constraint: bounds apply to one agent");
      const auto& d = *agents[static_cast<size_t>(sc.agents[0])].dynamics;
      const int dim = sc.kind == SharedConstraint::Kind::ControlBounds ? d.control_dim() : d.state_dim();
      if (sc.lower.size() != dim || sc.upper.size() != dim)
        fail(sc.describe(agents) + ": lower and upper need " + std::to_string(dim) + " entries");
      for (int r = 0; r < dim; ++r)
        if (std::isnan(sc.lower(r)) || std::isnan(sc.upper(r)) || sc.lower(r) > sc.upper(r))
          fail(sc.describe(agents) + ": lower bound above upper bound at entry " +
               std::to_string(r));
    }
  }
}

namespace detail {

std::vector<int> state_indices(const Game& g, const AgentLayout& l, int agent) {
  std::vector<int> idx(static_cast<size_t>(g.agents[static_cast<size_t>(agent)].dynamics->state_dim()));
  std::iota(idx.begin(), idx.end(), l.state_offset[static_cast<size_t>(agent)]);
  return idx;
}

std::vector<int> position_indices(const Game& g, const AgentLayout& l, int agent) {
  std::vector<int> idx = g.agents[static_cast<size_t>(agent)].dynamics->position_indices();
  for (int& i : idx) i += l.state_offset[static_cast<size_t>(agent)];
  return idx;
}

std::vector<int> control_indices(const Game& g, const AgentLayout& l, int agent) {
  const int off = l.control_offset[static_cast<size_t>(agent)];
  if (off < 0) return {};
  std::vector<int> idx(static_cast<size_t>(g.agents[static_cast<size_t>(agent)].dynamics->control_dim()));
  std::iota(idx.begin(), idx.end(), off);
  return idx;
}

void add_own_cost(const Game& g, const AgentLayout& l, int agent, TimeScale scale, Ocp& ocp) {
  const Agent& a = g.agents[static_cast<size_t>(agent)];
  QuadraticCostSpec s;
  s.state_indices = state_indices(g, l, agent);
  s.Q = a.cost.Q;
  s.Q_terminal = a.cost.Q_terminal;
  s.reference = a.cost.reference;
  s.control_indices = control_indices(g, l, agent);
  if (!s.control_indices.empty()) s.R = a.cost.R;
  s.scale = scale;
  s.label = "own cost of " + a.name;
  auto own = std::make_shared<QuadraticCost>(std::move(s));
  ocp.add_cost(own);
  // The block that holds this agent (the layout may hold it alone, as the solo optimum does).
  for (size_t b = 0; b < ocp.blocks().size(); ++b)
    if (ocp.blocks()[b].dynamics == a.dynamics &&
        ocp.blocks()[b].state_offset == l.state_offset[static_cast<size_t>(agent)])
      ocp.set_tracking_cost(static_cast<int>(b), own);
  const auto pos = position_indices(g, l, agent);
  for (size_t ln = 0; ln < a.cost.lanes.size(); ++ln)
    ocp.add_cost(std::make_shared<PolylineCost>(std::vector<int>{pos[0], pos[1]}, a.cost.lanes[ln].points,
                                                a.cost.lanes[ln].weight, scale,
                                                "lane " + std::to_string(ln) + " of " + a.name));
}

PairDerivatives pair_derivatives(const AgentLayout& l, int a, int b) {
  const bool fixed_a = l.control_offset[static_cast<size_t>(a)] < 0;
  const bool fixed_b = l.control_offset[static_cast<size_t>(b)] < 0;
  if (fixed_a == fixed_b) return PairDerivatives::Both;
  return fixed_a ? PairDerivatives::SecondOnly : PairDerivatives::FirstOnly;
}

void add_proximity(const Game& g, const AgentLayout& l, const Interaction& in, TimeScale scale,
                   Ocp& ocp) {
  ocp.add_cost(std::make_shared<ProximityCost>(
      position_indices(g, l, in.i), position_indices(g, l, in.j), in.d_m, std::move(scale),
      "proximity " + g.agents[static_cast<size_t>(in.i)].name + "-" +
          g.agents[static_cast<size_t>(in.j)].name,
      pair_derivatives(l, in.i, in.j)));
}

void add_agent_cost(const Game& g, const AgentLayout& l, int agent, Ocp& ocp) {
  add_own_cost(g, l, agent, {}, ocp);
  std::vector<int> all(static_cast<size_t>(g.joint_state_dim()));
  std::iota(all.begin(), all.end(), 0);
  for (const auto& jc : g.joint_costs) {
    if (jc.agent != agent) continue;
    QuadraticCostSpec s;
    s.state_indices = all;
    s.Q = jc.Q;
    s.Q_terminal = jc.Q_terminal;
    s.label = "joint state cost of " + g.agents[static_cast<size_t>(agent)].name;
    ocp.add_cost(std::make_shared<QuadraticCost>(std::move(s)));
  }
  for (const auto& in : g.interactions) {
    if (in.i == agent) add_proximity(g, l, in, in.c_ij, ocp);
    if (in.j == agent) add_proximity(g, l, in, in.c_ji, ocp);
  }
}

AgentLayout all_free_layout(const Game& g) {
  return AgentLayout{g.state_offsets(), g.control_offsets()};
}

}  // namespace detail

void add_shared_constraints(const Game& g, const AgentLayout& l, int only_agent, Ocp& ocp,
                            std::vector<int>* sources) {
  using K = SharedConstraint::Kind;
  for (size_t index = 0; index < g.constraints.size(); ++index) {
    const SharedConstraint& sc = g.constraints[index];
    const size_t before = ocp.constraints().size();
    bool involves = only_agent < 0;
    for (int a : sc.agents) involves = involves || a == only_agent;
    if (!involves) continue;
    const std::string label = sc.describe(g.agents);
    switch (sc.kind) {
      case K::MinDistance:
        ocp.add_constraint(std::make_shared<MinDistanceConstraint>(
            detail::position_indices(g, l, sc.agents[0]), detail::position_indices(g, l, sc.agents[1]),
            sc.distance, label, detail::pair_derivatives(l, sc.agents[0], sc.agents[1])));
        break;
      case K::DistanceEquality:
        ocp.add_constraint(std::make_shared<DistanceEqualityConstraint>(
            detail::position_indices(g, l, sc.agents[0]), detail::position_indices(g, l, sc.agents[1]),
            sc.distance, label, detail::pair_derivatives(l, sc.agents[0], sc.agents[1])));
        break;
      case K::CylinderClearance:
        ocp.add_constraint(std::make_shared<CylinderClearanceConstraint>(
            detail::position_indices(g, l, sc.agents[0]), detail::position_indices(g, l, sc.agents[1]),
            sc.distance, sc.height, label, detail::pair_derivatives(l, sc.agents[0], sc.agents[1])));
        break;
      case K::SpeedLimit: {
        const auto idx = sc.on_controls ? detail::control_indices(g, l, sc.agents[0])
                                        : detail::state_indices(g, l, sc.agents[0]);
        if (idx.empty()) break;  // a fixed agent's controls are not decision variables
        std::vector<int> picked;
        for (int e : sc.entries) picked.push_back(idx[static_cast<size_t>(e)]);
        ocp.add_constraint(std::make_shared<SpeedLimitConstraint>(sc.on_controls, picked, sc.distance, label));
        break;
      }
      case K::ControlBounds: {
        auto idx = detail::control_indices(g, l, sc.agents[0]);
        if (!idx.empty() && (sc.lower.array().isFinite().any() || sc.upper.array().isFinite().any()))
          ocp.add_constraint(std::make_shared<BoxConstraint>(true, idx, sc.lower, sc.upper, label));
        break;
      }
      case K::StateBounds:
        if (sc.lower.array().isFinite().any() || sc.upper.array().isFinite().any())  // else no rows
          ocp.add_constraint(std::make_shared<BoxConstraint>(
              false, detail::state_indices(g, l, sc.agents[0]), sc.lower, sc.upper, label));
        break;
    }
    if (sources && ocp.constraints().size() > before) sources->push_back(static_cast<int>(index));
  }
}

Ocp make_agent_cost_ocp(const Game& g, int agent) {
  Ocp ocp(g.horizon, g.dt);
  for (const auto& a : g.agents) ocp.add_free_block(a.dynamics);
  ocp.set_initial_state(g.joint_initial_state());
  detail::add_agent_cost(g, detail::all_free_layout(g), agent, ocp);
  return ocp;
}

Ocp make_best_response_ocp(const Game& g, int agent, const Trajectory& joint) {
  Ocp ocp(g.horizon, g.dt);
  const auto uoff = g.control_offsets();
  AgentLayout layout{g.state_offsets(), std::vector<int>(g.agents.size(), -1)};
  for (int j = 0; j < g.num_agents(); ++j) {
    const auto& a = g.agents[static_cast<size_t>(j)];
    if (j == agent) {
      layout.control_offset[static_cast<size_t>(j)] = 0;
      ocp.add_free_block(a.dynamics);
    } else {
      ocp.add_fixed_block(a.dynamics,
                          joint.U.middleRows(uoff[static_cast<size_t>(j)], a.dynamics->control_dim()));
    }
  }
  ocp.set_initial_state(g.joint_initial_state());
  detail::add_agent_cost(g, layout, agent, ocp);
  add_shared_constraints(g, layout, agent, ocp);
  return ocp;
}

std::vector<double> agent_costs(const Game& g, const Trajectory& joint) {
  std::vector<double> out;
  for (int i = 0; i < g.num_agents(); ++i) out.push_back(make_agent_cost_ocp(g, i).total_cost(joint));
  return out;
}

double min_pairwise_distance(const Game& g, const Trajectory& joint) {
  const AgentLayout l = detail::all_free_layout(g);
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < g.num_agents(); ++i) {
    const auto pi = detail::position_indices(g, l, i);
    if (pi.empty()) continue;
    for (int j = i + 1; j < g.num_agents(); ++j) {
      const auto pj = detail::position_indices(g, l, j);
      if (pj.size() != pi.size()) continue;
      for (int k = 0; k < joint.X.cols(); ++k)
        best = std::min(best, position_distance(joint.X.col(k), pi, pj));
    }
  }
  return best;
}

Trajectory agent_trajectory(const Game& g, const Trajectory& joint, int agent) {
  const auto& d = *g.agents[static_cast<size_t>(agent)].dynamics;
  Trajectory t;
  t.X = joint.X.middleRows(g.state_offsets()[static_cast<size_t>(agent)], d.state_dim());
  t.U = joint.U.middleRows(g.control_offsets()[static_cast<size_t>(agent)], d.control_dim());
  return t;
}

}  // namespace gameplan

namespace gameplan {

namespace {
void add_all(std::vector<double*>& out, Mat& M) {
  for (Eigen::Index i = 0; i < M.size(); ++i) out.push_back(M.data() + i);
}
void add_all(std::vector<double*>& out, Vec& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(v.data() + i);
}
void add_all(std::vector<double*>& out, std::vector<double>& v) {
  for (double& x : v) out.push_back(&x);
}
}  // namespace

std::vector<double*> game_numbers(Game& g) {
  std::vector<double*> out;
  for (Agent& a : g.agents) {
    add_all(out, a.initial_state);
    add_all(out, a.cost.Q);
    add_all(out, a.cost.R);
    add_all(out, a.cost.Q_terminal);
    add_all(out, a.cost.reference);
    for (Lane& l : a.cost.lanes) {
      add_all(out, l.points);
      out.push_back(&l.weight);
    }
  }
  for (JointStateCost& j : g.joint_costs) {
    add_all(out, j.Q);
    add_all(out, j.Q_terminal);
  }
  for (Interaction& in : g.interactions) {
    out.push_back(&in.d_m);
    add_all(out, in.c_ij);
    add_all(out, in.c_ji);
  }
  for (SharedConstraint& c : g.constraints) {
    out.push_back(&c.distance);
    out.push_back(&c.height);
    add_all(out, c.lower);
    add_all(out, c.upper);
  }
  return out;
}

}  // namespace gameplan
