#include "gameplan/verify/certificate.hpp"

#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>

namespace gameplan {

void CertificateOptions::validate() const {
  if (!(relative_tolerance > 0)) throw std::invalid_argument("certificate: tolerance must be > 0");
  if (perturbed_starts < 0) throw std::invalid_argument("certificate: perturbed_starts must be >= 0");
  if (!(perturbation >= 0)) throw std::invalid_argument("certificate: perturbation must be >= 0");
  solver.validate();
}

double kkt_residual(const Ocp& ocp, const Trajectory& t, const std::vector<Mat>& multipliers) {
  const int T = ocp.horizon(), nx = ocp.state_dim(), nu = ocp.control_dim();
  const auto& cons = ocp.constraints();
  Mat A(nx, nx), B(nx, nu);
  StageDerivatives d;
  d.resize(nx, nu);
  Vec lam_next(nx), lam(nx), c;
  Mat cx, cu;
  double complementarity = 0.0;
  // Adds sum_terms lambda' c_x (and c_u) of step k to d.lx (d.lu).
  auto add_constraints = [&](int k, const CVecRef& x, const CVecRef& u) {
    for (size_t i = 0; i < cons.size() && i < multipliers.size(); ++i) {
      if (!cons[i]->active_at(k, T)) continue;
      const int m = cons[i]->dim();
      c.resize(m);
      cx.resize(m, nx);
      cu.resize(m, nu);
      cons[i]->evaluate(x, u, c);
      cons[i]->jacobian(x, u, cx, cu);
      const Vec l = multipliers[i].col(k);
      d.lx.noalias() += cx.transpose() * l;
      if (k < T) d.lu.noalias() += cu.transpose() * l;
      if (cons[i]->kind() == ConstraintKind::Inequality)
        complementarity = std::max(complementarity, (l.array() * c.array()).abs().maxCoeff());
    }
  };
  ocp.cost_derivatives(T, t.X.col(T), ocp.no_control(), HessianMode::Exact, d);
  add_constraints(T, t.X.col(T), ocp.no_control());
  lam_next = d.lx;
  double worst = 0.0;
  for (int k = T - 1; k >= 0; --k) {
    ocp.linearize(k, t.X.col(k), t.U.col(k), A, B);
    ocp.cost_derivatives(k, t.X.col(k), t.U.col(k), HessianMode::Exact, d);
    add_constraints(k, t.X.col(k), t.U.col(k));
    const Vec g = d.lu + B.transpose() * lam_next;
    worst = std::max(worst, g.cwiseAbs().maxCoeff());
    lam = d.lx + A.transpose() * lam_next;
    lam_next.swap(lam);
  }
  return std::max(worst, complementarity);
}

Certificate certify(const Game& game, const Trajectory& candidate, const CertificateOptions& opt) {
  opt.validate();
  const auto t0 = std::chrono::steady_clock::now();
  Certificate cert;
  auto finish = [&]() {
    cert.time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return cert;
  };
  if (candidate.X.rows() != game.joint_state_dim() || candidate.X.cols() != game.horizon + 1 ||
      candidate.U.rows() != game.joint_control_dim() || candidate.U.cols() != game.horizon)
    throw std::invalid_argument("certificate: the trajectory does not match the game's dimensions");
  if (!candidate.X.allFinite() || !candidate.U.allFinite()) {
    cert.reason = "the trajectory has non-finite entries";
    return finish();
  }
  std::mt19937 rng(opt.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const auto uoff = game.control_offsets();
  bool all_ok = true;
  for (int i = 0; i < game.num_agents(); ++i) {
    const auto ta = std::chrono::steady_clock::now();
    AgentCertificate ac;
    ac.agent = game.agents[static_cast<size_t>(i)].name;
    const Ocp br = make_best_response_ocp(game, i, candidate);
    const int m = game.agents[static_cast<size_t>(i)].dynamics->control_dim();
    Trajectory own;
    own.U = candidate.U.middleRows(uoff[static_cast<size_t>(i)], m);
    br.rollout(own.U, own.X);
    ac.cost = br.total_cost(own);
    cert.max_violation = std::max(cert.max_violation, br.max_violation(own));
    AltroSolver solver(br, opt.solver);
    ac.best_response_cost = ac.cost;
    for (int s = 0; s <= opt.perturbed_starts; ++s) {
      Trajectory start = own;
      if (s > 0)
        for (int r = 0; r < start.U.rows(); ++r)
          for (int k = 0; k < start.U.cols(); ++k)
            start.U(r, k) += opt.perturbation * (1.0 + std::abs(start.U(r, k))) * n01(rng);
      const AltroResult res = solver.solve(start);
      ++ac.starts;
      if (s == 0) {
        // The multipliers of the solve that starts at the candidate certify its stationarity.
        std::vector<Mat> lambdas;
        for (size_t c = 0; c < br.constraints().size(); ++c) lambdas.push_back(solver.multipliers(c));
        ac.kkt_residual = kkt_residual(br, own, lambdas);
      }
      if (res.status == SolveStatus::NonFinite) continue;
      if (res.max_violation > opt.solver.constraint_tolerance) continue;
      ++ac.feasible_starts;
      ac.best_response_cost = std::min(ac.best_response_cost, res.cost);
    }
    ac.improvement = ac.cost - ac.best_response_cost;
    ac.relative_improvement = ac.improvement / std::max(std::abs(ac.cost), 1e-12);
    cert.max_relative_improvement = std::max(cert.max_relative_improvement, ac.relative_improvement);
    cert.max_kkt_residual = std::max(cert.max_kkt_residual, ac.kkt_residual);
    if (ac.relative_improvement > opt.relative_tolerance && all_ok) {
      all_ok = false;
      cert.reason = "agent '" + ac.agent + "' can lower its cost by " +
                    std::to_string(ac.relative_improvement * 100.0) + "% alone";
    }
    ac.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - ta).count();
    cert.agents.push_back(ac);
  }
  if (cert.max_violation > opt.solver.constraint_tolerance) {
    cert.reason = "the trajectory violates the shared constraints by " +
                  std::to_string(cert.max_violation);
    all_ok = false;
  }
  cert.certified = all_ok;
  return finish();
}

}  // namespace gameplan
