#include "gameplan/game/decompose.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <stdexcept>

namespace gameplan {

namespace {

constexpr double kUnbounded = std::numeric_limits<double>::infinity();

}  // namespace

std::map<std::pair<int, int>, double> pair_ranges(const Game& game) {
  std::map<std::pair<int, int>, double> r;
  auto join = [&](int a, int b, double range) {
    const auto key = std::minmax(a, b);
    auto it = r.find(key);
    if (it == r.end()) r.emplace(key, range);
    else it->second = std::max(it->second, range);
  };
  for (const auto& in : game.interactions) {
    const bool acts = std::any_of(in.c_ij.begin(), in.c_ij.end(), [](double c) { return c > 0; }) ||
                      std::any_of(in.c_ji.begin(), in.c_ji.end(), [](double c) { return c > 0; });
    if (acts) join(in.i, in.j, in.d_m);
  }
  using K = SharedConstraint::Kind;
  for (const auto& sc : game.constraints) {
    if (sc.agents.size() != 2) continue;
    join(sc.agents[0], sc.agents[1], sc.kind == K::MinDistance ? sc.distance : kUnbounded);
  }
  return r;
}

namespace {

// Where an agent is expected at each step when it goes straight to its goal: its start position
// moved uniformly to the last column of its reference (d x (T+1)). Empty when the agent has no
// goal position (its cost does not pull its position to a reference) or it is not finite.
Mat straight_path(const Game& game, int agent, int horizon) {
  const Agent& a = game.agents[static_cast<size_t>(agent)];
  if (!has_goal_position(a)) return Mat();
  const auto& pos = a.dynamics->position_indices();
  const int d = static_cast<int>(pos.size());
  Mat path(d, horizon + 1);
  for (int r = 0; r < d; ++r) {
    const int p = pos[static_cast<size_t>(r)];
    const double from = a.initial_state(p), to = a.cost.reference(p, a.cost.reference.cols() - 1);
    for (int k = 0; k <= horizon; ++k) path(r, k) = from + (to - from) * k / std::max(horizon, 1);
  }
  return path.allFinite() ? path : Mat();
}

// Whether two paths (d x (T+1) each) come within `reach` at the same step.
bool paths_within(const Mat& a, const Mat& b, double reach) {
  for (Eigen::Index k = 0; k < a.cols(); ++k)
    if (!((a.col(k) - b.col(k)).norm() > reach)) return true;
  return false;
}

// Union-find over agent indices (the groups are few and small: no ranks needed).
int find_root(const std::vector<int>& parent, int x) {
  while (parent[static_cast<size_t>(x)] != x) x = parent[static_cast<size_t>(x)];
  return x;
}

void unite(std::vector<int>& parent, int a, int b) {
  const int ra = find_root(parent, a), rb = find_root(parent, b);
  if (ra != rb) parent[static_cast<size_t>(std::max(ra, rb))] = std::min(ra, rb);
}

// The groups, each ascending, ordered by their first agent (the smallest index is the root).
std::vector<std::vector<int>> groups_of(const std::vector<int>& parent) {
  std::map<int, std::vector<int>> by_root;
  for (int i = 0; i < static_cast<int>(parent.size()); ++i) by_root[find_root(parent, i)].push_back(i);
  std::vector<std::vector<int>> out;
  for (auto& [root, members] : by_root) out.push_back(std::move(members));
  return out;
}

}  // namespace

namespace {

// Whether agents i and j come within `reach` of each other at some step of `joint` (a
// non-finite position counts: nothing is known there). At the range itself the terms vanish
// too; counting it keeps the test on the safe side of round-off.
bool comes_within(const Game& game, const std::vector<int>& xoff, int i, int j, double reach,
                  const Trajectory& joint) {
  if (!std::isfinite(reach)) return true;
  const auto& pi = game.agents[static_cast<size_t>(i)].dynamics->position_indices();
  const auto& pj = game.agents[static_cast<size_t>(j)].dynamics->position_indices();
  for (Eigen::Index k = 0; k < joint.X.cols(); ++k) {
    double s = 0.0;
    for (size_t r = 0; r < pi.size(); ++r) {
      const double e = joint.X(xoff[static_cast<size_t>(i)] + pi[r], k) - joint.X(xoff[static_cast<size_t>(j)] + pj[r], k);
      s += e * e;
    }
    if (!(std::sqrt(s) > reach)) return true;
  }
  return false;
}

}  // namespace

bool has_goal_position(const Agent& a) {
  const auto& pos = a.dynamics->position_indices();
  bool weighted = false;
  for (int p : pos)
    for (const Mat* M : {&a.cost.Q, &a.cost.Q_terminal})
      weighted = weighted || (M->size() && M->row(p).cwiseAbs().maxCoeff() > 0);
  return !pos.empty() && weighted && a.cost.reference.size() > 0;
}

std::vector<std::vector<int>> interaction_groups(const Game& game, const Trajectory& guess,
                                                 double margin) {
  const int N = game.num_agents();
  if (!(margin >= 0) || !std::isfinite(margin))
    throw std::invalid_argument("interaction groups: the margin must be a finite number >= 0");
  if (guess.X.rows() != game.joint_state_dim() || guess.X.cols() != game.horizon + 1)
    throw std::invalid_argument("interaction groups: the guess's states must be " +
                                std::to_string(game.joint_state_dim()) + " x " + std::to_string(game.horizon + 1));
  std::vector<int> parent(static_cast<size_t>(N));
  std::iota(parent.begin(), parent.end(), 0);
  if (!game.joint_costs.empty()) {  // a cost on the joint state couples everyone
    for (int i = 1; i < N; ++i) unite(parent, 0, i);
    return groups_of(parent);
  }
  const auto xoff = game.state_offsets();
  std::vector<Mat> straight;
  for (int i = 0; i < N; ++i) straight.push_back(straight_path(game, i, game.horizon));
  for (const auto& [pair, range] : pair_ranges(game)) {
    const auto [i, j] = pair;
    const Mat& a = straight[static_cast<size_t>(i)];
    const Mat& b = straight[static_cast<size_t>(j)];
    // Same step, not boxes: in a crowd every box around start and goal overlaps another, while
    // two agents crossing the square meet only if they are there at the same time.
    if (a.size() == 0 || b.size() == 0 || !std::isfinite(range) || paths_within(a, b, range + margin) ||
        comes_within(game, xoff, i, j, range + margin, guess))
      unite(parent, i, j);
  }
  return groups_of(parent);
}


std::vector<std::pair<int, int>> cross_group_contacts(const Game& game,
                                                      const std::vector<std::vector<int>>& groups,
                                                      const Trajectory& joint) {
  std::vector<int> group_of(static_cast<size_t>(game.num_agents()), -1);
  for (size_t g = 0; g < groups.size(); ++g)
    for (int i : groups[g]) group_of.at(static_cast<size_t>(i)) = static_cast<int>(g);
  const auto xoff = game.state_offsets();
  std::vector<std::pair<int, int>> contacts;
  for (const auto& [pair, range] : pair_ranges(game)) {
    const auto [i, j] = pair;
    if (group_of[static_cast<size_t>(i)] == group_of[static_cast<size_t>(j)]) continue;
    if (comes_within(game, xoff, i, j, range, joint)) contacts.emplace_back(i, j);
  }
  return contacts;
}

std::vector<std::vector<int>> trajectory_groups(const Game& game, const Trajectory& joint, double margin) {
  if (!(margin >= 0) || !std::isfinite(margin))
    throw std::invalid_argument("interaction groups: the margin must be a finite number >= 0");
  const int N = game.num_agents();
  std::vector<int> parent(static_cast<size_t>(N));
  std::iota(parent.begin(), parent.end(), 0);
  if (!game.joint_costs.empty()) {
    for (int i = 1; i < N; ++i) unite(parent, 0, i);
    return groups_of(parent);
  }
  const auto xoff = game.state_offsets();
  for (const auto& [pair, range] : pair_ranges(game))
    if (comes_within(game, xoff, pair.first, pair.second, range + margin, joint))
      unite(parent, pair.first, pair.second);
  return groups_of(parent);
}

std::vector<std::vector<int>> merge_groups(const std::vector<std::vector<int>>& groups,
                                           const std::vector<std::pair<int, int>>& contacts) {
  int N = 0;
  for (const auto& g : groups)
    for (int i : g) N = std::max(N, i + 1);
  std::vector<int> parent(static_cast<size_t>(N));
  std::iota(parent.begin(), parent.end(), 0);
  for (const auto& g : groups)
    for (int i : g) unite(parent, g.front(), i);
  for (const auto& [a, b] : contacts) unite(parent, a, b);
  return groups_of(parent);
}

Game subgame(const Game& game, const std::vector<int>& members) {
  std::vector<int> index(static_cast<size_t>(game.num_agents()), -1);
  for (size_t n = 0; n < members.size(); ++n) index.at(static_cast<size_t>(members[n])) = static_cast<int>(n);
  if (!game.joint_costs.empty() && static_cast<int>(members.size()) != game.num_agents())
    throw std::invalid_argument("subgame: a game with joint-state costs does not split");
  Game g;
  g.name = game.name;
  g.horizon = game.horizon;
  g.dt = game.dt;
  g.joint_costs = game.joint_costs;
  for (int i : members) g.agents.push_back(game.agents[static_cast<size_t>(i)]);
  for (const auto& in : game.interactions) {
    if (index[static_cast<size_t>(in.i)] < 0 || index[static_cast<size_t>(in.j)] < 0) continue;
    Interaction c = in;
    c.i = index[static_cast<size_t>(in.i)];
    c.j = index[static_cast<size_t>(in.j)];
    if (c.i > c.j) {  // keep i < j
      std::swap(c.i, c.j);
      std::swap(c.c_ij, c.c_ji);
    }
    g.interactions.push_back(std::move(c));
  }
  for (const auto& sc : game.constraints) {
    const bool inside = std::all_of(sc.agents.begin(), sc.agents.end(),
                                    [&](int a) { return index[static_cast<size_t>(a)] >= 0; });
    if (!inside) continue;
    SharedConstraint c = sc;
    for (int& a : c.agents) a = index[static_cast<size_t>(a)];
    g.constraints.push_back(std::move(c));
  }
  return g;
}

void extract_group(const Game& game, const std::vector<int>& members, const Trajectory& joint,
                   Trajectory& group) {
  const auto xoff = game.state_offsets(), uoff = game.control_offsets();
  int nx = 0, nu = 0;
  for (int i : members) {
    nx += game.agents[static_cast<size_t>(i)].dynamics->state_dim();
    nu += game.agents[static_cast<size_t>(i)].dynamics->control_dim();
  }
  group.X.resize(nx, joint.X.cols());
  group.U.resize(nu, joint.U.cols());
  int x = 0, u = 0;
  for (int i : members) {
    const auto& d = *game.agents[static_cast<size_t>(i)].dynamics;
    group.X.middleRows(x, d.state_dim()) = joint.X.middleRows(xoff[static_cast<size_t>(i)], d.state_dim());
    group.U.middleRows(u, d.control_dim()) = joint.U.middleRows(uoff[static_cast<size_t>(i)], d.control_dim());
    x += d.state_dim();
    u += d.control_dim();
  }
}

void insert_group(const Game& game, const std::vector<int>& members, const Trajectory& group,
                  Trajectory& joint) {
  const auto xoff = game.state_offsets(), uoff = game.control_offsets();
  int x = 0, u = 0;
  for (int i : members) {
    const auto& d = *game.agents[static_cast<size_t>(i)].dynamics;
    joint.X.middleRows(xoff[static_cast<size_t>(i)], d.state_dim()) = group.X.middleRows(x, d.state_dim());
    joint.U.middleRows(uoff[static_cast<size_t>(i)], d.control_dim()) = group.U.middleRows(u, d.control_dim());
    x += d.state_dim();
    u += d.control_dim();
  }
}

}  // namespace gameplan
