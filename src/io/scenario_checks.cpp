// Input a solver can use but that will not mean what the user meant, found before any solve
// (scenario_warnings in io/scenario.hpp): cost weights far apart in scale, a lane that turns
// back on itself, a goal outside a bound of the same file.
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <string>
#include <vector>

#include "gameplan/io/scenario.hpp"

namespace gameplan {

namespace {

// Beyond this ratio between the largest and the smallest weight, a double's 16 digits leave the
// small terms at the round-off of the large ones: the solver cannot see them.
constexpr double kWeightSpan = 1e12;
// A lane whose direction turns by more than this (rad) at a vertex runs back along itself.
constexpr double kTurnBack = 0.9 * M_PI;

struct Weight {
  double value;
  std::string where;
};

void weights_of(const Vec& diagonal, const std::string& where, std::vector<Weight>& out) {
  for (Eigen::Index e = 0; e < diagonal.size(); ++e)
    if (diagonal(e) != 0.0 && std::isfinite(diagonal(e))) out.push_back({std::abs(diagonal(e)), fmt::format("{}[{}]", where, e)});
}

void check_weight_span(const Game& g, std::vector<std::string>& out) {
  std::vector<Weight> w;
  for (size_t i = 0; i < g.agents.size(); ++i) {
    const Agent& a = g.agents[i];
    const std::string key = fmt::format("agents[{}] ('{}') cost.", i, a.name);
    weights_of(a.cost.Q.diagonal(), key + "Q", w);
    weights_of(a.cost.R.diagonal(), key + "R", w);
    weights_of(a.cost.Q_terminal.diagonal(), key + "Q_terminal", w);
    for (size_t l = 0; l < a.cost.lanes.size(); ++l)
      if (a.cost.lanes[l].weight != 0) w.push_back({std::abs(a.cost.lanes[l].weight), fmt::format("{}lanes[{}].weight", key, l)});
  }
  // An interaction's coefficients per step: its smallest and largest positive ones stand for it.
  for (const Interaction& in : g.interactions) {
    double lo = INFINITY, hi = 0.0;
    for (const std::vector<double>* c : {&in.c_ij, &in.c_ji})
      for (double v : *c)
        if (v > 0) lo = std::min(lo, v), hi = std::max(hi, v);
    if (!(hi > 0)) continue;
    const std::string pair = fmt::format("the interaction of '{}' and '{}' (its coefficient)",
                                         g.agents[static_cast<size_t>(in.i)].name, g.agents[static_cast<size_t>(in.j)].name);
    w.push_back({lo, pair});
    if (hi > lo) w.push_back({hi, pair});
  }
  if (w.size() < 2) return;
  const auto [lo, hi] = std::minmax_element(w.begin(), w.end(), [](const Weight& a, const Weight& b) { return a.value < b.value; });
  if (hi->value > kWeightSpan * lo->value)
    out.push_back(fmt::format("cost weights span {:.1e}, more than {:.0e}: {} = {:g} against {} = {:g}; the small terms are "
                              "below the round-off of the large ones and the solver cannot see them",
                              hi->value / lo->value, kWeightSpan, hi->where, hi->value, lo->where, lo->value));
}

void check_lanes(const Game& g, std::vector<std::string>& out) {
  for (size_t i = 0; i < g.agents.size(); ++i)
    for (size_t l = 0; l < g.agents[i].cost.lanes.size(); ++l) {
      const Mat& P = g.agents[i].cost.lanes[l].points;
      for (Eigen::Index v = 1; v + 1 < P.cols(); ++v) {
        const Eigen::Vector2d a = P.col(v) - P.col(v - 1), b = P.col(v + 1) - P.col(v);
        const double turn = std::acos(std::clamp(a.dot(b) / (a.norm() * b.norm()), -1.0, 1.0));
        if (turn > kTurnBack)
          out.push_back(fmt::format("agents[{}] ('{}') cost.lanes[{}] turns back on itself at points[{}] ({:.0f} degrees): "
                                    "an agent tracking it is pulled both ways",
                                    i, g.agents[i].name, l, v, turn * 180.0 / M_PI));
      }
    }
}

void check_goals_within_bounds(const Game& g, std::vector<std::string>& out) {
  for (const SharedConstraint& c : g.constraints) {
    if (c.kind != SharedConstraint::Kind::StateBounds) continue;
    const size_t i = static_cast<size_t>(c.agents.front());
    const Agent& a = g.agents[i];
    if (a.cost.reference.cols() != 1 || a.cost.reference.rows() != c.lower.size()) continue;
    for (Eigen::Index e = 0; e < c.lower.size(); ++e) {
      const double goal = a.cost.reference(e, 0);
      const bool weighted = (a.cost.Q.rows() > e && a.cost.Q(e, e) != 0) || (a.cost.Q_terminal.rows() > e && a.cost.Q_terminal(e, e) != 0);
      if (!weighted || (goal >= c.lower(e) && goal <= c.upper(e))) continue;
      out.push_back(fmt::format("agents[{}] ('{}') goal[{}] = {:g} is outside its state bounds [{:g}, {:g}] on that entry: "
                                "the goal cannot be reached, and the cost pulls the agent against the bound",
                                i, a.name, e, goal, c.lower(e), c.upper(e)));
    }
  }
}

}  // namespace

std::vector<std::string> scenario_warnings(const Scenario& sc) {
  std::vector<std::string> out;
  check_weight_span(sc.game, out);
  check_lanes(sc.game, out);
  check_goals_within_bounds(sc.game, out);
  return out;
}

}  // namespace gameplan
