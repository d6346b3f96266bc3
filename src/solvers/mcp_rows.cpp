#include "mcp_rows.hpp"

#include <algorithm>
#include <cmath>

namespace gameplan::detail {

namespace {
// The index of joint constraint term t in player p's own problem (same source, same label), or -1.
int own_term(const GameKkt& q, size_t t, int p) {
  if (p < 0) return -1;
  const size_t pi = static_cast<size_t>(p);
  const auto& own = q.player[pi]->constraints();
  const auto& term = q.joint.constraints()[t];
  for (size_t i = 0; i < own.size(); ++i)
    if (q.player_sources[pi][i] == q.joint_sources[t] && own[i]->describe() == term->describe())
      return static_cast<int>(i);
  return -1;
}
}  // namespace

McpRows::McpRows(const Game& g, const GameKkt& q) {
  const auto& cons = q.joint.constraints();
  for (size_t t = 0; t < cons.size(); ++t) {
    max_dim = std::max(max_dim, cons[t]->dim());
    const auto& agents = g.constraints[static_cast<size_t>(q.joint_sources[t])].agents;
    const bool eq = cons[t]->kind() == ConstraintKind::Equality;
    for (int k = 0; k <= q.T; ++k) {
      if (!cons[t]->active_at(k, q.T)) continue;
      if (k == 0 && !cons[t]->on_controls()) continue;  // x_0 is given: nothing moves the row
      const int player = agents.empty() ? -1 : agents.front();
      blocks.push_back({static_cast<int>(t), k, count, cons[t]->dim(), agents, cons[t]->curvature_indices(),
                        cons[t]->control_curvature_indices(), player, own_term(q, t, player)});
      count += cons[t]->dim();
      equality.insert(equality.end(), static_cast<size_t>(cons[t]->dim()), eq);
    }
  }
  c = Vec::Zero(count);
  Cx = Mat::Zero(count, q.nx);
  Cu = Mat::Zero(count, q.nu);
  H_ = Mat::Zero(q.nx, q.nx);
  Hu_ = Mat::Zero(q.nu, q.nu);
}

void McpRows::evaluate(const GameKkt& q, const Vec& z) {
  const auto& cons = q.joint.constraints();
  for (const Block& b : blocks) {
    const auto& con = cons[static_cast<size_t>(b.term)];
    const auto xk = q.state(z, b.k);
    const auto uk = q.control(z, b.k);
    con->evaluate(xk, uk, c.segment(b.offset, b.dim));
    con->jacobian(xk, uk, Cx.middleRows(b.offset, b.dim), Cu.middleRows(b.offset, b.dim));
  }
}

void McpRows::add_multiplier_terms(const GameKkt& q, const Vec& lambda, Vec& Fz) const {
  for (const Block& b : blocks) {
    const auto l = lambda.segment(b.offset, b.dim);
    for (int p : b.players) {
      const int uo = q.uoff[static_cast<size_t>(p)], mp = q.m[static_cast<size_t>(p)];
      if (b.k < q.T)
        Fz.segment(q.row_u(b.k) + uo, mp).noalias() += Cu.block(b.offset, uo, b.dim, mp).transpose() * l;
      if (b.k >= 1) Fz.segment(q.row_x(p, b.k), q.nx).noalias() += Cx.middleRows(b.offset, b.dim).transpose() * l;
    }
  }
}

void McpRows::add_curvature(GameKkt& q, const Vec& z, const Vec& lambda, const Block& b) {
  const auto& con = q.joint.constraints()[static_cast<size_t>(b.term)];
  auto& st = q.stages[static_cast<size_t>(b.k)];
  const auto l = lambda.segment(b.offset, b.dim);
  if (b.k >= 1 && !b.curved.empty()) {
    for (int i : b.curved)
      for (int j : b.curved) H_(i, j) = 0.0;
    con->add_curvature(q.state(z, b.k), l, H_);
    for (int p : b.players)
      for (int i : b.curved)
        for (int j : b.curved) st.Qxx[static_cast<size_t>(p)](i, j) += H_(i, j);
  }
  if (b.k < q.T && !b.control_curved.empty()) {
    for (int i : b.control_curved)
      for (int j : b.control_curved) Hu_(i, j) = 0.0;
    con->add_control_curvature(q.control(z, b.k), l, Hu_);
    for (int p : b.players) {
      const int uo = q.uoff[static_cast<size_t>(p)], mp = q.m[static_cast<size_t>(p)];
      for (int i : b.control_curved)
        if (i >= uo && i < uo + mp)
          for (int j : b.control_curved) st.Quu(i, j) += Hu_(i, j);
    }
  }
}

double McpRows::natural_residual(const Vec& Fz, const Vec& lambda) const {
  double worst = 0.0;
  for (int i = 0; i < Fz.size(); ++i) worst = max_keep_nan(worst, std::abs(Fz(i)));
  for (int i = 0; i < count; ++i)
    worst = max_keep_nan(worst, equality[static_cast<size_t>(i)] ? std::abs(c(i)) : std::abs(std::min(-c(i), lambda(i))));
  return worst;
}

void McpRows::gather(const std::vector<std::vector<Mat>>& per_player, Vec& lambda) const {
  lambda.setZero();
  for (const Block& b : blocks)
    if (b.player_term >= 0)
      lambda.segment(b.offset, b.dim) =
          per_player[static_cast<size_t>(b.player)][static_cast<size_t>(b.player_term)].col(b.k).head(b.dim);
}

}  // namespace gameplan::detail
