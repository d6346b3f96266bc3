#include "gameplan/fit/pedestrians.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <limits>
#include <cmath>
#include <map>
#include <set>

#include "gameplan/mpc/crowd.hpp"
#include "gameplan/search.hpp"

namespace gameplan {

namespace {

struct ModelNumber {
  const char* path;
  double PedestrianModel::*member;
  double lower;  // the smallest value the model takes
};

const std::vector<ModelNumber>& model_numbers() {
  static const std::vector<ModelNumber> numbers = {
      {"pedestrian_model.weights.path", &PedestrianModel::path, 0.0},
      {"pedestrian_model.weights.velocity", &PedestrianModel::velocity, 0.0},
      {"pedestrian_model.weights.terminal", &PedestrianModel::terminal, 0.0},
      {"pedestrian_model.weights.acceleration", &PedestrianModel::acceleration, 1e-9},
      {"pedestrian_model.interaction.coefficient", &PedestrianModel::coefficient, 0.0},
      {"pedestrian_model.interaction.range", &PedestrianModel::range, 0.05},
      {"pedestrian_model.groups.distance", &PedestrianModel::group_distance, 0.0},
      {"pedestrian_model.groups.speed_difference", &PedestrianModel::group_speed_difference, 0.0},
  };
  return numbers;
}

const ModelNumber& model_number(const std::string& path) {
  for (const auto& n : model_numbers())
    if (path == n.path) return n;
  std::string known;
  for (const auto& n : model_numbers()) known += std::string(known.empty() ? "" : ", ") + n.path;
  throw ScenarioError("pedestrian model: no number '" + path + "' (the model has: " + known + ")");
}

/// The last observed position and velocity (from the last two positions; 0 without them).
void start_of(const Mat& P, int observe, double dt, Eigen::Vector2d& p0, Eigen::Vector2d& v0) {
  p0 = P.col(observe - 1);
  v0.setZero();
  if (observe >= 2 && P.col(observe - 2).allFinite()) v0 = (p0 - P.col(observe - 2)) / dt;
}

/// Close and moving alike at the last observation: a group, no proximity cost between them.
bool walking_together(const PedestrianModel& m, const Eigen::Vector2d& pa, const Eigen::Vector2d& va,
                      const Eigen::Vector2d& pb, const Eigen::Vector2d& vb) {
  return (pa - pb).norm() < m.group_distance && (va - vb).norm() < m.group_speed_difference;
}

}  // namespace

const std::vector<std::string>& PedestrianModel::paths() {
  static const std::vector<std::string> p = [] {
    std::vector<std::string> out;
    for (const auto& n : model_numbers()) out.push_back(n.path);
    return out;
  }();
  return p;
}

const std::vector<std::string>& PedestrianModel::fitted_by_default() {
  static const std::vector<std::string> p = {"pedestrian_model.weights.path", "pedestrian_model.weights.velocity",
                                             "pedestrian_model.weights.terminal",
                                             "pedestrian_model.interaction.coefficient",
                                             "pedestrian_model.interaction.range"};
  return p;
}

double PedestrianModel::get(const std::string& path) const { return this->*model_number(path).member; }

void PedestrianModel::set(const std::string& path, double value) { this->*model_number(path).member = value; }

PedestrianModel parse_pedestrian_model(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ScenarioError(source + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  const auto fail = [&](const YAML::Node& n, const std::string& key, const std::string& what) {
    const std::string line = n.IsDefined() && n.Mark().line >= 0 ? ":" + std::to_string(n.Mark().line + 1) : "";
    throw ScenarioError(source + line + ": " + key + ": " + what);
  };
  if (!root.IsMap() || !root["pedestrian_model"].IsMap())
    fail(root, "pedestrian_model", "expected a mapping (a pedestrian model file: gameplan fit --tracks writes one)");
  for (const auto& kv : root)
    if (kv.first.as<std::string>() != "pedestrian_model" && kv.first.as<std::string>() != "fit")
      fail(kv.first, kv.first.as<std::string>(), "unknown key (allowed: pedestrian_model, fit)");
  PedestrianModel m;
  const YAML::Node pm = root["pedestrian_model"];
  std::set<std::string> sections;
  for (const auto& n : model_numbers()) sections.insert(std::string(n.path).substr(17, std::string(n.path).find('.', 17) - 17));
  for (const auto& sec : pm) {
    const std::string name = sec.first.as<std::string>(), key = "pedestrian_model." + name;
    if (!sections.count(name)) fail(sec.first, key, "unknown key (allowed: groups, interaction, weights)");
    if (!sec.second.IsMap()) fail(sec.second, key, "expected a mapping");
    for (const auto& kv : sec.second) {
      const std::string path = key + "." + kv.first.as<std::string>();
      const ModelNumber* n = nullptr;
      for (const auto& c : model_numbers())
        if (path == c.path) n = &c;
      if (!n) fail(kv.first, path, "unknown key");
      double v = 0;
      try {
        v = kv.second.as<double>();
      } catch (const YAML::Exception&) {
        fail(kv.second, path, "expected a number");
      }
      if (!std::isfinite(v) || v < n->lower) fail(kv.second, path, fmt::format("must be a number >= {}", n->lower));
      m.*(n->member) = v;
    }
  }
  return m;
}

std::vector<std::string> model_fit_paths(const std::string& text, const std::string& source) {
  (void)parse_pedestrian_model(text, source);
  const YAML::Node fit = YAML::Load(text)["fit"];
  if (!fit.IsDefined()) return PedestrianModel::fitted_by_default();
  const YAML::Node list = fit["parameters"];
  if (!fit.IsMap() || !list.IsSequence())
    throw ScenarioError(source + ": fit: expected {parameters: [path, ...]}");
  std::vector<std::string> paths;
  for (const auto& p : list) {
    paths.push_back(p.as<std::string>());
    (void)model_number(paths.back());
  }
  return paths;
}

std::string default_pedestrian_model_text() {
  return R"(# gameplan's pedestrian model: each pedestrian a planar double integrator that prefers to go on
# as it went (it tracks the constant-velocity path from its last observed position and velocity)
# and pays the paper's proximity cost 1{d < d_m} (d - d_m)^2 for every other pedestrian near it,
# the same coefficient for all (an exact potential game). Only the weights' ratios matter.
pedestrian_model:
  weights:
    path: 1.0          # 1/2 w |p_k - p_cv,k|^2 at every step: the constant-velocity path
    velocity: 1.0      # 1/2 w |v_k - v_0|^2 at every step and the end
    terminal: 1.0      # 1/2 w |p_T - p_cv,T|^2: the point the observed velocity reaches
    acceleration: 1.0  # 1/2 w |a_k|^2 (kept at 1: the scale)
  interaction:
    coefficient: 10.0  # c: each pedestrian's weight on its proximity cost to each other one
    range: 1.0         # d_m (m)
  groups:
    distance: 1.5          # closer than this (m) at the last observation ...
    speed_difference: 0.5  # ... and moving alike (m/s): walking together, no proximity cost
fit:
  parameters: [pedestrian_model.weights.path, pedestrian_model.weights.velocity, pedestrian_model.weights.terminal,
               pedestrian_model.interaction.coefficient, pedestrian_model.interaction.range]
)";
}

Mat pedestrian_reference(const Eigen::Vector2d& p0, const Eigen::Vector2d& v0, int predict, double dt) {
  Mat r(4, predict + 1);
  for (int k = 0; k <= predict; ++k) r.col(k) << p0 + k * dt * v0, v0;
  return r;
}

Agent pedestrian_agent(const PedestrianModel& m, const std::string& name, const Eigen::Vector2d& p0,
                       const Eigen::Vector2d& v0, int predict, double dt) {
  Mat A = Mat::Identity(4, 4), B = Mat::Zero(4, 2);
  A(0, 2) = A(1, 3) = dt;
  B(0, 0) = B(1, 1) = 0.5 * dt * dt;
  B(2, 0) = B(3, 1) = dt;
  Agent a;
  a.name = name;
  a.dynamics = std::make_shared<LinearDynamics>(A, B, std::vector<int>{0, 1});
  a.initial_state = (Vec(4) << p0, v0).finished();
  a.cost.Q = Vec((Vec(4) << m.path, m.path, m.velocity, m.velocity).finished()).asDiagonal();
  a.cost.Q_terminal = Vec((Vec(4) << m.terminal, m.terminal, m.velocity, m.velocity).finished()).asDiagonal();
  a.cost.R = m.acceleration * Mat::Identity(2, 2);
  a.cost.reference = pedestrian_reference(p0, v0, predict, dt);
  return a;
}

Game window_game(const PedestrianModel& m, const TrackWindow& w, int observe, int predict, double dt) {
  Game g;
  g.name = fmt::format("window at frame {}", w.first_frame);
  g.horizon = predict;
  g.dt = dt;
  std::vector<Eigen::Vector2d> p0s, v0s;
  for (size_t i = 0; i < w.pedestrians.size(); ++i) {
    Eigen::Vector2d p0, v0;
    start_of(w.positions[i], observe, dt, p0, v0);
    p0s.push_back(p0);
    v0s.push_back(v0);
    g.agents.push_back(pedestrian_agent(m, "p" + std::to_string(w.pedestrians[i]), p0, v0, predict, dt));
  }
  if (m.coefficient > 0)
    for (int i = 0; i < g.num_agents(); ++i)
      for (int j = i + 1; j < g.num_agents(); ++j) {
        const size_t a = static_cast<size_t>(i), b = static_cast<size_t>(j);
        if (walking_together(m, p0s[a], v0s[a], p0s[b], v0s[b])) continue;
        Interaction in;
        in.i = i;
        in.j = j;
        in.d_m = m.range;
        in.c_ij.assign(static_cast<size_t>(predict + 1), m.coefficient);
        in.c_ji = in.c_ij;
        g.interactions.push_back(std::move(in));
      }
  return g;
}

namespace {

using Clock = std::chrono::steady_clock;

/// Constant velocity from the last two observed positions: 2 x predict.
Mat constant_velocity(const Mat& P, int observe, int predict, double dt) {
  Eigen::Vector2d p0, v0;
  start_of(P, observe, dt, p0, v0);
  Mat out(2, predict);
  for (int k = 1; k <= predict; ++k) out.col(k - 1) = p0 + k * dt * v0;
  return out;
}

/// The social-force model gameplan mpc moves its people with, each heading on along its
/// observed velocity at its observed speed: 2 x predict per pedestrian.
std::vector<Mat> social_force(const TrackWindow& w, int observe, int predict, double dt) {
  std::vector<Walker> walkers;
  for (const Mat& P : w.positions) {
    Walker wk;
    Eigen::Vector2d p0, v0;
    start_of(P, observe, dt, p0, v0);
    wk.position = p0;
    wk.velocity = v0;
    wk.goal = p0 + v0 * dt * (predict + 100);
    wk.params.preferred_speed = v0.norm();
    wk.params.max_speed = std::max(1.5 * v0.norm(), 0.5);
    walkers.push_back(wk);
  }
  std::vector<Mat> out(walkers.size(), Mat(2, predict));
  constexpr int kSubsteps = 4;
  for (int k = 0; k < predict; ++k) {
    for (int s = 0; s < kSubsteps; ++s) social_force_step(walkers, {}, dt / kSubsteps);
    for (size_t i = 0; i < walkers.size(); ++i) out[i].col(k) = walkers[i].position;
  }
  return out;
}

/// Whether two pedestrians come within 1 m of each other during the prediction (the truth).
int close_pairs(const TrackWindow& w, int observe, int predict) {
  int pairs = 0;
  for (size_t a = 0; a < w.positions.size(); ++a)
    for (size_t b = a + 1; b < w.positions.size(); ++b)
      for (int k = observe; k < observe + predict; ++k) {
        const Eigen::Vector2d d = w.positions[a].col(k) - w.positions[b].col(k);
        if (d.allFinite() && d.norm() < 1.0) {
          ++pairs;
          break;
        }
      }
  return pairs;
}

void score(PredictionScores& s, const Mat& predicted, const Mat& truth) {
  const Mat e = predicted - truth;
  double sum = 0.0;
  for (int k = 0; k < e.cols(); ++k) sum += e.col(k).norm();
  s.ade += sum / static_cast<double>(e.cols());
  s.fde += e.col(e.cols() - 1).norm();
  ++s.pedestrians;
}

/// The best of several predictions, as the field scores multimodal predictors: the lowest
/// ADE and the lowest FDE over them (each its own minimum).
void score_best(PredictionScores& s, const std::vector<Mat>& candidates, const Mat& truth) {
  double ade = std::numeric_limits<double>::infinity(), fde = ade;
  for (const Mat& c : candidates) {
    const Mat e = c - truth;
    double sum = 0.0;
    for (int k = 0; k < e.cols(); ++k) sum += e.col(k).norm();
    ade = std::min(ade, sum / static_cast<double>(e.cols()));
    fde = std::min(fde, e.col(e.cols() - 1).norm());
  }
  s.ade += ade;
  s.fde += fde;
  ++s.pedestrians;
}

void finish(PredictionScores& s) {
  if (s.pedestrians > 0) {
    s.ade /= s.pedestrians;
    s.fde /= s.pedestrians;
  }
}

}  // namespace

/// The solve's start for a window: every pedestrian braking to rest over the horizon. Constant
/// velocity (zero controls) is the optimum of a pedestrian alone, with cost exactly 0: a start
/// there gives the solver no scale to measure its stationarity against (the cost's round-off
/// divided by round-off; measured: 42 of 45 Hotel windows stalled without interactions).
Mat window_start(const Game& g) {
  Mat U(g.joint_control_dim(), g.horizon);
  const std::vector<int> uoff = g.control_offsets();
  for (int i = 0; i < g.num_agents(); ++i) {
    const Vec& x0 = g.agents[static_cast<size_t>(i)].initial_state;
    for (int k = 0; k < g.horizon; ++k) U.block(uoff[static_cast<size_t>(i)], k, 2, 1) = -x0.tail(2) / (g.horizon * g.dt);
  }
  return U;
}

EquilibriumOptions window_solve_options(EquilibriumOptions solve) {
  solve.certify = false;
  solve.fallback_starts = 0;
  solve.method = EquilibriumMethod::Potential;
  // A window's optimum is often constant velocity itself, where every cost term vanishes: the
  // stationarity's terms are round-off there (of positions metres from the origin), measured
  // against a floor of 1e-6 of the braking start's cost instead of against themselves.
  // Measured on every 10th Hotel window: without interactions 42 of 45 stalled from the
  // perturbed zero start; from the braking start 35 with the floor 1e-9 (the receding-horizon
  // loop's), none with 1e-6; with the default model 23 and none.
  if (solve.solver.inner.gradient_floor == 0.0) solve.solver.inner.gradient_floor = 1e-6;
  return solve;
}

namespace {

/// The pedestrians of a window, by index, as a window of their own.
TrackWindow sub_window(const TrackWindow& w, const std::vector<int>& members) {
  TrackWindow s;
  s.first_frame = w.first_frame;
  for (int i : members) {
    s.pedestrians.push_back(w.pedestrians[static_cast<size_t>(i)]);
    s.positions.push_back(w.positions[static_cast<size_t>(i)]);
    s.scored.push_back(w.scored[static_cast<size_t>(i)]);
  }
  return s;
}

/// Union-find's root of i.
int root(std::vector<int>& parent, int i) {
  while (parent[static_cast<size_t>(i)] != i) i = parent[static_cast<size_t>(i)] = parent[static_cast<size_t>(parent[static_cast<size_t>(i)])];
  return i;
}

/// Whether two paths (2 x steps each) come within `distance` at a common step.
bool come_within(const Mat& a, const Mat& b, double distance) {
  for (Eigen::Index k = 0; k < a.cols(); ++k)
    if ((a.col(k) - b.col(k)).norm() < distance) return true;
  return false;
}

/// Each final component's further equilibria (the search's, lowest potential first, up to
/// best_of in all with the first): other ways its pedestrians may pass each other.
void add_alternatives(const PedestrianModel& m, const TrackWindow& w, int observe, int predict, double dt,
                      const EquilibriumOptions& solve, int best_of, std::vector<int>& parent, WindowPrediction& out) {
  const int n = static_cast<int>(w.pedestrians.size());
  std::map<int, std::vector<int>> components;
  for (int i = 0; i < n; ++i) components[root(parent, i)].push_back(i);
  for (const auto& [r, members] : components) {
    if (members.size() < 2) continue;
    const Game g = window_game(m, sub_window(w, members), observe, predict, dt);
    SearchOptions so;
    so.solve = solve;
    so.solve.initial_controls.resize(0, 0);
    so.starts = 2 * best_of;
    so.jobs = 1;
    SearchResult found;
    try {
      found = search_equilibria(g, so);
    } catch (const std::invalid_argument&) {
      continue;
    }
    out.solves += found.solved;
    const std::vector<int> xoff = g.state_offsets();
    for (const FoundEquilibrium& e : found.equilibria) {
      const Mat& X = e.result.trajectory.X;
      bool known = true;  // the first answer again (or another already kept)
      for (size_t q = 0; q < members.size() && known; ++q) {
        const Mat p = X.block(xoff[q], 1, 2, predict);
        const size_t i = static_cast<size_t>(members[q]);
        bool same = (p - out.positions[i]).cwiseAbs().maxCoeff() < so.duplicate_tolerance;
        for (const Mat& alt : out.alternatives[i]) same = same || (p - alt).cwiseAbs().maxCoeff() < so.duplicate_tolerance;
        known = same;
      }
      if (known) continue;
      if (static_cast<int>(out.alternatives[static_cast<size_t>(members.front())].size()) + 1 >= best_of) break;
      for (size_t q = 0; q < members.size(); ++q)
        out.alternatives[static_cast<size_t>(members[q])].push_back(X.block(xoff[q], 1, 2, predict));
    }
  }
}

}  // namespace

WindowPrediction predict_window(const PedestrianModel& m, const TrackWindow& w, int observe, int predict, double dt,
                                const EquilibriumOptions& options, int best_of) {
  const auto t0 = Clock::now();
  const EquilibriumOptions solve = window_solve_options(options);
  const int n = static_cast<int>(w.pedestrians.size());
  WindowPrediction out;
  std::vector<Eigen::Vector2d> p0(static_cast<size_t>(n)), v0(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    start_of(w.positions[static_cast<size_t>(i)], observe, dt, p0[static_cast<size_t>(i)], v0[static_cast<size_t>(i)]);
    out.positions.push_back(constant_velocity(w.positions[static_cast<size_t>(i)], observe, predict, dt));
  }
  // Pairs that pay each other's proximity: not a group, and the coefficient positive.
  const auto interacting = [&](int a, int b) {
    return m.coefficient > 0 && !walking_together(m, p0[static_cast<size_t>(a)], v0[static_cast<size_t>(a)],
                                                  p0[static_cast<size_t>(b)], v0[static_cast<size_t>(b)]);
  };
  // Alone, a pedestrian's equilibrium is its constant-velocity path (every cost term 0). Pairs
  // whose constant-velocity paths come within the range start in one component; the merges
  // below catch the rest. (A margin of 1 m beyond the range gave the same answers on Univ at
  // 3x the median time per window: larger components solved from the start.)
  std::vector<int> parent(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) parent[static_cast<size_t>(i)] = i;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      if (interacting(a, b) && come_within(out.positions[static_cast<size_t>(a)], out.positions[static_cast<size_t>(b)], m.range))
        parent[static_cast<size_t>(root(parent, a))] = root(parent, b);
  std::vector<char> dirty(static_cast<size_t>(n), 1);  // per root: to be solved
  out.ok = true;
  for (int round = 0; round <= n; ++round) {
    std::map<int, std::vector<int>> components;
    for (int i = 0; i < n; ++i) components[root(parent, i)].push_back(i);
    out.components = static_cast<int>(components.size());
    for (const auto& [r, members] : components) {
      if (!dirty[static_cast<size_t>(r)] || members.size() < 2) continue;
      dirty[static_cast<size_t>(r)] = 0;
      const Game g = window_game(m, sub_window(w, members), observe, predict, dt);
      EquilibriumResult eq;
      bool converged = false;
      try {
        EquilibriumOptions so = solve;
        so.initial_controls = window_start(g);
        eq = solve_equilibrium(g, so);
        converged = eq.status == SolveStatus::Converged;
      } catch (const std::invalid_argument&) {
      }
      ++out.solves;
      out.largest = std::max(out.largest, static_cast<int>(members.size()));
      if (!converged) {
        out.ok = false;
        continue;
      }
      const std::vector<int> xoff = g.state_offsets();
      for (size_t q = 0; q < members.size(); ++q)
        out.positions[static_cast<size_t>(members[q])] = eq.trajectory.X.block(xoff[q], 1, 2, predict);
    }
    // Two components whose answers come within the range are one game: merged and solved again.
    bool merged = false;
    for (int a = 0; a < n; ++a)
      for (int b = a + 1; b < n; ++b)
        if (root(parent, a) != root(parent, b) && interacting(a, b) &&
            come_within(out.positions[static_cast<size_t>(a)], out.positions[static_cast<size_t>(b)], m.range)) {
          parent[static_cast<size_t>(root(parent, a))] = root(parent, b);
          dirty[static_cast<size_t>(root(parent, b))] = 1;
          merged = true;
        }
    if (!merged || !out.ok) break;
  }
  out.alternatives.assign(static_cast<size_t>(n), {});
  if (best_of > 1 && out.ok) add_alternatives(m, w, observe, predict, dt, solve, best_of, parent, out);
  out.time_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return out;
}

PredictionReport predict_tracks(const PedestrianModel& model, const std::vector<Tracks>& scenes,
                                const PredictOptions& o) {
  PredictionReport r;
  std::vector<std::pair<const Tracks*, std::vector<TrackWindow>>> all;
  int total = 0;
  for (const Tracks& t : scenes) {
    std::vector<TrackWindow> ws = track_windows(t, o.observe, o.predict);
    std::vector<TrackWindow> kept;
    for (size_t i = 0; i < ws.size(); i += static_cast<size_t>(std::max(o.stride, 1))) kept.push_back(std::move(ws[i]));
    total += static_cast<int>(kept.size());
    all.emplace_back(&t, std::move(kept));
  }
  int done = 0, best_pairs = -1;
  for (const auto& [scene, windows] : all) {
    for (const TrackWindow& w : windows) {
      const WindowPrediction wp = predict_window(model, w, o.observe, o.predict, scene->dt, o.solve, o.best_of);
      const bool ok = wp.ok;
      r.window_ms.push_back(wp.time_ms);
      r.failed += !ok;
      const std::vector<Mat> sf = social_force(w, o.observe, o.predict, scene->dt);
      const int pairs = close_pairs(w, o.observe, o.predict);
      PredictionReport::Example ex;
      bool counted = false;
      for (size_t i = 0; i < w.pedestrians.size(); ++i) {
        const Mat cv = constant_velocity(w.positions[i], o.observe, o.predict, scene->dt);
        Mat pred = cv;
        if (ok) pred = wp.positions[i];
        const Mat truth = w.positions[i].rightCols(o.predict);
        ex.observed.push_back(w.positions[i].leftCols(o.observe));
        ex.predicted.push_back(pred);
        ex.constant_velocity.push_back(cv);
        ex.truth.push_back(truth);
        if (!w.scored[i]) continue;
        counted = true;
        score(r.model, pred, truth);
        std::vector<Mat> candidates{pred};
        if (ok) candidates.insert(candidates.end(), wp.alternatives[i].begin(), wp.alternatives[i].end());
        score_best(r.best_of_k, candidates, truth);
        score(r.constant_velocity, cv, truth);
        score(r.social_force, sf[i], truth);
        if (pairs > 0) {
          score(r.model_interacting, pred, truth);
          score_best(r.best_of_k_interacting, candidates, truth);
          score(r.constant_velocity_interacting, cv, truth);
          score(r.social_force_interacting, sf[i], truth);
        }
      }
      if (counted) {
        ++r.model.windows;
        ++r.best_of_k.windows;
        ++r.constant_velocity.windows;
        ++r.social_force.windows;
        if (pairs > 0) {
          ++r.model_interacting.windows;
          ++r.best_of_k_interacting.windows;
          ++r.constant_velocity_interacting.windows;
          ++r.social_force_interacting.windows;
        }
      }
      if (pairs > best_pairs && ok) {
        best_pairs = pairs;
        ex.scene = scene->source;
        r.example = std::move(ex);
      }
      if (o.progress) o.progress(++done, total);
    }
  }
  r.best_of = o.best_of;
  for (PredictionScores* s : {&r.model, &r.constant_velocity, &r.social_force, &r.model_interacting,
                              &r.constant_velocity_interacting, &r.social_force_interacting, &r.best_of_k,
                              &r.best_of_k_interacting})
    finish(*s);
  return r;
}

FitResult fit_pedestrian_model(const NumberDocument& file, const std::vector<std::string>& paths,
                               const std::vector<Tracks>& scenes, const TrackFitOptions& o) {
  const PedestrianModel base = parse_pedestrian_model(file.text(), file.source());
  for (const auto& p : paths) (void)model_number(p);
  // The windows with the most pedestrians coming close first: the proximity's parameters are
  // seen only where people interact; then the rest, spread over the scenes.
  struct Candidate {
    const Tracks* scene;
    TrackWindow window;
    int pairs;
  };
  std::vector<Candidate> candidates;
  for (const Tracks& t : scenes)
    for (TrackWindow& w : track_windows(t, o.observe, o.predict))
      candidates.push_back({&t, std::move(w), 0});
  for (Candidate& c : candidates) c.pairs = close_pairs(c.window, o.observe, o.predict);
  std::stable_sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) { return a.pairs > b.pairs; });
  if (static_cast<int>(candidates.size()) > o.max_windows) {
    // Half the budget to the most interacting, half spread evenly over the rest.
    const size_t top = static_cast<size_t>(o.max_windows / 2), rest = candidates.size() - top;
    std::vector<Candidate> chosen(std::make_move_iterator(candidates.begin()),
                                  std::make_move_iterator(candidates.begin() + static_cast<long>(top)));
    const size_t more = static_cast<size_t>(o.max_windows) - top;
    for (size_t i = 0; i < more; ++i) chosen.push_back(std::move(candidates[top + i * rest / more]));
    candidates = std::move(chosen);
  }
  std::vector<FitCase> cases;
  Vec values(static_cast<Eigen::Index>(paths.size()));
  for (size_t p = 0; p < paths.size(); ++p) values(static_cast<Eigen::Index>(p)) = base.get(paths[p]);
  for (Candidate& c : candidates) {
    const auto window = std::make_shared<TrackWindow>(std::move(c.window));
    const double dt = c.scene->dt;
    const int observe = o.observe, predict = o.predict;
    const auto build = [base, paths, window, observe, predict, dt](const Vec& theta, bool checked) {
      PedestrianModel m = base;
      for (size_t p = 0; p < paths.size(); ++p) {
        const double v = theta(static_cast<Eigen::Index>(p));
        if (checked && !(v >= model_number(paths[p]).lower))
          throw ScenarioError(fmt::format("{}: {} is below its least value", paths[p], v));
        m.set(paths[p], v);
      }
      return window_game(m, *window, observe, predict, dt);
    };
    FitCase fc;
    fc.family.names = paths;
    fc.family.values = values;
    fc.family.game = [build](const Vec& theta) { return build(theta, true); };
    fc.family.unchecked_game = [build](const Vec& theta) { return build(theta, false); };
    fc.start = window_start(fc.family.game(values));
    for (size_t i = 0; i < window->pedestrians.size(); ++i) {
      if (!window->scored[i]) continue;
      for (int k = 1; k <= predict; ++k)
        for (int e = 0; e < 2; ++e)
          fc.observations.push_back({static_cast<int>(i), k, e, window->positions[i](e, observe - 1 + k)});
    }
    cases.push_back(std::move(fc));
  }
  if (cases.empty()) throw std::invalid_argument("fit --tracks: the scenes have no window of the protocol");
  FitOptions fo = o.fit;
  fo.solve = window_solve_options(fo.solve);
  fo.bounds.clear();
  for (const auto& p : paths) fo.bounds.push_back({model_number(p).lower, std::nan("")});
  fo.start_from_observations = false;  // the truth's future is what is fitted, not a start
  return fit_parameters(cases, fo);
}

}  // namespace gameplan
