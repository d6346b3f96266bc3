#pragma once
// Cost terms of an optimal-control problem. A term reads the joint state and control of the
// problem it belongs to through index lists, so the same description serves the potential OCP
// (all agents free) and a best-response OCP (one agent free, the others fixed).
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "gameplan/types.hpp"

namespace gameplan {

/// Second-order model of one stage: value, gradient and Hessian in (x, u).
struct StageDerivatives {
  double value = 0.0;
  Vec lx, lu;
  Mat lxx, luu, lux;
  /// Non-zero: every entry outside the written support of the problem with this stamp is zero
  /// (Ocp::cost_derivatives then zeroes only that support). resize() and set_zero() reset it;
  /// code that writes other entries must call set_zero() before reusing the buffer.
  std::uint64_t zero_outside_stamp = 0;
  /// When pairs_known: every entry that couples two different blocks of the problem (agents)
  /// lies in a block pair listed in `pairs` (indices into Ocp::blocks(), first < second,
  /// repeats allowed): the pairs the terms that acted coupled. Filled by a problem whose pair
  /// terms are culled (Ocp::pair_culling), else false.
  bool pairs_known = false;
  std::vector<std::pair<int, int>> pairs;
  void resize(int nx, int nu);
  void set_zero();
};

/// Exact Hessians, or Gauss-Newton ones that drop the (indefinite) curvature of distances.
enum class HessianMode { Exact, GaussNewton };

/// Per-time-step multipliers of a term, k = 0..T (entry T scales the terminal part).
/// Empty means 1 at every step.
using TimeScale = std::vector<double>;

class CostTerm {
 public:
  explicit CostTerm(TimeScale scale) : scale_(std::move(scale)) {}
  virtual ~CostTerm() = default;
  /// Stage cost at k < T, terminal cost at k == T (u is then ignored).
  virtual double value(int k, bool terminal, const CVecRef& x, const CVecRef& u) const = 0;
  /// Adds value, gradient and Hessian of the term into d (sized for the whole problem).
  virtual void accumulate(int k, bool terminal, const CVecRef& x, const CVecRef& u,
                          HessianMode mode, StageDerivatives& d) const = 0;
  virtual std::string describe() const = 0;
  /// The entries of x and u the term reads (its Hessian lives on their product), for sparse
  /// transcriptions (IPOPT). False: not known, every entry may be read.
  virtual bool support(std::vector<int>& states, std::vector<int>& controls) const {
    (void)states, (void)controls;
    return false;
  }
  /// True for a term between two positions that vanishes beyond a range (see PairReach).
  virtual bool pair_reach(PairReach& reach) const {
    (void)reach;
    return false;
  }
  double scale(int k) const { return scale_.empty() ? 1.0 : scale_.at(static_cast<size_t>(k)); }

 private:
  TimeScale scale_;
};

using CostPtr = std::shared_ptr<const CostTerm>;

/// s_k * ( 1/2 (x_S - r_k)' Q (x_S - r_k) + 1/2 u_C' R u_C ) for k < T and
/// s_T * 1/2 (x_S - r_T)' Q_T (x_S - r_T) at k = T, where S and C are index lists.
/// The reference r is one column (constant) or T+1 columns; empty means zero.
struct QuadraticCostSpec {
  std::vector<int> state_indices;
  Mat Q, Q_terminal;  // |S| x |S|; an empty matrix means no state term
  Mat reference;      // |S| x 1 or |S| x (T+1); empty = 0
  std::vector<int> control_indices;
  Mat R;              // |C| x |C|; empty = no control term
  TimeScale scale;
  std::string label = "quadratic";
};

class QuadraticCost final : public CostTerm {
 public:
  explicit QuadraticCost(QuadraticCostSpec spec);
  double value(int k, bool terminal, const CVecRef& x, const CVecRef& u) const override;
  void accumulate(int k, bool terminal, const CVecRef& x, const CVecRef& u, HessianMode mode,
                  StageDerivatives& d) const override;
  std::string describe() const override { return spec_.label; }
  bool support(std::vector<int>& states, std::vector<int>& controls) const override;
  /// Replaces the reference (same rows; one column or T+1 columns) between solves, without
  /// rebuilding the problem: how a receding-horizon loop moves an agent's target.
  void set_reference(const Mat& reference);
  const Mat& reference() const { return spec_.reference; }

 private:
  QuadraticCostSpec spec_;
  bool diagonal_Q_ = false, diagonal_Qf_ = false, diagonal_R_ = false;
};

/// The paper's proximity penalty between two positions a and b (Sec. Multi-agent Interactive
/// Planning): s_k * 1{d < d_m} (d - d_m)^2 with d = |p_a - p_b|, at every stage and at T.
class ProximityCost final : public CostTerm {
 public:
  ProximityCost(std::vector<int> position_a, std::vector<int> position_b, double d_m,
                TimeScale scale, std::string label = "proximity",
                PairDerivatives which = PairDerivatives::Both);
  double value(int k, bool terminal, const CVecRef& x, const CVecRef& u) const override;
  void accumulate(int k, bool terminal, const CVecRef& x, const CVecRef& u, HessianMode mode,
                  StageDerivatives& d) const override;
  std::string describe() const override { return label_; }
  bool support(std::vector<int>& states, std::vector<int>& controls) const override;
  bool pair_reach(PairReach& reach) const override {
    reach = {&a_, &b_, d_m_};
    return true;
  }
  double threshold() const { return d_m_; }

 private:
  std::vector<int> a_, b_;
  double d_m_;
  std::string label_;
  PairSides sides_;  // which positions get derivatives
};

/// A lane-centre cost (ilqgames' QuadraticPolyline2Cost): s_k * w/2 * dist(p, polyline)^2 with
/// p = (x_i, x_j) a planar position, at every stage and at T. The Hessian is w n n' on a
/// segment's interior (moving along the lane costs nothing) and w I at a vertex.
class PolylineCost final : public CostTerm {
 public:
  /// points: 2 x K vertices (K >= 2, consecutive vertices distinct).
  PolylineCost(std::vector<int> position, Mat points, double weight, TimeScale scale,
               std::string label = "lane");
  double value(int k, bool terminal, const CVecRef& x, const CVecRef& u) const override;
  void accumulate(int k, bool terminal, const CVecRef& x, const CVecRef& u, HessianMode mode,
                  StageDerivatives& d) const override;
  std::string describe() const override { return label_; }
  bool support(std::vector<int>& states, std::vector<int>& controls) const override;

 private:
  /// Closest point of the polyline to p; `interior` tells whether it lies inside a segment
  /// (then `direction` is that segment's unit direction).
  void closest(double px, double py, double& cx, double& cy, bool& interior, double& dx,
               double& dy) const;
  std::vector<int> pos_;
  Mat pts_;
  double w_;
  std::string label_;
};

/// Distance between two index lists of x (for reporting).
double position_distance(const CVecRef& x, const std::vector<int>& a, const std::vector<int>& b);

}  // namespace gameplan
