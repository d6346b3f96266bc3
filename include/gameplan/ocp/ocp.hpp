#pragma once
// One optimal-control problem over a joint state: block-diagonal dynamics, a sum of cost terms
// and a list of constraints. It knows nothing of games; solvers only ever see an Ocp.
#include <memory>
#include <vector>

#include "gameplan/model/constraints.hpp"
#include "gameplan/model/costs.hpp"
#include "gameplan/model/dynamics.hpp"

namespace gameplan {

namespace detail {
class PairCulling;
}

/// One agent's dynamics inside the joint problem. When `control_offset` is -1 the block's
/// controls are not decision variables: they are replayed from `fixed_controls` (m x T). That is
/// how a best-response problem holds the other agents to their trajectories.
struct DynamicsBlock {
  DynamicsPtr dynamics;
  int state_offset = 0;
  int control_offset = -1;
  Mat fixed_controls;
  /// A fixed block's states along its controls from the initial state (n x (T+1)), filled by
  /// set_initial_state: step() replays them instead of integrating again when the block's
  /// state is the replayed one (every rollout from x0), which leaves a best response's
  /// rollouts the cost of one agent's.
  Mat fixed_states;
};

/// Where a block whose controls are decision variables sits: in the joint state (x), among the
/// free blocks' states only (xc: the coordinates of a Riccati recursion or of a projection that
/// leave fixed blocks out), in the joint controls (u), and its index in Ocp::blocks().
struct FreeBlock {
  int x, xc, n, u, m, block;
};

class Ocp {
 public:
  Ocp(int horizon, double dt);

  /// Appends a block whose controls are decision variables; returns its index.
  int add_free_block(DynamicsPtr dynamics);
  /// Appends a block driven by the given controls (m x T).
  int add_fixed_block(DynamicsPtr dynamics, Mat controls);
  /// Replaces fixed block b's controls (m x T); its replayed states follow at the next
  /// set_initial_state (a receding horizon's predicted obstacles).
  void set_fixed_controls(int block, const Mat& controls);
  void add_cost(CostPtr cost);
  void add_constraint(ConstraintPtr c);
  void set_initial_state(Vec x0);
  /// Records block b's own tracking term, so that its reference can be moved between solves
  /// (receding horizon) without rebuilding the problem. The term must also be one of costs().
  void set_tracking_cost(int block, std::shared_ptr<QuadraticCost> cost);
  /// Block b's tracking term, or nullptr.
  QuadraticCost* tracking_cost(int block) const;

  int horizon() const { return horizon_; }
  double dt() const { return dt_; }
  int state_dim() const { return nx_; }
  int control_dim() const { return nu_; }
  const Vec& initial_state() const { return x0_; }
  const std::vector<DynamicsBlock>& blocks() const { return blocks_; }
  /// The blocks whose controls are decision variables, in order.
  std::vector<FreeBlock> free_blocks() const;
  const std::vector<CostPtr>& costs() const { return costs_; }
  const std::vector<ConstraintPtr>& constraints() const { return constraints_; }
  bool has_constraints() const { return !constraints_.empty(); }
  /// Makes constraint term t soft: an exact penalty, price x max(0, c) per row (an equality's:
  /// price x |c|), in the cost's own units, instead of a constraint. A solution that keeps the
  /// term with multipliers below the price is the hard problem's too (exact penalty); one that
  /// cannot keep it pays for the violation instead of failing. 0 makes it hard again.
  void set_soft(size_t term, double price);
  /// The price of term t, 0 when it is hard.
  double soft_price(size_t term) const { return term < soft_price_.size() ? soft_price_[term] : 0.0; }
  bool has_soft_constraints() const;

  void step(int k, const CVecRef& x, const CVecRef& u, VecRef x_next) const;
  /// The free blocks' part of step(); the fixed blocks' entries of x_next are left as they are.
  /// For a caller whose rollouts all start at x0, which holds them at the replayed states.
  void step_free(int k, const CVecRef& x, const CVecRef& u, VecRef x_next) const;
  /// Block-diagonal Jacobians; A is nx x nx, B is nx x nu (overwritten).
  void linearize(int k, const CVecRef& x, const CVecRef& u, MatRef A, MatRef B) const;
  /// The same, writing only the agents' diagonal blocks: for callers that keep A and B per
  /// stage and zeroed them once (the off-block entries never change).
  void linearize_blocks(int k, const CVecRef& x, const CVecRef& u, MatRef A, MatRef B) const;
  /// X(:,0) = x0, X(:,k+1) = f(X(:,k), U(:,k)).
  void rollout(const Mat& U, Mat& X) const;

  double stage_cost(int k, const CVecRef& x, const CVecRef& u) const;
  double terminal_cost(const CVecRef& x) const;
  /// d is overwritten with the stage (k < T) or terminal (k == T) model. When the problem wrote
  /// d last (StageDerivatives::zero_outside_stamp), only the entries its terms write are zeroed:
  /// most of a best response's joint-size buffer is entries no term writes.
  void cost_derivatives(int k, const CVecRef& x, const CVecRef& u, HessianMode mode,
                        StageDerivatives& d) const;
  double total_cost(const Trajectory& t) const;
  /// Largest violation of any hard constraint along the trajectory (0 when there are none).
  double max_violation(const Trajectory& t) const;
  /// The same with caller-owned scratch of at least the largest constraint dimension.
  double max_violation(const Trajectory& t, Vec& scratch) const;

  /// A zero vector of control size, used as the (ignored) control at the terminal step.
  const Vec& no_control() const { return zero_u_; }

  /// The broad phase over the problem's pair terms (src/ocp/pair_culling.hpp), built at the
  /// first call after the last term was added; nullptr when it is off or would not pay (few
  /// agents). Costs, constraint violations and the augmented Lagrangian skip the pair terms it
  /// finds out of range, which is exact.
  const detail::PairCulling* pair_culling() const;
  /// On by default; off evaluates every term at every stage (the same iterates: for comparing).
  void set_pair_culling(bool on);

 private:
  int horizon_;
  double dt_;
  int nx_ = 0, nu_ = 0;
  Vec x0_, zero_u_;
  std::vector<DynamicsBlock> blocks_;
  std::vector<CostPtr> costs_;
  std::vector<ConstraintPtr> constraints_;
  std::vector<double> soft_price_;  // per constraint term (shorter: the rest are hard)
  std::vector<std::shared_ptr<QuadraticCost>> tracking_;
  // The entries of x and u any term writes derivatives into (union of the costs' and the
  // constraints' supports), sorted; all of them when a term declares no support.
  void add_written(const std::vector<int>& states, const std::vector<int>& controls, bool known);
  bool written_all_ = false;
  std::vector<int> written_x_, written_u_;
  std::uint64_t stamp_;  // unique to this problem's terms (a new one whenever one is added)
  struct CullingCache;
  std::shared_ptr<CullingCache> culling_;  // rebuilt lazily after the terms change
  bool culling_on_ = true;
  void terms_changed();
};

/// Control sensitivities of the rollout, S = d(x_0..x_T)/d(u_0..u_{T-1}), stacked as
/// nx (T+1) x nu T (block row k is dx_k/dU). S, A and B are resized only when their sizes differ.
void rollout_sensitivities(const Ocp& ocp, const Trajectory& t, Mat& S, Mat& A, Mat& B);

}  // namespace gameplan
