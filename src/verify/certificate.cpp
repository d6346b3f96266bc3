#include "gameplan/verify/certificate.hpp"

#include <Eigen/QR>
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

double kkt_residual(const Ocp& ocp, const Trajectory& t, double active_tolerance) {
  const int T = ocp.horizon(), nx = ocp.state_dim(), nu = ocp.control_dim();
  Mat S, A, B;
  rollout_sensitivities(ocp, t, S, A, B);
  // Reduced gradient g = dJ/dU = sum_k S_k' l_x(k) + l_u(k).
  StageDerivatives d;
  d.resize(nx, nu);
  Vec g = Vec::Zero(nu * T);
  for (int k = 0; k <= T; ++k) {
    const CVecRef u = k < T ? CVecRef(t.U.col(k)) : CVecRef(ocp.no_control());
    ocp.cost_derivatives(k, t.X.col(k), u, HessianMode::Exact, d);
    g.noalias() += S.middleRows(nx * k, nx).transpose() * d.lx;
    if (k < T) g.segment(nu * k, nu) += d.lu;
  }
  // Rows of the active constraints (equalities, and inequalities within the tolerance).
  std::vector<Vec> rows;
  std::vector<char> is_inequality;
  Vec c;
  Mat cx, cu;
  for (const auto& con : ocp.constraints()) {
    c.resize(con->dim());
    cx.resize(con->dim(), nx);
    cu.resize(con->dim(), nu);
    for (int k = 0; k <= T; ++k) {
      if (!con->active_at(k, T)) continue;
      const CVecRef u = k < T ? CVecRef(t.U.col(k)) : CVecRef(ocp.no_control());
      con->evaluate(t.X.col(k), u, c);
      con->jacobian(t.X.col(k), u, cx, cu);
      for (int r = 0; r < c.size(); ++r) {
        const bool ineq = con->kind() == ConstraintKind::Inequality;
        if (ineq && c(r) < -active_tolerance) continue;
        Vec row = S.middleRows(nx * k, nx).transpose() * cx.row(r).transpose();
        if (k < T) row.segment(nu * k, nu) += cu.row(r).transpose();
        rows.push_back(row);
        is_inequality.push_back(ineq);
      }
    }
  }
  // Least-squares multipliers min |g + J' lambda|; inequalities that come out negative are
  // dropped (lambda = 0) and the rest solved again.
  std::vector<char> keep(rows.size(), 1);
  Vec residual = g;
  for (int pass = 0; pass < 3 && !rows.empty(); ++pass) {
    std::vector<int> idx;
    for (size_t r = 0; r < rows.size(); ++r)
      if (keep[r]) idx.push_back(static_cast<int>(r));
    if (idx.empty()) {
      residual = g;
      break;
    }
    Mat J(static_cast<int>(idx.size()), nu * T);
    for (size_t r = 0; r < idx.size(); ++r) J.row(static_cast<int>(r)) = rows[static_cast<size_t>(idx[r])].transpose();
    const Vec lambda = J.transpose().colPivHouseholderQr().solve(-g);
    residual = g + J.transpose() * lambda;
    bool changed = false;
    for (size_t r = 0; r < idx.size(); ++r)
      if (is_inequality[static_cast<size_t>(idx[r])] && lambda(static_cast<int>(r)) < 0) {
        keep[static_cast<size_t>(idx[r])] = 0;
        changed = true;
      }
    if (!changed) break;
  }
  return residual.cwiseAbs().maxCoeff();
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
    ac.kkt_residual = kkt_residual(br, own, opt.active_tolerance);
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
      if (res.status == SolveStatus::NonFinite) continue;
      if (res.max_violation > opt.solver.constraint_tolerance) continue;
      ++ac.feasible_starts;
      if (res.cost < ac.best_response_cost) {
        ac.best_response_cost = res.cost;
        ac.best_response_controls = start.U;
      }
    }
    ac.improvement = ac.cost - ac.best_response_cost;
    // The floor keeps agents whose cost is ~0 from turning round-off gains into large ratios.
    ac.relative_improvement = ac.improvement / std::max(std::abs(ac.cost), 1e-8);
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
