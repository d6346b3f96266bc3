#include "gameplan/game/weights.hpp"

#include <cmath>
#include <queue>
#include <stdexcept>

namespace gameplan {

namespace {
RatioEdge oriented(const RatioEdge& e, int from) {
  if (e.i == from) return e;
  RatioEdge r = e;
  std::swap(r.i, r.j);
  std::swap(r.numerator, r.denominator);
  return r;
}
}  // namespace

WeightSolution solve_weight_ratios(int n, const std::vector<RatioEdge>& edges,
                                   double relative_tolerance) {
  std::vector<std::vector<int>> adjacent(static_cast<size_t>(n));
  for (size_t e = 0; e < edges.size(); ++e) {
    const auto& ed = edges[e];
    if (ed.i < 0 || ed.j < 0 || ed.i >= n || ed.j >= n || ed.i == ed.j)
      throw std::invalid_argument("weight ratios: edge with invalid agents");
    if (!(ed.ratio() > 0) || !std::isfinite(ed.ratio()))
      throw std::invalid_argument("weight ratios: ratios must be positive (" + ed.source + ")");
    adjacent[static_cast<size_t>(ed.i)].push_back(static_cast<int>(e));
    adjacent[static_cast<size_t>(ed.j)].push_back(static_cast<int>(e));
  }
  WeightSolution sol;
  Vec logw = Vec::Zero(n);
  std::vector<int> parent(static_cast<size_t>(n), -1), parent_edge(static_cast<size_t>(n), -1),
      depth(static_cast<size_t>(n), -1), component(static_cast<size_t>(n), -1);
  std::vector<char> tree_edge(edges.size(), 0);
  int ncomp = 0;
  for (int root = 0; root < n; ++root) {
    if (depth[static_cast<size_t>(root)] >= 0) continue;
    std::queue<int> q;
    q.push(root);
    depth[static_cast<size_t>(root)] = 0;
    component[static_cast<size_t>(root)] = ncomp;
    while (!q.empty()) {
      const int a = q.front();
      q.pop();
      for (int e : adjacent[static_cast<size_t>(a)]) {
        const RatioEdge o = oriented(edges[static_cast<size_t>(e)], a);
        const int b = o.j;
        if (depth[static_cast<size_t>(b)] >= 0) continue;
        // w_a / w_b = rho  =>  log w_b = log w_a - log rho
        logw(b) = logw(a) - std::log(o.ratio());
        depth[static_cast<size_t>(b)] = depth[static_cast<size_t>(a)] + 1;
        parent[static_cast<size_t>(b)] = a;
        parent_edge[static_cast<size_t>(b)] = e;
        component[static_cast<size_t>(b)] = ncomp;
        tree_edge[static_cast<size_t>(e)] = 1;
        q.push(b);
      }
    }
    ++ncomp;
  }
  // Every non-tree edge must agree with the propagated weights.
  for (size_t e = 0; e < edges.size() && sol.consistent; ++e) {
    if (tree_edge[e]) continue;
    const RatioEdge& ed = edges[e];
    const double mismatch = logw(ed.i) - logw(ed.j) - std::log(ed.ratio());
    if (std::abs(mismatch) <= relative_tolerance) continue;
    sol.consistent = false;
    // Cycle: i up to the common ancestor, down to j, and back to i along this edge.
    std::vector<int> up_i{ed.i}, up_j{ed.j};
    int a = ed.i, b = ed.j;
    while (a != b) {
      if (depth[static_cast<size_t>(a)] >= depth[static_cast<size_t>(b)]) {
        a = parent[static_cast<size_t>(a)];
        up_i.push_back(a);
      } else {
        b = parent[static_cast<size_t>(b)];
        up_j.push_back(b);
      }
    }
    RatioConflict c;
    c.cycle = up_i;  // i ... lca
    for (auto it = up_j.rbegin() + 1; it != up_j.rend(); ++it) c.cycle.push_back(*it);  // ... j
    c.cycle.push_back(ed.i);
    for (size_t s = 0; s + 1 < c.cycle.size(); ++s) {
      const int from = c.cycle[s], to = c.cycle[s + 1];
      const int edge_index = (s + 1 == c.cycle.size() - 1)
                                 ? static_cast<int>(e)
                                 : (parent[static_cast<size_t>(from)] == to
                                        ? parent_edge[static_cast<size_t>(from)]
                                        : parent_edge[static_cast<size_t>(to)]);
      RatioEdge o = oriented(edges[static_cast<size_t>(edge_index)], from);
      c.product *= o.ratio();
      c.edges.push_back(o);
    }
    sol.conflict = c;
  }
  // Normalise each component to geometric mean 1 so products of many coefficients stay finite.
  Vec sum = Vec::Zero(ncomp), count = Vec::Zero(ncomp);
  for (int a = 0; a < n; ++a) {
    sum(component[static_cast<size_t>(a)]) += logw(a);
    count(component[static_cast<size_t>(a)]) += 1;
  }
  sol.weights.resize(n);
  for (int a = 0; a < n; ++a)
    sol.weights(a) = std::exp(logw(a) - sum(component[static_cast<size_t>(a)]) /
                                            count(component[static_cast<size_t>(a)]));
  return sol;
}

}  // namespace gameplan
