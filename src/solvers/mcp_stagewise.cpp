#include "mcp_stagewise.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

namespace gameplan::detail {

namespace {
constexpr double kSlackFloor = 1e-2;   // a start's slack where its row is active or violated
constexpr double kBarrierDone = 10.0;  // the relaxed system counts as solved at |F_tau| <= this tau
constexpr double kRowRegularization = 1e-12;  // on a row's multiplier in the step: it is always eliminated

// phi_tau(a, b) = a + b - sqrt(a^2 + b^2 + 2 tau) and its partial derivatives.
struct Smoothed {
  double value, da, db;
};
Smoothed smoothed_fischer_burmeister(double a, double b, double tau) {
  const double r = std::sqrt(a * a + b * b + 2.0 * tau);
  if (!(r > 0)) return {a + b, 1.0 - M_SQRT1_2, 1.0 - M_SQRT1_2};  // tau = 0 at the kink
  return {a + b - r, 1.0 - a / r, 1.0 - b / r};
}
}  // namespace

StagewiseMcp::StagewiseMcp(const Game& g, const McpOptions& options, McpMethod method)
    : options_(options), interior_(method == McpMethod::InteriorPoint), homotopy_(method != McpMethod::Semismooth),
      kkt_(g), newton_(kkt_), rows_(g, kkt_) {
  GameKkt& q = kkt_;
  newton_.set_inertia_correction(options_.inertia_correction);
  merits_.assign(static_cast<size_t>(homotopy_ ? 1 : options_.nonmonotone_memory), 0.0);
  for (int p = 0; p < q.N; ++p)
    q.objective.push_back(std::make_unique<OcpCostObjective>(*q.player[static_cast<size_t>(p)], HessianMode::Exact));
  rho_ = sigma_ = ds_ = dl_ = Vec::Zero(rows_.count);
  lambda_ = s_ = lambda_trial_ = s_trial_ = F1_ = F2_ = seed_ = Vec::Zero(rows_.count);
  CxR_ = Mat::Zero(rows_.max_dim, q.nx);
  CuR_ = Mat::Zero(rows_.max_dim, q.nu);
  const int n = q.stage_unknowns();
  z_ = dz_ = z_trial_ = Fz_ = G_ = Vec::Zero(n);
}

void StagewiseMcp::evaluate(const Vec& z) { rows_.evaluate(kkt_, z); }

double StagewiseMcp::residual(const Vec& z, const Vec& lambda, const Vec& s, double tau) {
  GameKkt& q = kkt_;
  q.residual(z, Fz_);
  rows_.add_multiplier_terms(q, lambda, Fz_);
  for (int i = 0; i < rows_.count; ++i) {
    if (rows_.equality[static_cast<size_t>(i)]) {
      F1_(i) = 0.0;
      F2_(i) = rows_.c(i) - tau * lambda(i);
    } else if (interior_) {
      F1_(i) = rows_.c(i) + s(i);
      F2_(i) = s(i) * lambda(i) - tau;
    } else {
      F1_(i) = 0.0;
      F2_(i) = smoothed_fischer_burmeister(tau * lambda(i) - rows_.c(i), lambda(i), tau).value;
    }
  }
  return Fz_.squaredNorm() + F1_.squaredNorm() + F2_.squaredNorm();
}

double StagewiseMcp::relaxed_residual() const {
  double worst = Fz_.cwiseAbs().maxCoeff();
  for (int i = 0; i < rows_.count; ++i) worst = std::max({worst, std::abs(F1_(i)), std::abs(F2_(i))});
  return worst;
}

// rho grad c' grad c, the multipliers' curvature and sigma's right-hand side of one block into
// the stage blocks of each player in it.
void StagewiseMcp::condense_block(const McpRows::Block& b) {
  GameKkt& q = kkt_;
  const int k = b.k, d = b.dim;
  const auto Cx = rows_.Cx.middleRows(b.offset, d);
  const auto Cu = rows_.Cu.middleRows(b.offset, d);
  const auto sigma = sigma_.segment(b.offset, d);
  auto CxR = CxR_.topRows(d);
  auto CuR = CuR_.topRows(d);
  CxR = rho_.segment(b.offset, d).asDiagonal() * Cx;
  CuR = rho_.segment(b.offset, d).asDiagonal() * Cu;
  auto& st = q.stages[static_cast<size_t>(k)];
  for (int p : b.players) {
    const size_t pi = static_cast<size_t>(p);
    const int uo = q.uoff[pi], mp = q.m[pi];
    const auto Cup = Cu.middleCols(uo, mp);
    if (k >= 1) {
      st.Qxx[pi].noalias() += Cx.transpose() * CxR;
      G_.segment(q.row_x(p, k), q.nx).noalias() += Cx.transpose() * sigma;
    }
    if (k < q.T) {
      st.Quu.middleRows(uo, mp).noalias() += Cup.transpose() * CuR;
      G_.segment(q.row_u(k) + uo, mp).noalias() += Cup.transpose() * sigma;
      if (k >= 1) {
        st.Qxu[pi].noalias() += Cx.transpose() * CuR;
        st.Qux.middleRows(uo, mp).noalias() += Cup.transpose() * CxR;
      }
    }
  }
  rows_.add_curvature(q, z_, lambda_, b);  // (after each player's rho terms, entry by entry as before)
}

bool StagewiseMcp::newton_step(double tau, double regularization, double proximal, GameNewtonStats& stats) {
  GameKkt& q = kkt_;
  q.linearize(z_, regularization);
  if (proximal > 0)
    for (int p = 0; p < q.N; ++p) q.shift_primal(p, proximal);
  // Each row's multiplier from its linearised row: dlambda = sigma + rho dc. The multiplier's
  // own entry gets eps >= 1e-12 (the proximal shift when there is one; 1e-8 left the
  // certificate a relative KKT residual of 1e-5 on crossing_not_potential), so a row whose relaxed
  // form is degenerate (tau = 0: an equality, or the Fischer-Burmeister kink) is eliminated too.
  const double eps = std::max(kRowRegularization, proximal);
  for (int i = 0; i < rows_.count; ++i) {
    if (rows_.equality[static_cast<size_t>(i)]) {  // dc - tau dnu = -F2
      rho_(i) = 1.0 / (tau + eps);
      sigma_(i) = F2_(i) / (tau + eps);
    } else if (interior_) {  // ds = -F1 - dc, lambda ds + s dlambda = -F2
      rho_(i) = lambda_(i) / s_(i);
      sigma_(i) = (lambda_(i) * F1_(i) - F2_(i)) / s_(i);
    } else {  // F2 + phi_a (tau dlambda - dc) + phi_b dlambda = 0
      const Smoothed f = smoothed_fischer_burmeister(tau * lambda_(i) - rows_.c(i), lambda_(i), tau);
      rho_(i) = f.da / (f.da * tau + f.db + eps);
      sigma_(i) = -f.value / (f.da * tau + f.db + eps);
    }
  }
  G_ = Fz_;
  for (const McpRows::Block& b : rows_.blocks) condense_block(b);
  if (!newton_.step(G_, dz_, stats)) return false;
  for (const McpRows::Block& b : rows_.blocks) {
    auto dc = ds_.segment(b.offset, b.dim);
    dc.setZero();
    if (b.k >= 1) dc.noalias() += rows_.Cx.middleRows(b.offset, b.dim) * dz_.segment(q.x(b.k), q.nx);
    if (b.k < q.T) dc.noalias() += rows_.Cu.middleRows(b.offset, b.dim) * dz_.segment(q.u(b.k), q.nu);
    dl_.segment(b.offset, b.dim) = sigma_.segment(b.offset, b.dim) + rho_.segment(b.offset, b.dim).cwiseProduct(dc);
    dc = -F1_.segment(b.offset, b.dim) - dc;  // ds (used by the interior point only)
  }
  return dl_.allFinite() && ds_.allFinite();
}

double StagewiseMcp::max_step_to_boundary(double fraction) const {
  if (!interior_) return 1.0;
  double alpha = 1.0;
  for (int i = 0; i < rows_.count; ++i) {
    if (rows_.equality[static_cast<size_t>(i)]) continue;
    if (ds_(i) < 0) alpha = std::min(alpha, -fraction * s_(i) / ds_(i));
    if (dl_(i) < 0) alpha = std::min(alpha, -fraction * lambda_(i) / dl_(i));
  }
  return alpha;
}

bool StagewiseMcp::line_search(double tau, double reference, double merit, double& trial) {
  double alpha = max_step_to_boundary(std::max(options_.fraction_to_boundary, 1.0 - tau));
  for (int ls = 0; ls < options_.max_line_search; ++ls, alpha *= 0.5) {
    z_trial_ = z_ + alpha * dz_;
    s_trial_ = s_ + alpha * ds_;
    lambda_trial_ = lambda_ + alpha * dl_;
    evaluate(z_trial_);
    trial = residual(z_trial_, lambda_trial_, s_trial_, tau);
    if (std::isfinite(trial) && trial <= reference - 2.0 * options_.armijo * alpha * merit) return true;
  }
  return false;
}

void StagewiseMcp::seed_multipliers(const std::vector<std::vector<Mat>>& per_player) {
  rows_.gather(per_player, seed_);
  seeded_ = seed_.allFinite();
}

void StagewiseMcp::start(const Mat& U, double tau) {
  kkt_.from_controls(U, z_);
  evaluate(z_);
  for (int i = 0; i < rows_.count; ++i) {
    s_(i) = std::max(-rows_.c(i), kSlackFloor);
    const bool equality = rows_.equality[static_cast<size_t>(i)];
    if (seeded_) lambda_(i) = equality ? seed_(i) : std::max(seed_(i), tau / s_(i));
    else lambda_(i) = equality ? 0.0 : tau / s_(i);  // (semismooth: 0)
  }
  seeded_ = false;
}

McpResult StagewiseMcp::solve(Trajectory& joint) {
  const auto t0 = std::chrono::steady_clock::now();
  GameKkt& q = kkt_;
  McpResult res;
  if (joint.U.rows() != q.nu || joint.U.cols() != q.T)
    throw std::invalid_argument("mcp: initial controls must be " + std::to_string(q.nu) + " x " +
                                std::to_string(q.T));
  double tau = homotopy_ ? options_.barrier_initial : 0.0;
  start(joint.U, tau);
  const double tau_min = homotopy_ ? options_.tolerance * 1e-3 : 0.0;
  SolveStatus status = SolveStatus::MaxIterations;
  double proximal = 0.0;
  // The evaluation and the residual are always those of the current point: start()'s, then
  // each accepted trial's (the line search's last), which the swaps below make current.
  double merit = residual(z_, lambda_, s_, tau);
  for (int it = 0;; ++it) {
    res.residual = rows_.natural_residual(Fz_, lambda_);
    if (!std::isfinite(res.residual) || !std::isfinite(merit)) {
      status = SolveStatus::NonFinite;
      break;
    }
    if (res.residual <= options_.tolerance) {
      status = SolveStatus::Converged;
      break;
    }
    if (it == options_.max_iterations) break;
    while (tau > tau_min && relaxed_residual() <= kBarrierDone * tau) {
      tau = std::max(tau_min, std::min(options_.barrier_decrease * tau, std::pow(tau, 1.5)));
      merit = residual(z_, lambda_, s_, tau);
      ++res.barrier_updates;
    }
    // The line search's reference: the largest of the last merits (non-monotone, semismooth only).
    if (it == 0) std::fill(merits_.begin(), merits_.end(), merit);
    merits_[static_cast<size_t>(it) % merits_.size()] = merit;
    bool accepted = false;
    double trial = merit;
    // (the semismooth method's primal regularisation, the others' none: see McpOptions; near
    // the answer its local phase tries the unregularised step first)
    bool local = !homotopy_ && res.residual < options_.local_residual;
    for (;;) {
      const double reference = *std::max_element(merits_.begin(), merits_.end());
      GameNewtonStats stats;
      if (newton_step(tau, homotopy_ || local ? 0.0 : options_.regularization, proximal, stats)) {
        res.shifted_steps += stats.shifted_players > 0;
        accepted = line_search(tau, reference, merit, trial);
        if (local) accepted = accepted && trial <= options_.local_decrease * merit;
      }
      if (accepted) break;
      // The current point's residual again (the line search overwrote it); then the regularised
      // step, or with no decrease along that either, every player's primal Hessian shifted (a
      // proximal step).
      evaluate(z_);
      merit = residual(z_, lambda_, s_, tau);
      merits_[static_cast<size_t>(it) % merits_.size()] = merit;
      if (local) {
        local = false;
        continue;
      }
      proximal = std::max(proximal * 10.0, options_.proximal_initial);
      if (proximal > options_.proximal_max) break;
    }
    if (!accepted) {
      status = SolveStatus::Stalled;
      break;
    }
    ++res.iterations;
    res.local_steps += local;
    res.proximal_steps += proximal > 0;
    proximal = proximal > options_.proximal_initial ? proximal / 10.0 : 0.0;
    z_.swap(z_trial_);
    s_.swap(s_trial_);
    lambda_.swap(lambda_trial_);
    merit = trial;
  }
  for (int k = 0; k < q.T; ++k) joint.U.col(k) = z_.segment(q.u(k), q.nu);
  q.joint.rollout(joint.U, joint.X);
  res.max_violation = q.joint.max_violation(joint, q.scratch);
  if (!joint.X.allFinite() || !joint.U.allFinite()) status = SolveStatus::NonFinite;
  res.status = status;
  res.solve_time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace gameplan::detail
