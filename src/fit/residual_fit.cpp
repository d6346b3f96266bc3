// The KKT-residual fit (FitMethod::Residual): inverse optimal control of the potential at the
// observed trajectory. With the trajectory held, the potential's control stationarity
// r(theta) = l_u + B' lambda + C_u' nu is affine in every weight and coefficient (the costates
// are linear in the cost's gradients), so Levenberg-Marquardt on |r|^2 ends in a step or two.
#include <Eigen/Cholesky>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "fit_internal.hpp"
#include "gameplan/game/potential.hpp"
#include "gameplan/verify/stationarity.hpp"

namespace gameplan::fit_detail {

namespace {

using Clock = std::chrono::steady_clock;

/// Constraint rows within this of active (their units) get a multiplier in the residual: the
/// smoothed trajectory touches a bound only to within the smoother's accuracy.
constexpr double kActiveTolerance = 1e-3;

/// The smoother's weight on the controls against the squared position error: the noise's
/// variance (a Kalman smoother's ratio for controls of unit spread), small without noise.
double smoother_control_weight(const FitOptions& o) { return o.noise > 0 ? o.noise * o.noise : 1e-8; }

class KktResidual {
 public:
  KktResidual(const std::vector<FitCase>& cases, double control_weight) : cases_(cases) {
    for (const FitCase& c : cases) {
      const Game g = c.family.game(c.family.values);
      const PotentialAnalysis analysis = analyze_potential(g);
      if (!analysis.is_potential)
        throw std::invalid_argument("fit --method residual: the game is not a WCPDG: " + analysis.diagnosis);
      Trajectory t;
      t.U = tracking_start(g, c.observations, control_weight);
      make_potential_ocp(g, analysis).rollout(t.U, t.X);
      if (!t.X.allFinite() || !t.U.allFinite())
        throw std::invalid_argument("fit --method residual: the observations' smoothed trajectory is not finite");
      const Ocp ocp = make_potential_ocp(g, analysis);
      allowed_violation_.push_back(std::max(ocp.max_violation(t), kActiveTolerance));
      observed_.push_back(observed_controls(g, ocp, t, c.observations));
      smoothed_.push_back(std::move(t));
    }
  }

  /// Every case's control stationarity at theta, stacked; NaN entries where theta makes no game.
  Vec operator()(const Vec& theta) const {
    std::vector<Mat> parts;
    Eigen::Index n = 0;
    for (size_t c = 0; c < cases_.size(); ++c) {
      const ParameterizedGame& f = cases_[c].family;
      Mat R = Mat::Constant(smoothed_[c].U.rows(), smoothed_[c].U.cols(), std::nan(""));
      try {
        const Game g = f.unchecked_game ? f.unchecked_game(theta) : f.game(theta);
        const PotentialAnalysis analysis = analyze_potential(g);
        const Ocp ocp = make_potential_ocp(g, analysis);
        // A constraint moved through the observations (a larger distance) would make its rows
        // active and their multipliers absorb any residual: the observed trajectory must stay
        // as feasible as it was at the start.
        if (analysis.is_potential && ocp.max_violation(smoothed_[c]) <= 2.0 * allowed_violation_[c])
          (void)stationarity(ocp, smoothed_[c], kActiveTolerance, &R);
      } catch (const std::exception&) {
      }
      n += R.size();
      parts.push_back(std::move(R));
    }
    Eigen::Index rows = 0;
    for (const auto& mask : observed_) rows += static_cast<Eigen::Index>(std::count(mask.begin(), mask.end(), 1));
    Vec r(rows);
    rows = 0;
    for (size_t c = 0; c < parts.size(); ++c) {
      const auto flat = parts[c].reshaped();
      for (Eigen::Index i = 0; i < flat.size(); ++i)
        if (observed_[c][static_cast<size_t>(i)]) r(rows++) = flat(i);
    }
    return r;
  }

  /// Central differences: r is affine in the weights, so the step's size hardly matters there.
  Mat jacobian(const Vec& theta, Eigen::Index rows) const {
    // rows: the residual's size (only the observed controls' entries)
    Mat J(rows, theta.size());
    for (Eigen::Index p = 0; p < theta.size(); ++p) {
      const double h = 1e-6 * (theta(p) != 0.0 ? std::abs(theta(p)) : 1.0);
      Vec a = theta, b = theta;
      a(p) += h;
      b(p) -= h;
      J.col(p) = ((*this)(a) - (*this)(b)) / (2.0 * h);
    }
    return J;
  }

  const Trajectory& smoothed(size_t c) const { return smoothed_[c]; }

 private:
  /// Which control entries (column-major over steps, as the residual's rows) the observations
  /// see: u_k's i-th entry moves an observed entry at a later step to first order (the agents'
  /// dynamics are separate blocks). The rest are the smoother's guesses (a unicycle's last
  /// controls move only its unobserved heading and speed; an agent never observed): their
  /// stationarity rows would fit the guess, not the data.
  static std::vector<char> observed_controls(const Game& g, const Ocp& ocp, const Trajectory& t,
                                             const std::vector<Observation>& obs) {
    const int T = g.horizon, nu = g.joint_control_dim(), nx = g.joint_state_dim();
    std::vector<char> seen(static_cast<size_t>(nu) * static_cast<size_t>(T), 0);
    std::vector<std::vector<char>> at(static_cast<size_t>(T + 1), std::vector<char>(static_cast<size_t>(nx), 0));
    const std::vector<int> xoff = g.state_offsets(), uoff = g.control_offsets();
    for (const Observation& o : obs) at[static_cast<size_t>(o.step)][static_cast<size_t>(xoff[static_cast<size_t>(o.agent)] + o.entry)] = 1;
    std::vector<Mat> A(static_cast<size_t>(T)), B(static_cast<size_t>(T));
    for (int k = 0; k < T; ++k) {
      A[static_cast<size_t>(k)].resize(nx, nx);
      B[static_cast<size_t>(k)].resize(nx, nu);
      ocp.linearize(k, t.X.col(k), t.U.col(k), A[static_cast<size_t>(k)], B[static_cast<size_t>(k)]);
    }
    for (int i = 0; i < g.num_agents(); ++i) {
      const auto& dyn = *g.agents[static_cast<size_t>(i)].dynamics;
      const int n = dyn.state_dim(), m = dyn.control_dim(), x0 = xoff[static_cast<size_t>(i)], u0 = uoff[static_cast<size_t>(i)];
      for (int k = 0; k < T; ++k) {
        Mat G = B[static_cast<size_t>(k)].block(x0, u0, n, m);  // d x_j / d u_k, j = k + 1, ...
        const double tol = 1e-9 * std::max(G.norm(), 1e-300);
        std::vector<char> moved(static_cast<size_t>(m), 0);
        for (int j = k + 1; j <= T; ++j) {
          for (int e = 0; e < n; ++e)
            if (at[static_cast<size_t>(j)][static_cast<size_t>(x0 + e)])
              for (int q = 0; q < m; ++q) moved[static_cast<size_t>(q)] |= std::abs(G(e, q)) > tol;
          if (j < T) G = A[static_cast<size_t>(j)].block(x0, x0, n, n) * G;
        }
        for (int q = 0; q < m; ++q)
          seen[static_cast<size_t>(k) * static_cast<size_t>(nu) + static_cast<size_t>(u0 + q)] = moved[static_cast<size_t>(q)];
      }
    }
    return seen;
  }

  const std::vector<FitCase>& cases_;
  std::vector<Trajectory> smoothed_;
  std::vector<double> allowed_violation_;
  std::vector<std::vector<char>> observed_;  // per case: the residual's rows the data determine
};

/// The equilibrium at the answer: its residual against the observations and the standard
/// errors at the noise, as the likelihood reports them (one solve and one sensitivity per case).
void score_at_answer(const std::vector<FitCase>& cases, const KktResidual& kkt, const Vec& theta,
                     const FitOptions& o, const EquilibriumOptions& solve, FitResult& out) {
  std::vector<Mat> blocks;
  std::vector<Vec> residuals;
  Eigen::Index rows = 0;
  for (size_t c = 0; c < cases.size(); ++c) {
    const std::vector<int> offsets = cases[c].family.game(cases[c].family.values).state_offsets();
    Evaluation e = evaluate_case(cases[c].family, theta, cases[c].observations, offsets, solve, kkt.smoothed(c).U);
    ++out.solves;
    if (!e.ok && cases[c].start.size() > 0) {
      e = evaluate_case(cases[c].family, theta, cases[c].observations, offsets, solve, cases[c].start);
      ++out.solves;
    }
    if (!e.ok) {
      ++out.dropped_cases;
      continue;
    }
    if (c == 0) out.trajectory = e.result.trajectory;
    ParameterizedGame family = cases[c].family;
    family.values = theta;
    blocks.push_back(observation_jacobian(EquilibriumSensitivity(family, e.result.trajectory), cases[c].observations,
                                          offsets));
    rows += blocks.back().rows();
    residuals.push_back(e.residual);
  }
  if (blocks.empty()) {
    out.rms = std::nan("");
    out.warning = "the equilibrium at the fitted parameters did not converge: no residual or standard errors";
    for (FitParameter& p : out.parameters) p.identifiable = false;
    return;
  }
  Mat J(rows, theta.size());
  Vec r(rows);
  rows = 0;
  for (size_t b = 0; b < blocks.size(); ++b) {
    J.middleRows(rows, blocks[b].rows()) = blocks[b];
    r.segment(rows, residuals[b].size()) = residuals[b];
    rows += blocks[b].rows();
  }
  out.rms = std::sqrt(r.squaredNorm() / static_cast<double>(r.size()));
  if (out.dropped_cases > 0)
    out.warning = std::to_string(out.dropped_cases) + " case(s)' equilibrium at the fitted parameters did not converge";
  if (o.noise > 0 && out.rms > 3.0 * o.noise)
    out.warning = "the residual of the equilibrium (" + std::to_string(out.rms) + ") is far above the noise (" +
                  std::to_string(o.noise) + "): the KKT fit is biased here (use --method likelihood)";
  uncertainty(J, r, o.noise, o.identifiability_tolerance, out);
}

/// Levenberg-Marquardt on |r(theta)|^2 from the starting parameters: fills the iterations,
/// status, message, kkt_rms and parameters of `out`.
void minimise_kkt_residual(const std::vector<FitCase>& cases, const KktResidual& kkt, const FitOptions& o, FitResult& out) {
  Vec theta = project(cases.front().family.values, o.bounds);
  Vec r = kkt(theta);
  if (!r.allFinite())
    throw std::invalid_argument("fit --method residual: the KKT conditions at the starting parameters are not finite");
  // The residual is homogeneous in the cost: with every term's weight fitted, theta -> 0 fits
  // any data. Some term must stay fixed to set the scale.
  const Vec doubled = kkt(2.0 * theta);
  if (r.squaredNorm() > 0 && (doubled - 2.0 * r).norm() <= 1e-9 * r.norm())
    throw std::invalid_argument(
        "fit --method residual: the fitted parameters scale every cost term together, and the KKT residual "
        "alone cannot fix that scale: leave one weight out of the fit (or use --method likelihood)");
  const auto M = static_cast<double>(r.size());
  double mu = 1e-3, cost = r.squaredNorm();
  bool converged = false, stalled = false;
  for (int it = 0; it < o.max_iterations && !converged && !stalled; ++it) {
    out.iterations = it + 1;
    const Mat J = kkt.jacobian(theta, r.size());
    Mat JtJ = J.transpose() * J;
    Vec g = -J.transpose() * r;
    hold_bounds(theta, o.bounds, JtJ, g);
    const Vec D = JtJ.diagonal().cwiseMax(1e-12 * std::max(JtJ.diagonal().maxCoeff(), 1e-300));
    if (cost == 0.0 || at_minimum(J, JtJ, g, D, cost, o)) {
      converged = true;
      break;
    }
    bool accepted = false;
    for (int trial = 0; trial < 20 && !accepted && !converged; ++trial) {
      Mat A = JtJ;
      A.diagonal() += mu * D;
      const Vec next = project(theta + A.ldlt().solve(g), o.bounds);
      bool small = true;
      for (Eigen::Index p = 0; p < theta.size(); ++p)
        small = small && std::abs(next(p) - theta(p)) <= o.step_tolerance * std::max(std::abs(theta(p)), 1e-3);
      if (small) {
        converged = true;
        break;
      }
      const Vec rn = kkt(next);
      if (rn.allFinite() && rn.squaredNorm() < cost) {
        const double decrease = (cost - rn.squaredNorm()) / cost;
        theta = next;
        r = rn;
        cost = r.squaredNorm();
        mu = std::max(mu / 3.0, 1e-12);
        accepted = true;
        if (decrease < o.step_tolerance * o.step_tolerance) converged = true;
      } else {
        mu *= 4.0;
      }
    }
    stalled = !accepted && !converged;
    if (o.progress) o.progress({out.iterations, out.solves, std::sqrt(cost / M)});
  }
  out.status = converged ? SolveStatus::Converged : stalled ? SolveStatus::Stalled : SolveStatus::MaxIterations;
  out.message = converged ? "at the KKT residual's minimum"
                : stalled ? "stalled: no step lowered the KKT residual"
                          : "the iterations ran out";
  out.kkt_rms = std::sqrt(cost / M);
  describe_parameters(cases.front().family.names, theta, o.bounds, out);
}

}  // namespace

FitResult residual_fit(const std::vector<FitCase>& cases, const FitOptions& o, const EquilibriumOptions& solve) {
  const auto t0 = Clock::now();
  FitResult out;
  const KktResidual kkt(cases, smoother_control_weight(o));
  minimise_kkt_residual(cases, kkt, o, out);
  out.initial_rms = std::nan("");
  score_at_answer(cases, kkt, out.values, o, solve, out);
  out.time_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return out;
}

Vec residual_estimate(const std::vector<FitCase>& cases, const FitOptions& o) {
  try {
    FitResult out;
    FitOptions quiet = o;
    quiet.progress = nullptr;
    // A start, not an answer: its first steps do most of what it can (the residual is affine in
    // the weights); where the active rows change it crawls (measured on the crossing: 50
    // iterations, 115 ms, for a start no better than after 10).
    quiet.max_iterations = std::min(o.max_iterations, 10);
    const KktResidual kkt(cases, smoother_control_weight(o));
    minimise_kkt_residual(cases, kkt, quiet, out);
    if (out.values.allFinite()) return out.values;
  } catch (const std::invalid_argument&) {
  }
  return Vec();
}

}  // namespace gameplan::fit_detail
