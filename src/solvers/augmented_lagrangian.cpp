#include "augmented_lagrangian.hpp"

#include "../ocp/pair_culling.hpp"

namespace gameplan::detail {


AugmentedObjective::AugmentedObjective(const Ocp& ocp, const std::vector<Mat>& lambda,
                                       const std::vector<Mat>& mu, HessianMode mode)
    : ocp_(ocp), lambda_(lambda), mu_(mu), base_(ocp, mode) {
  int max_dim = 1;
  for (const auto& c : ocp.constraints()) max_dim = std::max(max_dim, c->dim());
  c_.resize(max_dim);
  w_.resize(max_dim);
  rows_.resize(static_cast<size_t>(max_dim));
  cx_.resize(max_dim, ocp.state_dim());
  cu_.resize(max_dim, ocp.control_dim());
  for (const auto& c : ocp.constraints()) {
    supports_.push_back(support_or_all(*c, ocp.state_dim(), ocp.control_dim()));
    shapes_.push_back({c->kind(), c->dim(), c->on_controls()});
  }
  all_terms_.resize(ocp.constraints().size());
  for (size_t t = 0; t < all_terms_.size(); ++t) all_terms_[t] = static_cast<int>(t);
  priced_.resize(static_cast<size_t>(ocp.horizon()) + 1);
}

void AugmentedObjective::multipliers_changed() {
  const PairCulling* pc = ocp_.pair_culling();
  if (!pc) return;
  for (auto& p : priced_) p.clear();
  for (int t : pc->pair_constraints()) {
    const Mat& l = lambda_[static_cast<size_t>(t)];
    for (Eigen::Index k = 0; k < l.cols(); ++k)
      if (!(l.col(k).array() == 0.0).all()) priced_[static_cast<size_t>(k)].push_back(t);
  }
  priced_current_ = true;
}

const std::vector<int>* AugmentedObjective::terms_at(int k, const CVecRef& x) const {
  const PairCulling* pc = priced_current_ ? ocp_.pair_culling() : nullptr;
  if (!pc) return &all_terms_;
  static thread_local std::vector<int> terms;
  if (!pc->constraints_at(x, &priced_[static_cast<size_t>(k)], terms)) return &all_terms_;
  return &terms;
}

double AugmentedObjective::value(int k, const CVecRef& x, const CVecRef& u) const {
  double v = base_.value(k, x, u);
  const auto& cons = ocp_.constraints();
  const int T = ocp_.horizon();
  for (int term : *terms_at(k, x)) {
    const size_t t = static_cast<size_t>(term);
    const TermShape& sh = shapes_[t];
    if (!sh.active_at(k, T)) continue;
    auto c = c_.head(sh.dim);
    cons[t]->evaluate(x, u, c);
    const double bound = multiplier_cap(ocp_, t, factor_);
    for (int r = 0; r < sh.dim; ++r) v += augmented_row(sh.kind, c(r), lambda_[t](r, k), mu_[t](r, k), bound).value;
  }
  return v;
}

void AugmentedObjective::derivatives(int k, const CVecRef& x, const CVecRef& u,
                                     StageDerivatives& dv) const {
  base_.derivatives(k, x, u, dv);
  const auto& cons = ocp_.constraints();
  const bool terminal = k == ocp_.horizon();
  const std::vector<int>* terms = terms_at(k, x);
  const PairCulling* pc = terms == &all_terms_ ? nullptr : ocp_.pair_culling();
  if (!pc) dv.pairs_known = false;
  if (dv.pairs_known) {
    const auto& fixed = pc->static_constraint_pairs();
    dv.pairs.insert(dv.pairs.end(), fixed.begin(), fixed.end());
  }
  for (int term : *terms) {
    const size_t t = static_cast<size_t>(term);
    const TermShape& sh = shapes_[t];
    if (!sh.active_at(k, ocp_.horizon())) continue;
    const int d = sh.dim;
    auto c = c_.head(d);
    auto cx = cx_.topRows(d);
    auto cu = cu_.topRows(d);
    cons[t]->evaluate(x, u, c);
    // Inactive inequalities (lambda + mu c <= 0 on every row) contribute nothing: skip their
    // Jacobian, which for far-apart pairs is most of them.
    bool active = sh.kind == ConstraintKind::Equality;
    for (int r = 0; r < d && !active; ++r) active = lambda_[t](r, k) + mu_[t](r, k) * c(r) > 0;
    if (!active) continue;
    if (dv.pairs_known) {
      const BlockPair p = pc->constraint_pair(term);
      if (p.first >= 0) dv.pairs.push_back(p);
    }
    cons[t]->jacobian(x, u, cx, cu);
    const double bound = multiplier_cap(ocp_, t, factor_);
    for (int r = 0; r < d; ++r)
      rows_[static_cast<size_t>(r)] = augmented_row(sh.kind, c(r), lambda_[t](r, k), mu_[t](r, k), bound);
    if (constraint_curvature_) {
      // Exact Hessian of the augmented term: psi'(c) d2c/dx2 besides psi'' c_x' c_x.
      auto w = w_.head(d);
      for (int r = 0; r < d; ++r) w(r) = rows_[static_cast<size_t>(r)].gradient;
      cons[t]->add_curvature(x, w, dv.lxx);
      if (!terminal) cons[t]->add_control_curvature(u, w, dv.luu);
    }
    // Rank-one updates on the term's support only (see supports_).
    const TermSupport& sp = supports_[t];
    for (int r = 0; r < d; ++r) {
      const AugmentedRow& a = rows_[static_cast<size_t>(r)];
      dv.value += a.value;
      if (a.gradient == 0.0 && a.curvature == 0.0) continue;
      for (int i : sp.states) {
        const double ci = cx(r, i);
        dv.lx(i) += a.gradient * ci;
        for (int j : sp.states) dv.lxx(i, j) += a.curvature * ci * cx(r, j);
      }
      if (terminal) continue;
      for (int i : sp.controls) {
        const double ci = cu(r, i);
        dv.lu(i) += a.gradient * ci;
        for (int j : sp.controls) dv.luu(i, j) += a.curvature * ci * cu(r, j);
        for (int j : sp.states) dv.lux(i, j) += a.curvature * ci * cx(r, j);
      }
    }
  }
}

namespace {

// visit(term, step, row, value) for every row of the terms `wanted(term)` picks, at every step
// where the term acts, along t.
template <class Wanted, class Visit>
void for_each_row(const Ocp& ocp, const Trajectory& t, Vec& scratch, const Wanted& wanted, const Visit& visit) {
  const auto& cons = ocp.constraints();
  const int T = ocp.horizon();
  for (size_t i = 0; i < cons.size(); ++i) {
    if (!wanted(i)) continue;
    auto c = scratch.head(cons[i]->dim());
    for (int k = 0; k <= T; ++k) {
      if (!cons[i]->active_at(k, T)) continue;
      cons[i]->evaluate(t.X.col(k), k < T ? CVecRef(t.U.col(k)) : CVecRef(ocp.no_control()), c);
      for (int r = 0; r < c.size(); ++r) visit(i, k, r, c(r));
    }
  }
}

}  // namespace

void update_multipliers(const Ocp& ocp, const Trajectory& t, std::vector<Mat>& lambda,
                        std::vector<Mat>& mu, double penalty_factor, double penalty_max, Vec& scratch,
                        double cost_factor) {
  const auto& cons = ocp.constraints();
  for_each_row(ocp, t, scratch, [](size_t) { return true; }, [&](size_t i, int k, int r, double c) {
    double& m = mu[i](r, k);
    lambda[i](r, k) = updated_multiplier(cons[i]->kind(), c, lambda[i](r, k), m, multiplier_cap(ocp, i, cost_factor));
    m = std::min(m * penalty_factor, penalty_max);
  });
}

void multiplier_estimates(const Ocp& ocp, const Trajectory& t, const std::vector<Mat>& lambda,
                          const std::vector<Mat>& mu, std::vector<Mat>& estimate, Vec& scratch) {
  const auto& cons = ocp.constraints();
  for (size_t i = 0; i < cons.size(); ++i) estimate[i].setZero();
  for_each_row(ocp, t, scratch, [](size_t) { return true; }, [&](size_t i, int k, int r, double c) {
    estimate[i](r, k) = updated_multiplier(cons[i]->kind(), c, lambda[i](r, k), mu[i](r, k), multiplier_cap(ocp, i, 1.0));
  });
}

double soft_residual(const Ocp& ocp, const Trajectory& t, const std::vector<Mat>& lambda, const std::vector<Mat>& mu,
                     Vec& scratch, double cost_factor) {
  const auto& cons = ocp.constraints();
  double worst = 0.0;
  for_each_row(ocp, t, scratch, [&](size_t i) { return ocp.soft_price(i) > 0; }, [&](size_t i, int k, int r, double c) {
    const double l = lambda[i](r, k), m = mu[i](r, k);
    const double moved = updated_multiplier(cons[i]->kind(), c, l, m, multiplier_cap(ocp, i, cost_factor)) - l;
    worst = max_keep_nan(worst, std::abs(moved) / m);
  });
  return worst;
}

double complementarity_violation(const Ocp& ocp, const Trajectory& t, const std::vector<Mat>& lambda,
                                 const std::vector<Mat>& mu, Vec& scratch) {
  const auto& cons = ocp.constraints();
  double worst = 0.0;
  for_each_row(
      ocp, t, scratch,
      [&](size_t i) { return cons[i]->kind() == ConstraintKind::Inequality && !(ocp.soft_price(i) > 0); },
      [&](size_t i, int k, int r, double c) {
        const double m = mu[i](r, k);
        const double priced = std::max(0.0, lambda[i](r, k) + m * c) / m;
        worst = std::max(worst, std::abs(std::min(-c, priced)));
      });
  return worst;
}

}  // namespace gameplan::detail
