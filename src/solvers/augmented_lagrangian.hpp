#pragma once
// Internal: the augmented-Lagrangian term of one constraint row, used by the ALTRO-style solver
// (altro.cpp) and the ALGAMES-style one (algames.cpp). Powell-Hestenes-Rockafellar form,
// continuously differentiable, with Gauss-Newton curvature mu on the active rows as ALTRO has:
//   equality   c = 0:  lambda c + mu/2 c^2
//   inequality c <= 0: (max(0, lambda + mu c)^2 - lambda^2) / (2 mu)
// A soft row (Ocp::set_soft: the exact penalty rho max(0, c), rho |c| for an equality) is the
// same with its multiplier boxed in [0, rho] ([-rho, rho]): max over lambda' in the box of
// lambda' c - (lambda' - lambda)^2 / (2 mu), which is the PHR term while lambda + mu c is inside
// the box and grows linearly, with slope rho, beyond it (the method of multipliers on the
// penalty's dual, no slack variables).
#include <algorithm>
#include <limits>

#include <vector>

#include "gameplan/model/constraints.hpp"
#include "gameplan/solvers/ilqr.hpp"
#include "../model/support.hpp"

namespace gameplan::detail {

struct AugmentedRow {
  double value = 0.0;
  double gradient = 0.0;  // d/dc
  double curvature = 0.0;  // Gauss-Newton d2/dc2 (0 on an inactive inequality)
};

/// `cap`: a soft row's price (the multiplier's bound), in the scaled cost's units.
inline AugmentedRow augmented_row(ConstraintKind kind, double c, double lambda, double mu,
                                  double cap = std::numeric_limits<double>::infinity()) {
  AugmentedRow r;
  const double s = lambda + mu * c;
  const double lower = kind == ConstraintKind::Equality ? -cap : 0.0;
  if (s >= cap || s <= lower) {
    const double bound = s >= cap ? cap : lower;  // the box's face the row is priced at
    r.value = bound * c - (bound - lambda) * (bound - lambda) / (2.0 * mu);
    r.gradient = bound;
    return r;
  }
  // (the same number two ways: each as the hard rows have always been evaluated)
  r.value = kind == ConstraintKind::Equality ? lambda * c + 0.5 * mu * c * c : (s * s - lambda * lambda) / (2.0 * mu);
  r.gradient = s;
  r.curvature = mu;
  return r;
}

/// The first-order multiplier update lambda <- lambda + mu c, clamped at 0 for inequalities and
/// into [-cap, cap] / [0, cap] for a soft row.
inline double updated_multiplier(ConstraintKind kind, double c, double lambda, double mu,
                                 double cap = std::numeric_limits<double>::infinity()) {
  const double l = std::min(cap, lambda + mu * c);
  return kind == ConstraintKind::Inequality ? std::max(0.0, l) : std::max(-cap, l);
}

/// A constraint term's multiplier bound in the scaled cost's units (the cost times
/// cost_factor): its soft price (Ocp::set_soft) scaled alike, or none for a hard term.
inline double multiplier_cap(const Ocp& ocp, size_t term, double cost_factor) {
  const double price = ocp.soft_price(term);
  return price > 0 ? price * cost_factor : std::numeric_limits<double>::infinity();
}

/// The problem's cost (times a factor) plus the augmented terms of all its constraints, with
/// Gauss-Newton Hessians mu c' c on the active rows. lambda and mu are per constraint term,
/// dim x (T+1), owned by the caller.
class AugmentedObjective final : public StageObjective {
 public:
  AugmentedObjective(const Ocp& ocp, const std::vector<Mat>& lambda, const std::vector<Mat>& mu,
                     HessianMode mode);
  /// Set the cost's factor (1 / its scale) before each solve (it scales the soft rows' prices).
  void set_cost_factor(double f) {
    base_.set_factor(f);
    factor_ = f;
  }
  /// Adds the constraints' own curvature weighted by their multipliers (the exact Hessian of
  /// the augmented terms instead of Gauss-Newton's).
  void set_constraint_curvature(bool on) { constraint_curvature_ = on; }
  /// The costs' own Hessians: exact, or Gauss-Newton (their indefinite curvature dropped).
  void set_cost_hessian(HessianMode mode) { base_.set_mode(mode); }
  /// Per constraint term, the entries of x and u it reads.
  const std::vector<TermSupport>& supports() const { return supports_; }
  /// To be called after every change of lambda: the pair terms with a non-zero multiplier
  /// are found again, per stage. Until it is first called every pair term is evaluated at
  /// every stage; after, only those within range (Ocp::pair_culling) or priced, which is exact
  /// while the lists are current (a pair term out of range with lambda = 0 adds zero).
  void multipliers_changed();
  double value(int k, const CVecRef& x, const CVecRef& u) const override;
  void derivatives(int k, const CVecRef& x, const CVecRef& u, StageDerivatives& dv) const override;

 private:
  const Ocp& ocp_;
  const std::vector<Mat>& lambda_;
  const std::vector<Mat>& mu_;
  OcpCostObjective base_;
  double factor_ = 1.0;
  // Scratch owned by the solver's objective (the solver is not shared between threads).
  bool constraint_curvature_ = false;
  mutable Vec c_, w_;
  mutable Mat cx_, cu_;
  mutable std::vector<AugmentedRow> rows_;  // the current term's rows
  // Per constraint term, the entries it reads: a pair term reads four of a joint state's, so
  // its updates cost 16 per active row instead of (4N)^2 for N agents.
  std::vector<TermSupport> supports_;
  // Per constraint term, what the stage loops ask of it at every step and row, read once
  // (virtual calls that were ~3 % of a crossing solve's time).
  struct TermShape {
    ConstraintKind kind;
    int dim;
    bool on_controls;
    bool active_at(int k, int horizon) const { return constraint_acts_at(on_controls, k, horizon); }
  };
  std::vector<TermShape> shapes_;
  // The constraint terms to visit at a stage: every term, or (pair culling) the ones the
  // broad phase keeps plus priced_[k], the pair terms with a multiplier at stage k.
  const std::vector<int>* terms_at(int k, const CVecRef& x) const;
  std::vector<int> all_terms_;
  std::vector<std::vector<int>> priced_;
  bool priced_current_ = false;
};

/// lambda <- updated_multiplier(...) at every step where a term acts, and mu <- min(mu *
/// penalty_factor, penalty_max) (penalty_factor 1 keeps the penalties). scratch holds the
/// largest constraint dimension; cost_factor is the objective's (it scales the soft terms'
/// prices).
/// estimate[i](r, k) = the first-order update of lambda[i](r, k) along t (what the multiplier
/// would be after one more update), for every row of every term; zero where a term does not act.
void multiplier_estimates(const Ocp& ocp, const Trajectory& t, const std::vector<Mat>& lambda,
                          const std::vector<Mat>& mu, std::vector<Mat>& estimate, Vec& scratch);
void update_multipliers(const Ocp& ocp, const Trajectory& t, std::vector<Mat>& lambda,
                        std::vector<Mat>& mu, double penalty_factor, double penalty_max, Vec& scratch,
                        double cost_factor = 1.0);

/// max over soft rows of |updated_multiplier(...) - lambda| / mu, in the constraints' units: how
/// far the next update would still move a soft row's multiplier; 0 at a KKT point of the exact
/// penalty (the row kept with its multiplier in the box, or priced at the box's face).
double soft_residual(const Ocp& ocp, const Trajectory& t, const std::vector<Mat>& lambda, const std::vector<Mat>& mu,
                     Vec& scratch, double cost_factor);

/// max over hard inequality rows of |min(-c, max(0, lambda + mu c) / mu)|, in the constraints'
/// units: 0 at a point that is complementary for the multipliers the next update gives.
double complementarity_violation(const Ocp& ocp, const Trajectory& t, const std::vector<Mat>& lambda,
                                 const std::vector<Mat>& mu, Vec& scratch);

}  // namespace gameplan::detail
