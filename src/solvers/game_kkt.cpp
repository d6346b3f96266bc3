#include "game_kkt.hpp"

#include <stdexcept>

#include "../game/game_terms.hpp"

namespace gameplan::detail {

GameKkt::GameKkt(const Game& g) : joint(g.horizon, g.dt) {
  g.validate();
  N = g.num_agents();
  T = g.horizon;
  for (const auto& a : g.agents) joint.add_free_block(a.dynamics);
  joint.set_initial_state(g.joint_initial_state());
  const AgentLayout layout = all_free_layout(g);
  add_shared_constraints(g, layout, -1, joint, &joint_sources);
  nx = joint.state_dim();
  nu = joint.control_dim();
  stride = nu + nx + N * nx;
  uoff = g.control_offsets();
  for (int p = 0; p < N; ++p) {
    auto ocp = std::make_unique<Ocp>(g.horizon, g.dt);
    for (const auto& a : g.agents) ocp->add_free_block(a.dynamics);
    ocp->set_initial_state(g.joint_initial_state());
    add_agent_cost(g, layout, p, *ocp);
    std::vector<int> sources;
    add_shared_constraints(g, layout, p, *ocp, &sources);
    player.push_back(std::move(ocp));
    player_sources.push_back(std::move(sources));
    m.push_back(g.agents[static_cast<size_t>(p)].dynamics->control_dim());
    n.push_back(g.agents[static_cast<size_t>(p)].dynamics->state_dim());
    xoff.push_back(joint.blocks()[static_cast<size_t>(p)].state_offset);
    if (joint.blocks()[static_cast<size_t>(p)].control_offset != uoff[static_cast<size_t>(p)])
      throw std::logic_error("game kkt: agent blocks out of order");
  }
  d.resize(nx, nu);
  A = Mat::Zero(nx, nx);
  B = Mat::Zero(nx, nu);
  Hxx = Mat::Zero(nx, nx);
  Hux = Mat::Zero(nu, nx);
  Huu = Mat::Zero(nu, nu);
  int largest = 1, max_dim = 1;
  for (const auto& a : g.agents)
    largest = std::max(largest, a.dynamics->state_dim() + a.dynamics->control_dim());
  for (const auto& c : joint.constraints()) max_dim = std::max(max_dim, c->dim());
  Hb = Mat::Zero(largest, largest);
  f = Vec::Zero(nx);
  x0 = g.joint_initial_state();
  zero_u = Vec::Zero(nu);
  scratch = Vec::Zero(max_dim);
  stages.resize(static_cast<size_t>(T + 1));
  for (auto& s : stages) {
    s.A = Mat::Zero(nx, nx);
    s.B = Mat::Zero(nx, nu);
    s.Quu = Mat::Zero(nu, nu);
    s.Qux = Mat::Zero(nu, nx);
    s.Qxx.assign(static_cast<size_t>(N), Mat::Zero(nx, nx));
    s.Qxu.assign(static_cast<size_t>(N), Mat::Zero(nx, nu));
  }
}

void GameKkt::from_controls(const Mat& U, Vec& z) {
  Mat X;
  joint.rollout(U, X);
  z.head(stage_unknowns()).setZero();
  for (int k = 0; k < T; ++k) {
    z.segment(u(k), nu) = U.col(k);
    z.segment(x(k + 1), nx) = X.col(k + 1);
  }
}

void GameKkt::to_trajectory(const Vec& z, Trajectory& traj) const {
  traj.X.resize(nx, T + 1);
  traj.U.resize(nu, T);
  traj.X.col(0) = x0;
  for (int k = 0; k < T; ++k) {
    traj.U.col(k) = z.segment(u(k), nu);
    traj.X.col(k + 1) = z.segment(x(k + 1), nx);
  }
}

void GameKkt::residual(const Vec& z, Vec& G) {
  G.head(stage_unknowns()).setZero();
  for (int k = 0; k <= T; ++k) {
    const auto xk = state(z, k);
    const auto uk = control(z, k);
    if (k < T) {
      joint.step(k, xk, uk, f);
      G.segment(row_dyn(k), nx) = f - z.segment(x(k + 1), nx);
      joint.linearize(k, xk, uk, A, B);
    }
    for (int p = 0; p < N; ++p) {
      objective[static_cast<size_t>(p)]->derivatives(k, xk, uk, d);
      const int uo = uoff[static_cast<size_t>(p)], mp = m[static_cast<size_t>(p)];
      if (k >= 1) G.segment(row_x(p, k), nx) += d.lx;
      if (k < T) {
        const auto mk = z.segment(mu(p, k), nx);
        G.segment(row_u(k) + uo, mp) = d.lu.segment(uo, mp);
        G.segment(row_u(k) + uo, mp).noalias() += B.middleCols(uo, mp).transpose() * mk;
        if (k >= 1) G.segment(row_x(p, k), nx).noalias() += A.transpose() * mk;
      }
      if (k >= 1) G.segment(row_x(p, k), nx) -= z.segment(mu(p, k - 1), nx);
    }
  }
}

void GameKkt::linearize(const Vec& z, double reg) {
  for (int k = 0; k <= T; ++k) {
    StageBlocks& s = stages[static_cast<size_t>(k)];
    const auto xk = state(z, k);
    const auto uk = control(z, k);
    if (k < T) joint.linearize(k, xk, uk, s.A, s.B);
    for (int p = 0; p < N; ++p) {
      const size_t pi = static_cast<size_t>(p);
      objective[pi]->derivatives(k, xk, uk, d);
      const int uo = uoff[pi], mp = m[pi];
      if (k < T) {
        dynamics_curvature(z, p, k);
        s.Quu.middleRows(uo, mp) = d.luu.middleRows(uo, mp) + Huu.middleRows(uo, mp);
        s.Qux.middleRows(uo, mp) = d.lux.middleRows(uo, mp) + Hux.middleRows(uo, mp);
      }
      if (k >= 1) {
        if (k < T) {
          s.Qxx[pi] = d.lxx + Hxx;
          s.Qxu[pi] = (d.lux + Hux).transpose();
        } else {
          s.Qxx[pi] = d.lxx;
        }
      }
    }
  }
  for (int p = 0; p < N; ++p) shift_primal(p, reg);
}

void GameKkt::shift_primal(int p, double delta) {
  const size_t pi = static_cast<size_t>(p);
  const int uo = uoff[pi], mp = m[pi];
  for (int k = 0; k <= T; ++k) {
    StageBlocks& s = stages[static_cast<size_t>(k)];
    if (k < T) s.Quu.block(uo, uo, mp, mp).diagonal().array() += delta;
    if (k >= 1) s.Qxx[pi].diagonal().array() += delta;
  }
}

void GameKkt::measure(const Vec& G, double& optimality, double& dynamics) const {
  optimality = dynamics = 0.0;
  for (int k = 0; k < T; ++k) {
    dynamics = max_keep_nan(dynamics, G.segment(row_dyn(k), nx).cwiseAbs().maxCoeff());
    optimality = max_keep_nan(optimality, G.segment(row_u(k), nu).cwiseAbs().maxCoeff());
    optimality = max_keep_nan(optimality, G.segment(row_x(0, k + 1), N * nx).cwiseAbs().maxCoeff());
  }
}

void GameKkt::dynamics_curvature(const Vec& z, int p, int k) {
  Hxx.setZero();
  Hux.setZero();
  Huu.setZero();
  const auto xk = state(z, k);
  const auto uk = control(z, k);
  const auto mk = z.segment(mu(p, k), nx);
  for (const auto& b : joint.blocks()) {
    const int bn = b.dynamics->state_dim(), bm = b.dynamics->control_dim();
    auto H = Hb.topLeftCorner(bn + bm, bn + bm);
    b.dynamics->second_order(xk.segment(b.state_offset, bn), uk.segment(b.control_offset, bm),
                             mk.segment(b.state_offset, bn), H);
    Hxx.block(b.state_offset, b.state_offset, bn, bn) = H.topLeftCorner(bn, bn);
    Hux.block(b.control_offset, b.state_offset, bm, bn) = H.bottomLeftCorner(bm, bn);
    Huu.block(b.control_offset, b.control_offset, bm, bm) = H.bottomRightCorner(bm, bm);
  }
}

void FixedPatternMatrix::build(int n, const std::vector<Eigen::Triplet<double>>& entries) {
  J_.resize(n, n);
  J_.setFromTriplets(entries.begin(), entries.end());
  J_.makeCompressed();
  slot_.clear();
  slot_.reserve(entries.size());
  for (const auto& t : entries) {
    const int* begin = J_.innerIndexPtr() + J_.outerIndexPtr()[t.col()];
    const int* end = J_.innerIndexPtr() + J_.outerIndexPtr()[t.col() + 1];
    slot_.push_back(static_cast<int>(std::lower_bound(begin, end, t.row()) - J_.innerIndexPtr()));
  }
}

}  // namespace gameplan::detail
