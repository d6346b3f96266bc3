#include "pair_culling.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <map>

#include "gameplan/ocp/ocp.hpp"
#include "../model/support.hpp"

namespace gameplan::detail {

namespace {

// A pair term is kept when its positions are closer than its range plus this margin: the
// broad phase and the term compute the distance in different orders, and keeping a term that
// then adds zero costs nothing.
double with_margin(double range) { return range * (1.0 + 1e-9) + 1e-12; }

// The broad phase's last answer, per thread: the pairs of positions closer than the largest
// range at one x. A stage's costs and constraints are asked for at the same x one after the
// other, so the second query reuses the first's pairs.
struct Scratch {
  const void* owner = nullptr;
  double cell = 0.0;
  std::vector<double> coords;          // 3 per position
  std::vector<std::pair<double, int>> order;  // (first coordinate, position), sorted
  struct Near {
    int p, q;  // p < q
    double d2;
  };
  std::vector<Near> near;
  std::vector<int> found, merged;
};

// The pairs of positions closer than `cell` at x into s.near (kept from the last query when x
// places every position where it was); false when a position is not finite or too large.
bool near_pairs(const void* owner, const std::vector<std::vector<int>>& positions, double cell, const CVecRef& x,
                Scratch& s) {
  const size_t P = positions.size();
  // The same x as the last query (the same problem, every coordinate equal): its pairs stand.
  bool same = s.owner == owner && s.cell == cell && s.coords.size() == 3 * P;
  for (size_t p = 0; p < P && same; ++p) {
    const std::vector<int>& e = positions[p];
    for (size_t r = 0; r < e.size() && same; ++r) same = s.coords[3 * p + r] == x(e[r]);
  }
  if (same) return true;
  s.owner = nullptr;
  s.coords.assign(3 * P, 0.0);
  s.order.resize(P);
  constexpr double kLargest = 1e15;  // ranges; beyond it the sweep's sums lose the range
  for (size_t p = 0; p < P; ++p) {
    const std::vector<int>& e = positions[p];
    for (size_t r = 0; r < e.size(); ++r) {
      const double c = x(e[r]);
      if (!std::isfinite(c) || std::abs(c) > kLargest * cell) return false;
      s.coords[3 * p + r] = c;
    }
    s.order[p] = {s.coords[3 * p], static_cast<int>(p)};
  }
  // Sweep and prune along the first axis: after sorting, a position meets only the ones that
  // follow it within one range on that axis (for a crowd at constant density, O(sqrt N) each).
  std::sort(s.order.begin(), s.order.end());
  s.near.clear();
  const double cell2 = cell * cell;
  for (size_t i = 0; i < P; ++i) {
    const double* xa = &s.coords[3 * static_cast<size_t>(s.order[i].second)];
    for (size_t j = i + 1; j < P && s.order[j].first - s.order[i].first < cell; ++j) {
      const double* xb = &s.coords[3 * static_cast<size_t>(s.order[j].second)];
      const double d2 = (xa[0] - xb[0]) * (xa[0] - xb[0]) + (xa[1] - xb[1]) * (xa[1] - xb[1]) +
                        (xa[2] - xb[2]) * (xa[2] - xb[2]);
      if (!(d2 < cell2)) continue;
      const int p = s.order[i].second, q = s.order[j].second;
      s.near.push_back({std::min(p, q), std::max(p, q), d2});
    }
  }
  s.owner = owner;
  s.cell = cell;
  return true;
}

}  // namespace

PairCulling::PairCulling(const Ocp& ocp) {
  add_pairs(ocp, true);
  add_pairs(ocp, false);
  // A best response has one agent's pair terms, O(N): evaluating them costs about what the
  // broad phase would. A joint problem has O(N^2).
  const size_t P = positions_.size();
  enabled_ = static_cast<int>(P) >= kMinPositions &&
             std::max(costs_.pair_terms.size(), constraints_.pair_terms.size()) >= 2 * P;
  for (Kind* k : {&costs_, &constraints_}) {
    k->partners.resize(positions_.size());
    for (auto& p : k->partners) std::sort(p.begin(), p.end());
    std::sort(k->static_pairs.begin(), k->static_pairs.end());
    k->static_pairs.erase(std::unique(k->static_pairs.begin(), k->static_pairs.end()), k->static_pairs.end());
  }
}

void PairCulling::add_pairs(const Ocp& ocp, bool is_cost) {
  const int nx = ocp.state_dim(), nu = ocp.control_dim();
  std::vector<int> state_block(static_cast<size_t>(nx), -1), control_block(static_cast<size_t>(nu), -1);
  for (size_t b = 0; b < ocp.blocks().size(); ++b) {
    const DynamicsBlock& db = ocp.blocks()[b];
    for (int i = 0; i < db.dynamics->state_dim(); ++i) state_block[static_cast<size_t>(db.state_offset + i)] = static_cast<int>(b);
    if (db.control_offset >= 0)
      for (int i = 0; i < db.dynamics->control_dim(); ++i)
        control_block[static_cast<size_t>(db.control_offset + i)] = static_cast<int>(b);
  }
  // The block all of a position's entries lie in, or -1.
  auto block_of = [&](const std::vector<int>& entries) {
    if (entries.empty() || entries.size() > 3) return -1;
    int b = -2;
    for (int i : entries) {
      if (i < 0 || i >= nx) return -1;
      const int bi = state_block[static_cast<size_t>(i)];
      if (b != -2 && bi != b) return -1;
      b = bi;
    }
    return b;
  };
  std::map<std::vector<int>, int> ids;
  for (size_t p = 0; p < positions_.size(); ++p) ids[positions_[p]] = static_cast<int>(p);
  auto id_of = [&](const std::vector<int>& entries) {
    auto it = ids.find(entries);
    if (it != ids.end()) return it->second;
    positions_.push_back(entries);
    return ids[entries] = static_cast<int>(positions_.size()) - 1;
  };

  Kind& kind = is_cost ? costs_ : constraints_;
  const size_t n = is_cost ? ocp.costs().size() : ocp.constraints().size();
  kind.pair_of.assign(n, {-1, -1});
  kind.range2.assign(n, 0.0);
  for (size_t t = 0; t < n; ++t) {
    PairReach r;
    const bool reach = is_cost ? ocp.costs()[t]->pair_reach(r) : ocp.constraints()[t]->pair_reach(r);
    const bool inequality = is_cost || ocp.constraints()[t]->kind() == ConstraintKind::Inequality;
    if (reach && inequality && r.a && r.b && r.a->size() == r.b->size() && std::isfinite(r.range) && r.range > 0) {
      const int ba = block_of(*r.a), bb = block_of(*r.b);
      if (ba >= 0 && bb >= 0 && ba != bb) {
        const int pa = id_of(*r.a), pb = id_of(*r.b);
        kind.pair_terms.push_back(static_cast<int>(t));
        kind.pair_of[t] = {std::min(ba, bb), std::max(ba, bb)};
        kind.partners.resize(positions_.size());
        kind.partners[static_cast<size_t>(std::min(pa, pb))].push_back({std::max(pa, pb), static_cast<int>(t)});
        const double m = with_margin(r.range);
        kind.range2[t] = m * m;
        cell_ = std::max(cell_, m);
        continue;
      }
    }
    kind.other.push_back(static_cast<int>(t));
    const TermSupport s = is_cost ? support_or_all(*ocp.costs()[t], nx, nu) : support_or_all(*ocp.constraints()[t], nx, nu);
    std::vector<int> touched;
    for (int i : s.states)
      if (i >= 0 && i < nx && state_block[static_cast<size_t>(i)] >= 0) touched.push_back(state_block[static_cast<size_t>(i)]);
    for (int i : s.controls)
      if (i >= 0 && i < nu && control_block[static_cast<size_t>(i)] >= 0) touched.push_back(control_block[static_cast<size_t>(i)]);
    std::sort(touched.begin(), touched.end());
    touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
    // A term on every block (or without a support) couples every pair: nothing to cull by.
    if (touched.size() > 16) static_known_ = false;
    else
      for (size_t i = 0; i < touched.size(); ++i)
        for (size_t j = i + 1; j < touched.size(); ++j) kind.static_pairs.push_back({touched[i], touched[j]});
  }
}

bool PairCulling::at(const Kind& kind, const CVecRef& x, const std::vector<int>* priced, std::vector<int>& terms) const {
  terms.clear();
  static thread_local Scratch s;
  s.found.clear();
  if (!kind.pair_terms.empty()) {
    if (!near_pairs(this, positions_, cell_, x, s)) return false;
    for (const auto& n : s.near) {
      const auto& partners = kind.partners[static_cast<size_t>(n.p)];
      auto t = std::lower_bound(partners.begin(), partners.end(), std::make_pair(n.q, -1));
      for (; t != partners.end() && t->first == n.q; ++t)
        if (n.d2 < kind.range2[static_cast<size_t>(t->second)]) s.found.push_back(t->second);
    }
    std::sort(s.found.begin(), s.found.end());
  }
  // The three lists are sorted and disjoint or equal where they meet: their union, in order.
  const std::vector<int>* pairs = &s.found;
  if (priced && !priced->empty()) {
    s.merged.clear();
    std::set_union(s.found.begin(), s.found.end(), priced->begin(), priced->end(), std::back_inserter(s.merged));
    pairs = &s.merged;
  }
  std::set_union(kind.other.begin(), kind.other.end(), pairs->begin(), pairs->end(), std::back_inserter(terms));
  return true;
}

}  // namespace gameplan::detail
