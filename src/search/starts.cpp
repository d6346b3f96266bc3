#include "starts.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <random>
#include <set>

#include "../parallel.hpp"
#include "gameplan/game/decompose.hpp"

namespace gameplan::detail {

void add_tie_breaking(const EquilibriumOptions& o, Mat& U) {
  if (!(o.perturbation > 0)) return;
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  for (int k = 0; k < U.cols(); ++k)
    for (int r = 0; r < U.rows(); ++r) U(r, k) += o.perturbation * n01(rng);
}

namespace {

// Agent i's planar position at step k of a joint trajectory.
Eigen::Vector2d planar(const Game& game, const Trajectory& t, int agent, int k) {
  const auto& pos = game.agents[static_cast<size_t>(agent)].dynamics->position_indices();
  const int off = game.state_offsets()[static_cast<size_t>(agent)];
  return {t.X(off + pos[0], k), t.X(off + pos[1], k)};
}

// The unit normal to the left of the agent's motion at step k on t; of `fallback` where it stands
// still, of the x axis where that is zero too.
Eigen::Vector2d left_of_motion(const Game& game, const Trajectory& t, int agent, int k, Eigen::Vector2d fallback) {
  Eigen::Vector2d heading = planar(game, t, agent, std::min(k + 1, game.horizon)) - planar(game, t, agent, std::max(k - 1, 0));
  if (heading.norm() < 1e-9) heading = fallback;
  if (heading.norm() < 1e-9) heading = Eigen::Vector2d::UnitX();
  return Eigen::Vector2d(-heading.y(), heading.x()).normalized();
}

// The pairs that come close on `base` (within range plus the decomposition margin) and that
// `keep` accepts, the lowest `key` first, at most `budget` of them.
template <class Keep, class Key>
std::vector<PairPassing> ranked_pairs(const Game& game, const SearchOptions& options, const Trajectory& base, int budget,
                                      Keep keep, Key key) {
  std::vector<PairPassing> pairs = interaction_mode(game, base, options.solve.decomposition_margin).pairs;
  pairs.erase(std::remove_if(pairs.begin(), pairs.end(), [&](const PairPassing& p) { return !keep(p); }), pairs.end());
  std::stable_sort(pairs.begin(), pairs.end(), [&](const PairPassing& a, const PairPassing& b) { return key(a) < key(b); });
  if (static_cast<int>(pairs.size()) > budget) pairs.resize(static_cast<size_t>(budget));
  return pairs;
}

// A lane's weight that makes a detour worth taking: ten times the agent's largest weight on a
// position per step (the stage Q, or the terminal Q spread over the horizon).
double detour_weight(const Game& game, int agent) {
  const Agent& a = game.agents[static_cast<size_t>(agent)];
  double w = 0.0;
  for (int p : a.dynamics->position_indices()) {
    if (a.cost.Q.size()) w = std::max(w, a.cost.Q(p, p));
    if (a.cost.Q_terminal.size()) w = std::max(w, a.cost.Q_terminal(p, p) / game.horizon);
  }
  return 10.0 * (w > 0 ? w : a.cost.R.diagonal().maxCoeff());
}

struct Detour {
  int step;
  Eigen::Vector2d shift;
};

// Agent i's solo optimum along a lane from its start through its solo path moved by the detours'
// shifts to its goal (its solo path's end when it has no goal position).
Mat detoured_optimum(const Game& game, int agent, const Trajectory& solo, std::vector<Detour> detours,
                     const AltroOptions& options) {
  std::sort(detours.begin(), detours.end(), [](const Detour& a, const Detour& b) { return a.step < b.step; });
  std::vector<Eigen::Vector2d> points{planar(game, solo, agent, 0)};
  for (size_t d = 0; d < detours.size(); ++d) {
    Eigen::Vector2d shift = detours[d].shift;
    while (d + 1 < detours.size() && detours[d + 1].step == detours[d].step) shift += detours[++d].shift;
    points.push_back(planar(game, solo, agent, detours[d].step) + shift);
  }
  const Agent& a = game.agents[static_cast<size_t>(agent)];
  if (has_goal_position(a)) {
    const Vec goal = a.cost.reference.col(a.cost.reference.cols() - 1);
    const auto& pos = a.dynamics->position_indices();
    points.emplace_back(goal(pos[0]), goal(pos[1]));
  } else {
    points.push_back(planar(game, solo, agent, game.horizon));
  }
  // The agent alone (its own cost and bounds: what its solo optimum reads), not a copy of a crowd.
  Game lane = subgame(game, {agent});
  Lane l;
  l.points.resize(2, static_cast<Eigen::Index>(points.size()));
  for (size_t p = 0; p < points.size(); ++p) l.points.col(static_cast<Eigen::Index>(p)) = points[p];
  l.weight = detour_weight(game, agent);
  lane.agents[0].cost.lanes.push_back(l);
  return solo_optimum(lane, 0, options);
}

std::string side_text(const Game& game, const PairPassing& p, int sign) {
  const std::string& a = game.agents[static_cast<size_t>(p.i)].name;
  const std::string& b = game.agents[static_cast<size_t>(p.j)].name;
  return b + " on " + a + (sign > 0 ? "'s left" : "'s right");
}

// The sign choices of the mode starts: all 2^P when that is at most `budget`, else `budget`
// distinct seeded draws.
std::vector<std::vector<int>> side_choices(int pairs, int budget, unsigned seed) {
  std::vector<std::vector<int>> out;
  if (pairs == 0 || budget <= 0) return out;
  auto signs_of = [pairs](unsigned long long bits) {
    std::vector<int> s(static_cast<size_t>(pairs));
    for (int p = 0; p < pairs; ++p) s[static_cast<size_t>(p)] = (bits >> p) & 1ULL ? 1 : -1;
    return s;
  };
  if (pairs < 20 && (1LL << pairs) <= budget) {
    for (unsigned long long b = 0; b < (1ULL << pairs); ++b) out.push_back(signs_of(b));
    return out;
  }
  std::mt19937 rng(seed);
  std::set<std::vector<int>> seen;
  for (int tries = 0; static_cast<int>(out.size()) < budget && tries < 50 * budget; ++tries) {
    std::vector<int> s(static_cast<size_t>(pairs));
    for (int& x : s) x = (rng() & 1U) ? 1 : -1;
    if (seen.insert(s).second) out.push_back(s);
  }
  return out;
}

// The mode starts: for each choice of sides for the pairs that come close along the solo paths,
// every agent in such a pair along its detour (see structured_starts).
void add_mode_starts(const Game& game, const SearchOptions& options, const Mat& solo_U, int budget,
                     const AltroOptions& alone, std::vector<StartCandidate>& starts) {
  const EquilibriumOptions& so = options.solve;
  const auto uoff = game.control_offsets();
  Trajectory solo;
  solo.U = solo_U;
  make_agent_cost_ocp(game, 0).rollout(solo.U, solo.X);
  const auto ranges = pair_ranges(game);
  const InteractionMode close = interaction_mode(game, solo, so.decomposition_margin);
  // More pairs than starts (a crowd): a random choice of every pair's side would change them all at
  // once, far from any equilibrium; flipped_starts changes one pair of a found one instead.
  if (static_cast<int>(close.pairs.size()) > budget) return;
  const auto choices = side_choices(static_cast<int>(close.pairs.size()), budget, options.seed);
  struct Job {
    size_t choice;
    int agent;
    std::vector<Detour> detours;
  };
  std::vector<Job> jobs;
  for (size_t c = 0; c < choices.size(); ++c) {
    std::map<int, std::vector<Detour>> per_agent;
    for (size_t p = 0; p < close.pairs.size(); ++p) {
      const PairPassing& pp = close.pairs[p];
      const int k = pp.closest_step;
      // j on i's left (sign +1): i moves to its right, j to i's left.
      const Eigen::Vector2d left =
          left_of_motion(game, solo, pp.i, k, planar(game, solo, pp.j, k) - planar(game, solo, pp.i, k));
      // Half the range each: at the closest approach the pair is at the edge of its range, on
      // the chosen sides (a full range each made the symmetric head-on pair slide back to the
      // saddle between them: the goals pulled harder than the term that no longer acted).
      const double half = 0.5 * ranges.at({pp.i, pp.j});
      const double sign = choices[c][p];
      per_agent[pp.i].push_back({k, -sign * half * left});
      per_agent[pp.j].push_back({k, sign * half * left});
    }
    for (auto& [agent, detours] : per_agent) jobs.push_back({c, agent, std::move(detours)});
  }
  std::vector<Mat> detoured(jobs.size());
  run_parallel(static_cast<int>(jobs.size()), [&](int n) {
    const Job& j = jobs[static_cast<size_t>(n)];
    detoured[static_cast<size_t>(n)] = detoured_optimum(game, j.agent, solo, j.detours, alone);
  });
  std::vector<Mat> mode_U(choices.size(), solo_U);
  for (size_t n = 0; n < jobs.size(); ++n)
    if (detoured[n].allFinite())
      mode_U[jobs[n].choice].middleRows(uoff[static_cast<size_t>(jobs[n].agent)], detoured[n].rows()) = detoured[n];
  for (size_t c = 0; c < choices.size(); ++c) {
    std::string text;
    for (size_t p = 0; p < close.pairs.size(); ++p)
      text += (p ? "; " : "") + side_text(game, close.pairs[p], choices[c][p]);
    add_tie_breaking(so, mode_U[c]);
    starts.push_back({"mode", "seeded: " + text, mode_U[c]});
  }
}

}  // namespace

std::vector<StartCandidate> flipped_starts(const Game& game, const SearchOptions& options, const Trajectory& base,
                                           const std::string& base_name, int budget) {
  std::vector<StartCandidate> out;
  if (budget <= 0) return out;
  const auto ranges = pair_ranges(game);
  const std::vector<PairPassing> close = ranked_pairs(
      game, options, base, budget, [](const PairPassing& p) { return p.side != 0; },
      [](const PairPassing& p) { return p.closest_distance; });
  const AltroOptions alone = without_progress(options.solve.solver);
  // Each pair's two agents along their paths on the base, moved across each other at the closest
  // approach: j from i's left (at distance d) to its right at the pair's range, each by half.
  std::vector<Mat> moved(2 * close.size());
  run_parallel(static_cast<int>(moved.size()), [&](int n) {
    const PairPassing& pp = close[static_cast<size_t>(n / 2)];
    const int k = pp.closest_step;
    const Eigen::Vector2d left = left_of_motion(game, base, pp.i, k, Eigen::Vector2d::UnitX());
    const double across = 0.5 * (pp.closest_distance + ranges.at({pp.i, pp.j}));
    const int agent = n % 2 ? pp.j : pp.i;
    const double toward = (n % 2 ? -1.0 : 1.0) * pp.side;  // j to the other side of i, i away from it
    moved[static_cast<size_t>(n)] = detoured_optimum(game, agent, base, {{k, toward * across * left}}, alone);
  });
  const auto uoff = game.control_offsets();
  for (size_t p = 0; p < close.size(); ++p) {
    Mat U = base.U;
    for (int side = 0; side < 2; ++side) {
      const int agent = side ? close[p].j : close[p].i;
      const Mat& m = moved[2 * p + static_cast<size_t>(side)];
      if (m.allFinite()) U.middleRows(uoff[static_cast<size_t>(agent)], m.rows()) = m;
    }
    PairPassing flipped = close[p];
    flipped.side = -flipped.side;
    out.push_back({"mode", "flipped from " + base_name + ": " + side_text(game, flipped, flipped.side), U});
  }
  return out;
}

namespace {

// A weight that makes a reference worth following against the agent's own terms: ten times the
// largest of its state, control and lane weights (a car's speed and lane terms, not only its
// position weights, which may be zero).
double tracking_weight(const Game& game, int agent) {
  const OwnCost& c = game.agents[static_cast<size_t>(agent)].cost;
  double w = 0.0;
  if (c.Q.size()) w = std::max(w, c.Q.diagonal().maxCoeff());
  if (c.Q_terminal.size()) w = std::max(w, c.Q_terminal.diagonal().maxCoeff() / game.horizon);
  if (c.R.size()) w = std::max(w, c.R.diagonal().maxCoeff());
  for (const Lane& l : c.lanes) w = std::max(w, l.weight);
  return 10.0 * (w > 0 ? w : 1.0);
}

// Agent i's solo optimum tracking its own path on `base` `delay` steps late (its first position
// held meanwhile), the rest of its cost kept.
Mat delayed_optimum(const Game& game, int agent, const Trajectory& base, int delay, const AltroOptions& options) {
  Game alone = subgame(game, {agent});
  Agent& a = alone.agents[0];
  const auto& pos = a.dynamics->position_indices();
  const int n = a.dynamics->state_dim(), T = game.horizon;
  Mat reference(n, T + 1);
  for (int k = 0; k <= T; ++k) {
    reference.col(k) = a.cost.reference.size() == 0                 ? Vec::Zero(n)
                       : a.cost.reference.cols() == 1                ? Vec(a.cost.reference.col(0))
                                                                     : Vec(a.cost.reference.col(k));
    const Eigen::Vector2d p = planar(game, base, agent, std::max(0, k - delay));
    reference(pos[0], k) = p.x();
    reference(pos[1], k) = p.y();
  }
  a.cost.reference = reference;
  const double w = tracking_weight(game, agent);
  if (a.cost.Q.size() == 0) a.cost.Q = Mat::Zero(n, n);
  if (a.cost.Q_terminal.size() == 0) a.cost.Q_terminal = Mat::Zero(n, n);
  for (int p : {pos[0], pos[1]}) {
    a.cost.Q(p, p) = std::max(a.cost.Q(p, p), w);
    a.cost.Q_terminal(p, p) = std::max(a.cost.Q_terminal(p, p), w);
  }
  return solo_optimum(alone, 0, options);
}

}  // namespace

std::vector<StartCandidate> delayed_starts(const Game& game, const SearchOptions& options, const Trajectory& base,
                                           const std::string& base_name, int budget) {
  std::vector<StartCandidate> out;
  if (budget <= 0) return out;
  // The closest calls first: the pairs that reach their crossing point nearest in time.
  auto gap = [](const PairPassing& p) { return std::abs(p.crossing_i - p.crossing_j); };
  const std::vector<PairPassing> crossing =
      ranked_pairs(game, options, base, budget, [](const PairPassing& p) { return p.first >= 0; }, gap);
  const AltroOptions alone = without_progress(options.solve.solver);
  // The first agent late by twice its lead, so that it reaches the crossing as far behind the
  // other as it was ahead (at least a step, at most half the horizon).
  std::vector<Mat> delayed(crossing.size());
  run_parallel(static_cast<int>(crossing.size()), [&](int n) {
    const PairPassing& p = crossing[static_cast<size_t>(n)];
    const int delay = std::clamp(static_cast<int>(std::ceil(2.0 * gap(p))), 1, std::max(1, game.horizon / 2));
    delayed[static_cast<size_t>(n)] = delayed_optimum(game, p.first, base, delay, alone);
  });
  const auto uoff = game.control_offsets();
  for (size_t n = 0; n < crossing.size(); ++n) {
    const PairPassing& p = crossing[n];
    if (!delayed[n].allFinite()) continue;
    Mat U = base.U;
    U.middleRows(uoff[static_cast<size_t>(p.first)], delayed[n].rows()) = delayed[n];
    const int second = p.first == p.i ? p.j : p.i;
    out.push_back({"order", "delayed from " + base_name + ": " + game.agents[static_cast<size_t>(second)].name +
                                " before " + game.agents[static_cast<size_t>(p.first)].name,
                   U});
  }
  return out;
}

std::vector<StartCandidate> structured_starts(const Game& game, const SearchOptions& options, int budget) {
  const EquilibriumOptions& so = options.solve;
  const int N = game.num_agents();
  std::vector<StartCandidate> starts;
  Mat zero = Mat::Zero(game.joint_control_dim(), game.horizon);
  add_tie_breaking(so, zero);
  starts.push_back({"zero", "zero controls (the default cold start of a small game)", zero});

  // Solo optima, side by side.
  const AltroOptions alone = without_progress(so.solver);
  std::vector<Mat> own(static_cast<size_t>(N));
  run_parallel(N, [&](int i) { own[static_cast<size_t>(i)] = solo_optimum(game, i, alone); });
  const auto uoff = game.control_offsets();
  Mat solo_U = Mat::Zero(game.joint_control_dim(), game.horizon);
  for (int i = 0; i < N; ++i)
    solo_U.middleRows(uoff[static_cast<size_t>(i)], own[static_cast<size_t>(i)].rows()) = own[static_cast<size_t>(i)];
  if (!solo_U.allFinite()) return starts;  // a solo solve blew up: no solo-based starts
  Mat solo_start = solo_U;
  add_tie_breaking(so, solo_start);
  starts.push_back({"solo", "every agent's solo optimum", solo_start});

  add_mode_starts(game, options, solo_U, budget, alone, starts);
  return starts;
}

namespace {

// Systematic resampling of `count` distinct indices by weight; a heavy sample that draws several
// picks is taken once, and the rest are filled by weight, heaviest first.
std::vector<size_t> resample(const std::vector<double>& w, int count, std::mt19937& rng) {
  std::vector<size_t> picks;
  const double total = std::accumulate(w.begin(), w.end(), 0.0);
  if (!(total > 0) || count <= 0) return picks;
  std::vector<bool> taken(w.size(), false);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double step = total / count;
  double target = u01(rng) * step, acc = 0.0;
  for (size_t s = 0; s < w.size() && static_cast<int>(picks.size()) < count; ++s) {
    acc += w[s];
    if (acc >= target) {
      taken[s] = true;
      picks.push_back(s);
      while (target <= acc) target += step;
    }
  }
  std::vector<size_t> order(w.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return w[a] > w[b]; });
  for (size_t s : order)
    if (static_cast<int>(picks.size()) < count && !taken[s]) picks.push_back(s);
  return picks;
}

}  // namespace

namespace {

// For every agent, the agents that come within their pair term's range plus the margin of it
// on t, itself included: a sample's perturbation stays among them.
std::vector<std::vector<int>> neighbourhoods(const Game& game, const Trajectory& t, double margin) {
  std::vector<std::vector<int>> near(static_cast<size_t>(game.num_agents()));
  for (int i = 0; i < game.num_agents(); ++i) near[static_cast<size_t>(i)].push_back(i);
  for (const PairPassing& p : interaction_mode(game, t, margin).pairs) {
    near[static_cast<size_t>(p.i)].push_back(p.j);
    near[static_cast<size_t>(p.j)].push_back(p.i);
  }
  return near;
}

}  // namespace

std::vector<StartCandidate> sampled_starts(const Game& game, const Ocp* joint,
                                           const std::vector<StartCandidate>& around, int count,
                                           const SearchOptions& options, int round) {
  std::vector<StartCandidate> out;
  if (count <= 0 || around.empty()) return out;
  std::vector<Ocp> agent_costs_ocp;
  if (!joint)
    for (int i = 0; i < game.num_agents(); ++i) agent_costs_ocp.push_back(make_agent_cost_ocp(game, i));
  auto roll = [&](Trajectory& t) {
    if (joint) joint->rollout(t.U, t.X);
    else agent_costs_ocp[0].rollout(t.U, t.X);
  };
  auto merit = [&](Trajectory& t, double& violation) {
    roll(t);
    if (joint) {
      violation = joint->max_violation(t);
      return joint->total_cost(t);
    }
    violation = 0.0;
    double sum = 0.0;
    for (const Ocp& o : agent_costs_ocp) sum += o.total_cost(t);
    return sum;
  };
  // One scale for all: the largest root-mean-square control among the bases (the solo optima's,
  // typically; the zero start's is only its tie-breaking noise), 1 when they are all zero.
  double control_scale = 0.0;
  std::vector<std::vector<std::vector<int>>> near;
  for (const StartCandidate& c : around) {
    control_scale = std::max(control_scale, std::sqrt(c.U.squaredNorm() / std::max<Eigen::Index>(1, c.U.size())));
    Trajectory t;
    t.U = c.U;
    roll(t);
    near.push_back(neighbourhoods(game, t, options.mode_margin));
  }
  if (!(control_scale > 0)) control_scale = 1.0;
  const double sigma = options.sample_spread * control_scale;
  const auto uoff = game.control_offsets();
  // Smooth perturbations: per control row an offset, a ramp and a half sine over the horizon, so
  // that a sample moves its paths (white noise on controls would average out). A sample moves
  // one agent and its neighbours on the base (in a small game everyone; in a crowd, one place):
  // the others stay where they were, at an equilibrium once one is found.
  std::mt19937 rng(options.seed + 7919U + 104729U * static_cast<unsigned>(round));
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_int_distribution<int> pick(0, game.num_agents() - 1);
  std::vector<StartCandidate> samples;
  std::vector<double> value, violation;
  const int pool = count * std::max(1, options.particles);
  for (int s = 0; s < pool; ++s) {
    const size_t b = static_cast<size_t>(s) % around.size();
    const StartCandidate& base = around[b];
    Trajectory t;
    t.U = base.U;
    const int T = static_cast<int>(t.U.cols());
    for (int agent : near[b][static_cast<size_t>(pick(rng))]) {
      const int m = game.agents[static_cast<size_t>(agent)].dynamics->control_dim();
      for (int r = uoff[static_cast<size_t>(agent)]; r < uoff[static_cast<size_t>(agent)] + m; ++r) {
        const double a = sigma * n01(rng), b2 = sigma * n01(rng), c = sigma * n01(rng);
        for (int k = 0; k < T; ++k) {
          const double f = (k + 0.5) / T;
          t.U(r, k) += a + b2 * (2 * f - 1) + c * std::sin(M_PI * f);
        }
      }
    }
    double v = 0.0;
    const double m = merit(t, v);
    if (!std::isfinite(m) || !t.U.allFinite()) continue;
    samples.push_back({"sample", "a sample around " + (base.kind == "equilibrium" ? base.description : base.kind) +
                                     " (merit " + std::to_string(m) + ")",
                       t.U});
    value.push_back(m);
    violation.push_back(v);
  }
  if (samples.empty()) return out;
  // Weights toward low potential and feasibility (a violation of 0.1 m costs a factor e).
  const double best = *std::min_element(value.begin(), value.end());
  const double scale = std::max(options.temperature * std::abs(best), 1e-12);
  std::vector<double> w(samples.size());
  for (size_t s = 0; s < samples.size(); ++s) w[s] = std::exp(-(value[s] - best) / scale - violation[s] / 0.1);
  for (size_t s : resample(w, count, rng)) out.push_back(std::move(samples[s]));
  return out;
}

}  // namespace gameplan::detail
