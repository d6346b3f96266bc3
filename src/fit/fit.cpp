#include "gameplan/fit/fit.hpp"

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

#include "fit_internal.hpp"
#include "gameplan/fit/sensitivity.hpp"
#include "gameplan/solvers/altro.hpp"

namespace gameplan {

namespace fit_detail {

using Clock = std::chrono::steady_clock;

Evaluation evaluate_case(const ParameterizedGame& family, const Vec& theta, const std::vector<Observation>& obs,
                    const std::vector<int>& offsets, EquilibriumOptions solve, const Mat& warm) {
  Evaluation e;
  Game g;
  try {
    g = family.game(theta);
  } catch (const std::exception&) {
    return e;  // a theta the game refuses: a rejected trial
  }
  solve.initial_controls = warm;
  try {
    e.result = solve_equilibrium(g, solve);
  } catch (const std::invalid_argument&) {
    return e;
  }
  if (e.result.status != SolveStatus::Converged || !e.result.analysis.is_potential) return e;
  // One Newton step on the KKT conditions: the solve's 1e-7 to round-off, so that the
  // residuals of nearby trials differ by the parameters, not by where the solver stopped.
  try {
    e.result.trajectory = refine_equilibrium(g, e.result.trajectory, 1);
  } catch (const std::invalid_argument&) {
    return e;  // a degenerate KKT point: a rejected trial
  }
  e.residual.resize(static_cast<Eigen::Index>(obs.size()));
  for (size_t o = 0; o < obs.size(); ++o)
    e.residual(static_cast<Eigen::Index>(o)) =
        obs[o].value - e.result.trajectory.X(offsets[static_cast<size_t>(obs[o].agent)] + obs[o].entry, obs[o].step);
  e.cost = e.residual.squaredNorm();
  e.ok = std::isfinite(e.cost);
  return e;
}

/// Controls that make every agent follow its observations (each alone, its own dynamics: the
/// observed entries tracked, the missing steps interpolated, a small control cost): a start on
/// the observed equilibrium's branch (which way the agents pass each other), where a cold solve
/// of the starting parameters may pick another.
Mat tracking_start(const Game& g, const std::vector<Observation>& obs, double control_weight) {
  const std::vector<int> uoff = g.control_offsets();
  Mat U = Mat::Zero(g.joint_control_dim(), g.horizon);
  for (int i = 0; i < g.num_agents(); ++i) {
    const Agent& a = g.agents[static_cast<size_t>(i)];
    std::vector<int> entries;
    for (const Observation& o : obs)
      if (o.agent == i && std::find(entries.begin(), entries.end(), o.entry) == entries.end()) entries.push_back(o.entry);
    if (entries.empty()) continue;
    std::sort(entries.begin(), entries.end());
    const int S = static_cast<int>(entries.size());
    Mat ref = Mat::Constant(S, g.horizon + 1, std::nan(""));
    for (const Observation& o : obs)
      if (o.agent == i)
        ref(std::find(entries.begin(), entries.end(), o.entry) - entries.begin(), o.step) = o.value;
    for (int r = 0; r < S; ++r) {  // linear between observed steps, held beyond the ends
      int last = -1;
      for (int k = 0; k <= g.horizon; ++k) {
        if (std::isnan(ref(r, k))) continue;
        if (last < 0)
          ref.row(r).head(k).setConstant(ref(r, k));
        else
          for (int j = last + 1; j < k; ++j) ref(r, j) = ref(r, last) + (ref(r, k) - ref(r, last)) * (j - last) / (k - last);
        last = k;
      }
      ref.row(r).tail(g.horizon - last).setConstant(ref(r, last));
    }
    Ocp ocp(g.horizon, g.dt);
    ocp.add_free_block(a.dynamics);
    ocp.set_initial_state(a.initial_state);
    QuadraticCostSpec spec;
    spec.state_indices = entries;
    spec.Q = spec.Q_terminal = Mat::Identity(S, S);
    spec.reference = ref;
    const int m = a.dynamics->control_dim();
    for (int c = 0; c < m; ++c) spec.control_indices.push_back(c);
    spec.R = control_weight * Mat::Identity(m, m);
    spec.label = "observations";
    ocp.add_cost(std::make_shared<QuadraticCost>(spec));
    Trajectory t;
    t.U = Mat::Zero(m, g.horizon);
    AltroSolver(ocp, AltroOptions{}).solve(t);
    if (t.U.allFinite()) U.middleRows(uoff[static_cast<size_t>(i)], m) = t.U;
  }
  return U;
}

Mat observation_jacobian(const EquilibriumSensitivity& s, const std::vector<Observation>& obs,
                         const std::vector<int>& offsets) {
  Mat J(static_cast<Eigen::Index>(obs.size()), s.num_parameters());
  for (int p = 0; p < s.num_parameters(); ++p) {
    const TrajectoryDerivative d = s.derivative(p);
    for (size_t o = 0; o < obs.size(); ++o)
      J(static_cast<Eigen::Index>(o), p) = d.dX(offsets[static_cast<size_t>(obs[o].agent)] + obs[o].entry, obs[o].step);
  }
  return J;
}

Vec project(const Vec& theta, const std::vector<std::pair<double, double>>& bounds) {
  Vec out = theta;
  for (size_t p = 0; p < bounds.size(); ++p) {
    const auto [lo, hi] = bounds[p];
    if (!std::isnan(lo)) out(static_cast<Eigen::Index>(p)) = std::max(out(static_cast<Eigen::Index>(p)), lo);
    if (!std::isnan(hi)) out(static_cast<Eigen::Index>(p)) = std::min(out(static_cast<Eigen::Index>(p)), hi);
  }
  return out;
}

void check_observations(const Game& g, const std::vector<Observation>& obs) {
  if (obs.empty()) throw std::invalid_argument("fit: no observations");
  for (size_t o = 0; o < obs.size(); ++o) {
    const Observation& ob = obs[o];
    if (ob.agent < 0 || ob.agent >= g.num_agents())
      throw std::invalid_argument("fit: observation " + std::to_string(o) + " names no agent of the game");
    if (ob.step < 0 || ob.step > g.horizon)
      throw std::invalid_argument("fit: observation " + std::to_string(o) + ": step " + std::to_string(ob.step) +
                                  " outside 0.." + std::to_string(g.horizon));
    if (ob.entry < 0 || ob.entry >= g.agents[static_cast<size_t>(ob.agent)].dynamics->state_dim())
      throw std::invalid_argument("fit: observation " + std::to_string(o) + ": no state entry " +
                                  std::to_string(ob.entry));
    // A squared residual must be finite: 1e308 is not a position (it would overflow to inf).
    if (!(std::abs(ob.value) < 1e100))
      throw std::invalid_argument("fit: observation " + std::to_string(o) + " is not finite or beyond 1e100");
  }
}

void uncertainty(const Mat& J, const Vec& r, double noise, double tolerance, FitResult& out) {
  const int P = static_cast<int>(J.cols()), M = static_cast<int>(J.rows());
  Vec scale(P);
  for (int p = 0; p < P; ++p) scale(p) = J.col(p).norm() > 0 ? 1.0 / J.col(p).norm() : 1.0;
  const Mat Js = J * scale.asDiagonal();
  Eigen::JacobiSVD<Mat> svd(Js, Eigen::ComputeThinV);
  const Vec& sv = svd.singularValues();
  const double largest = sv.size() ? sv(0) : 0.0;
  // A parameter is not identifiable when it has weight in a direction the data do not see.
  std::vector<bool> identifiable(static_cast<size_t>(P), true);
  for (int c = 0; c < sv.size(); ++c)
    if (!(sv(c) > tolerance * largest))
      for (int p = 0; p < P; ++p)
        if (std::abs(svd.matrixV()(p, c)) > 1e-3) identifiable[static_cast<size_t>(p)] = false;
  for (int p = 0; p < P; ++p)
    if (J.col(p).norm() == 0.0) identifiable[static_cast<size_t>(p)] = false;
  const double sigma2 = noise > 0 ? noise * noise : (M > P ? r.squaredNorm() / (M - P) : std::nan(""));
  // Covariance sigma^2 (J'J)^-1 on the scaled parameters, through the SVD (kept directions only).
  Vec var = Vec::Zero(P);
  for (int c = 0; c < sv.size(); ++c)
    if (sv(c) > tolerance * largest)
      var += svd.matrixV().col(c).cwiseAbs2() / (sv(c) * sv(c));
  for (int p = 0; p < P; ++p) {
    FitParameter& fp = out.parameters[static_cast<size_t>(p)];
    fp.identifiable = identifiable[static_cast<size_t>(p)];
    fp.standard_error = fp.identifiable ? std::sqrt(sigma2 * var(p)) * scale(p) : std::nan("");
  }
}

/// The normal equations with the parameters that sit at a bound the gradient pushes through
/// held there (projected Levenberg-Marquardt on the free parameters).
void hold_bounds(const Vec& theta, const std::vector<std::pair<double, double>>& bounds, Mat& JtJ, Vec& g) {
  for (size_t p = 0; p < bounds.size(); ++p) {
    const auto [lo, hi] = bounds[p];
    const auto i = static_cast<Eigen::Index>(p);
    if ((!std::isnan(lo) && theta(i) <= lo && g(i) < 0) || (!std::isnan(hi) && theta(i) >= hi && g(i) > 0)) {
      JtJ.row(i).setZero();
      JtJ.col(i).setZero();
      JtJ(i, i) = 1.0;
      g(i) = 0.0;
    }
  }
}

/// At a minimum: the gradient orthogonal to every parameter's column (MINPACK's gtol), or a
/// Gauss-Newton step whose predicted decrease is below what the solves resolve.
bool at_minimum(const Mat& J, const Mat& JtJ, const Vec& g, const Vec& D, double cost, const FitOptions& o) {
  double cosine = 0.0;
  for (Eigen::Index p = 0; p < J.cols(); ++p)
    if (J.col(p).norm() > 0) cosine = std::max(cosine, std::abs(g(p)) / (J.col(p).norm() * std::sqrt(cost)));
  Mat A = JtJ;
  A.diagonal() += 1e-12 * D;
  const Vec gn = A.ldlt().solve(g);
  const double predicted = 2.0 * gn.dot(g) - gn.dot(JtJ * gn);
  return !(cosine > o.gradient_tolerance) || predicted <= o.model_tolerance * cost;
}

void describe_parameters(const std::vector<std::string>& names, const Vec& theta,
                         const std::vector<std::pair<double, double>>& bounds, FitResult& out) {
  out.values = theta;
  out.parameters.clear();
  for (Eigen::Index p = 0; p < theta.size(); ++p) {
    FitParameter fp;
    fp.name = names[static_cast<size_t>(p)];
    fp.value = theta(p);
    if (!bounds.empty()) {
      const auto [lo, hi] = bounds[static_cast<size_t>(p)];
      fp.at_bound = (!std::isnan(lo) && theta(p) <= lo) || (!std::isnan(hi) && theta(p) >= hi);
    }
    out.parameters.push_back(fp);
  }
}

}  // namespace fit_detail

using namespace fit_detail;

std::pair<double, double> default_bounds(const std::string& path) {
  const double nan = std::nan("");
  for (const char* key : {".Q.", ".R.", ".Q_terminal.", ".weight", ".coefficients", ".d_m"})
    if ((path + ".").find(key) != std::string::npos) return {0.0, nan};
  return {nan, nan};
}

namespace {

/// Every case's equilibrium at one theta (a trial of the fit).
struct Trial {
  std::vector<Evaluation> cases;
  double cost = std::numeric_limits<double>::infinity();
  bool ok = false;
  Vec residual() const {
    Eigen::Index n = 0;
    for (const auto& e : cases) n += e.residual.size();
    Vec r(n);
    n = 0;
    for (const auto& e : cases) {
      r.segment(n, e.residual.size()) = e.residual;
      n += e.residual.size();
    }
    return r;
  }
};

/// The cases of a fit (one game and its observations each) and what solving them needs.
struct Cases {
  const std::vector<FitCase>& list;
  std::vector<std::vector<int>> offsets;
  EquilibriumOptions solve;
  int* solves;

  /// Warm from `from` (the last accepted trial) when given.
  Trial evaluate(const Vec& theta, const Trial* from) const {
    Trial t;
    t.cost = 0.0;
    t.ok = true;
    for (size_t c = 0; c < list.size() && t.ok; ++c) {
      const Mat warm = from ? from->cases[c].result.trajectory.U : list[c].start;
      t.cases.push_back(evaluate_case(list[c].family, theta, list[c].observations, offsets[c], solve, warm));
      ++*solves;
      if (!t.cases.back().ok && from && list[c].start.size() > 0) {  // the case's own start instead
        t.cases.back() = evaluate_case(list[c].family, theta, list[c].observations, offsets[c], solve, list[c].start);
        ++*solves;
      }
      t.ok = t.cases.back().ok;
      t.cost += t.cases.back().cost;
    }
    if (!t.ok) t.cost = std::numeric_limits<double>::infinity();
    return t;
  }
  /// The first trial: each case from a cold start and from its observations, the nearer kept.
  Trial first(const Vec& theta, bool from_observations) const {
    Trial t;
    t.cost = 0.0;
    t.ok = true;
    for (size_t c = 0; c < list.size(); ++c) {
      Evaluation e = evaluate_case(list[c].family, theta, list[c].observations, offsets[c], solve, list[c].start);
      ++*solves;
      if (from_observations) {
        const Game g = list[c].family.game(theta);
        Evaluation tracked = evaluate_case(list[c].family, theta, list[c].observations, offsets[c], solve,
                                                tracking_start(g, list[c].observations));
        ++*solves;
        if (tracked.ok && (!e.ok || tracked.cost < e.cost)) e = std::move(tracked);
      }
      t.ok = t.ok && e.ok;
      t.cost += e.cost;
      t.cases.push_back(std::move(e));
    }
    return t;
  }
  /// d(predicted observations)/d theta, the cases' rows stacked.
  Mat jacobian(const Vec& theta, const Trial& at) const {
    std::vector<Mat> blocks;
    Eigen::Index rows = 0;
    for (size_t c = 0; c < list.size(); ++c) {
      ParameterizedGame family = list[c].family;
      family.values = theta;
      blocks.push_back(observation_jacobian(EquilibriumSensitivity(family, at.cases[c].result.trajectory),
                                            list[c].observations, offsets[c]));
      rows += blocks.back().rows();
    }
    Mat J(rows, theta.size());
    rows = 0;
    for (const Mat& b : blocks) {
      J.middleRows(rows, b.rows()) = b;
      rows += b.rows();
    }
    return J;
  }
};

}  // namespace

FitResult fit_parameters(const ParameterizedGame& family, const std::vector<Observation>& obs,
                         const FitOptions& options) {
  return fit_parameters(std::vector<FitCase>{{family, obs, Mat()}}, options);
}

namespace {

/// Levenberg-Marquardt from the first trial `cur` at theta (every case converged there).
FitResult levenberg_marquardt(const Cases& cases, Vec theta, Trial cur, const FitOptions& options, FitResult& out,
                              Clock::time_point t0) {
  const ParameterizedGame& family = cases.list.front().family;
  const int P = static_cast<int>(theta.size());
  double M = 0;
  for (const FitCase& c : cases.list) M += static_cast<double>(c.observations.size());
  out.initial_rms = std::sqrt(cur.cost / M);
  double mu = 1e-3;
  Mat J;
  bool converged = false, stalled = false, jacobian_current = false;  // J belongs to the current theta
  for (int it = 0; it < options.max_iterations && !converged; ++it) {
    out.iterations = it + 1;
    J = cases.jacobian(theta, cur);  // residual = obs - predicted: d residual / d theta = -J
    jacobian_current = true;
    Mat JtJ = J.transpose() * J;
    Vec g = J.transpose() * cur.residual();  // = -grad of cost / 2: the steepest step's direction
    hold_bounds(theta, options.bounds, JtJ, g);
    const Vec D = JtJ.diagonal().cwiseMax(1e-12 * std::max(JtJ.diagonal().maxCoeff(), 1e-300));
    if (at_minimum(J, JtJ, g, D, cur.cost, options)) {
      converged = true;
      break;
    }
    bool accepted = false;
    for (int trial = 0; trial < 12 && !accepted; ++trial) {
      Mat A = JtJ;
      A.diagonal() += mu * D;
      const Vec next = project(theta + A.ldlt().solve(g), options.bounds);
      const Vec moved = next - theta;
      bool small = true;
      for (int p = 0; p < P; ++p)
        small = small && std::abs(moved(p)) <= options.step_tolerance * std::max(std::abs(theta(p)), 1e-3);
      if (small) {
        converged = true;
        break;
      }
      Trial e = cases.evaluate(next, &cur);
      if (e.ok && e.cost < cur.cost) {
        const double decrease = (cur.cost - e.cost) / std::max(cur.cost, 1e-300);
        theta = next;
        cur = std::move(e);
        jacobian_current = false;
        mu = std::max(mu / 3.0, 1e-12);
        accepted = true;
        if (decrease < options.step_tolerance * options.step_tolerance || cur.cost == 0.0) converged = true;
      } else {
        mu *= 4.0;
      }
    }
    if (!accepted && !converged) {  // no trial lowered the cost
      stalled = true;
      break;
    }
    if (options.progress) options.progress({out.iterations, out.solves, std::sqrt(cur.cost / M)});
  }
  out.status = converged ? SolveStatus::Converged : stalled ? SolveStatus::Stalled : SolveStatus::MaxIterations;
  out.message = converged ? "converged"
                : stalled ? "stalled: no step lowered the residual, though the model said one should"
                          : "the iterations ran out";
  out.rms = std::sqrt(cur.cost / M);
  // Gaussian noise sigma per observed entry: the rms residual of the truth is ~sigma.
  if (options.noise > 0 && out.rms > 3.0 * options.noise)
    out.warning = "the residual (" + std::to_string(out.rms) + ") is far above the noise (" +
                  std::to_string(options.noise) + "): a local minimum of the fit, not the observed equilibrium";
  out.trajectory = cur.cases.front().result.trajectory;
  describe_parameters(family.names, theta, options.bounds, out);
  if (!jacobian_current) J = cases.jacobian(theta, cur);
  uncertainty(J, cur.residual(), options.noise, options.identifiability_tolerance, out);
  out.time_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return out;
}

}  // namespace

FitResult fit_parameters(const std::vector<FitCase>& list, const FitOptions& options) {
  const auto t0 = Clock::now();
  if (list.empty()) throw std::invalid_argument("fit: no cases");
  const int P = static_cast<int>(list.front().family.values.size());
  if (!options.bounds.empty() && static_cast<int>(options.bounds.size()) != P)
    throw std::invalid_argument("fit: one [lower, upper] bound per parameter is needed");
  FitResult out;
  EquilibriumOptions solve = options.solve;
  solve.certify = false;
  solve.search_starts = 0;
  solve.fallback_starts = 0;
  solve.method = EquilibriumMethod::Potential;
  Cases cases{list, {}, solve, &out.solves};
  for (const FitCase& c : list) {
    if (c.family.values.size() != P) throw std::invalid_argument("fit: every case needs the same parameters");
    const Game g = c.family.game(c.family.values);
    check_observations(g, c.observations);
    cases.offsets.push_back(g.state_offsets());
  }
  if (options.method == FitMethod::Residual) return residual_fit(list, options, solve);
  Vec theta = project(list.front().family.values, options.bounds);
  Trial cur = cases.first(theta, options.start_from_observations);
  double observed = 0;
  for (const FitCase& c : list) observed += static_cast<double>(c.observations.size());
  // The KKT fit's answer where its equilibrium is nearer; not tried where the start already
  // fits to within the noise (it costs a few solves' time: 30-80 ms on the crossing).
  const bool fits = cur.ok && options.noise > 0 && std::sqrt(cur.cost / observed) <= 3.0 * options.noise;
  if (options.start_from_residual && !fits) {
    const Vec estimate = residual_estimate(list, options);
    if (estimate.size() == theta.size() && estimate != theta) {
      Trial there = cases.first(estimate, options.start_from_observations);
      if (there.ok && there.cost < cur.cost) {
        theta = estimate;
        cur = std::move(there);
        out.started_from_residual = true;
      }
    }
  }
  if (cur.ok) return levenberg_marquardt(cases, theta, std::move(cur), options, out, t0);
  if (list.size() == 1)
    throw std::invalid_argument("fit: the equilibrium at the starting parameters did not converge, or the game is "
                                "not a WCPDG");
  // Of several cases, those whose first equilibrium did not converge are left out, and counted.
  std::vector<FitCase> kept;
  Cases kept_cases{kept, {}, solve, &out.solves};
  Trial first;
  first.cost = 0.0;
  first.ok = true;
  for (size_t c = 0; c < list.size(); ++c)
    if (cur.cases[c].ok) {
      kept.push_back(list[c]);
      kept_cases.offsets.push_back(cases.offsets[c]);
      first.cost += cur.cases[c].cost;
      first.cases.push_back(std::move(cur.cases[c]));
    }
  if (kept.empty()) throw std::invalid_argument("fit: no case's equilibrium converged at the starting parameters");
  out.dropped_cases = static_cast<int>(list.size() - kept.size());
  return levenberg_marquardt(kept_cases, theta, std::move(first), options, out, t0);
}

}  // namespace gameplan
