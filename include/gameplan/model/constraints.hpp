#pragma once
// Constraints of an optimal-control problem: c(x_k, u_k) <= 0 or c(x_k, u_k) = 0, with
// analytic Jacobians. Like cost terms they address the problem's vectors by index lists.
#include <memory>
#include <string>
#include <vector>

#include "gameplan/types.hpp"

namespace gameplan {

enum class ConstraintKind { Inequality, Equality };

/// Control constraints act at k = 0..T-1; state constraints at k = 1..T (x_0 is given).
inline bool constraint_acts_at(bool on_controls, int k, int horizon) {
  return on_controls ? k < horizon : k >= 1 && k <= horizon;
}

class ConstraintTerm {
 public:
  virtual ~ConstraintTerm() = default;
  virtual int dim() const = 0;
  virtual ConstraintKind kind() const = 0;
  /// Control constraints act at k = 0..T-1; state constraints at k = 1..T (x_0 is given).
  virtual bool on_controls() const = 0;
  bool active_at(int k, int horizon) const { return constraint_acts_at(on_controls(), k, horizon); }
  virtual void evaluate(const CVecRef& x, const CVecRef& u, VecRef c) const = 0;
  /// cx is dim x nx, cu is dim x nu of the whole problem; both are overwritten.
  virtual void jacobian(const CVecRef& x, const CVecRef& u, MatRef cx, MatRef cu) const = 0;
  virtual std::string describe() const = 0;
  /// Hxx += sum_r w_r d^2 c_r / dx^2 (the state curvature, for Newton methods on the KKT
  /// conditions), touching only the entries curvature_indices() x curvature_indices().
  /// Linear constraints (the default) have none.
  virtual void add_curvature(const CVecRef& x, const CVecRef& w, MatRef Hxx) const {
    (void)x, (void)w, (void)Hxx;
  }
  virtual std::vector<int> curvature_indices() const { return {}; }
  /// Huu += sum_r w_r d^2 c_r / du^2 (control curvature, e.g. a speed norm on velocities),
  /// touching only control_curvature_indices() x control_curvature_indices().
  virtual void add_control_curvature(const CVecRef& u, const CVecRef& w, MatRef Huu) const {
    (void)u, (void)w, (void)Huu;
  }
  virtual std::vector<int> control_curvature_indices() const { return {}; }
  /// The entries of x and u the term reads, i.e. its Jacobian's sparsity, for sparse
  /// transcriptions (IPOPT). False: not known, every entry may be read.
  virtual bool support(std::vector<int>& states, std::vector<int>& controls) const {
    (void)states, (void)controls;
    return false;
  }
  /// True for an inequality between two positions whose rows are <= 0 beyond a range (see
  /// PairReach).
  virtual bool pair_reach(PairReach& reach) const {
    (void)reach;
    return false;
  }
};

using ConstraintPtr = std::shared_ptr<const ConstraintTerm>;

/// Collision avoidance on squared distance (no sqrt singularity), in metres:
/// (d_min^2 - |p_a - p_b|^2) / (2 d_min) <= 0, which is d_min - d to first order.
class MinDistanceConstraint final : public ConstraintTerm {
 public:
  MinDistanceConstraint(std::vector<int> a, std::vector<int> b, double d_min, std::string label,
                        PairDerivatives which = PairDerivatives::Both);
  int dim() const override { return 1; }
  ConstraintKind kind() const override { return ConstraintKind::Inequality; }
  bool on_controls() const override { return false; }
  void evaluate(const CVecRef& x, const CVecRef& u, VecRef c) const override;
  void jacobian(const CVecRef& x, const CVecRef& u, MatRef cx, MatRef cu) const override;
  void add_curvature(const CVecRef& x, const CVecRef& w, MatRef Hxx) const override;
  std::vector<int> curvature_indices() const override;
  bool support(std::vector<int>& states, std::vector<int>& controls) const override;
  bool pair_reach(PairReach& reach) const override {
    reach = {&a_, &b_, d_min_};
    return true;
  }
  std::string describe() const override { return label_; }

 private:
  std::vector<int> a_, b_;
  double d_min_;
  std::string label_;
  PairSides sides_;  // which positions get derivatives
};

/// A rod of fixed length between two agents: (|p_a - p_b|^2 - L^2) / (2 L) = 0, ~ d - L.
class DistanceEqualityConstraint final : public ConstraintTerm {
 public:
  DistanceEqualityConstraint(std::vector<int> a, std::vector<int> b, double length,
                             std::string label, PairDerivatives which = PairDerivatives::Both);
  int dim() const override { return 1; }
  ConstraintKind kind() const override { return ConstraintKind::Equality; }
  bool on_controls() const override { return false; }
  void evaluate(const CVecRef& x, const CVecRef& u, VecRef c) const override;
  void jacobian(const CVecRef& x, const CVecRef& u, MatRef cx, MatRef cu) const override;
  void add_curvature(const CVecRef& x, const CVecRef& w, MatRef Hxx) const override;
  std::vector<int> curvature_indices() const override;
  bool support(std::vector<int>& states, std::vector<int>& controls) const override;
  std::string describe() const override { return label_; }

 private:
  std::vector<int> a_, b_;
  double length_;
  std::string label_;
  PairSides sides_;
};

/// lower <= v_I <= upper on controls (on_controls = true) or states; infinite bounds are skipped.
class BoxConstraint final : public ConstraintTerm {
 public:
  BoxConstraint(bool on_controls, std::vector<int> indices, Vec lower, Vec upper,
                std::string label);
  int dim() const override { return static_cast<int>(rows_.size()); }
  ConstraintKind kind() const override { return ConstraintKind::Inequality; }
  bool on_controls() const override { return on_controls_; }
  void evaluate(const CVecRef& x, const CVecRef& u, VecRef c) const override;
  void jacobian(const CVecRef& x, const CVecRef& u, MatRef cx, MatRef cu) const override;
  bool support(std::vector<int>& states, std::vector<int>& controls) const override;
  std::string describe() const override { return label_; }

 private:
  struct Row {
    int index;     // into x or u
    double sign;   // +1: v - bound <= 0, -1: bound - v <= 0
    double bound;
  };
  bool on_controls_;
  std::vector<Row> rows_;
  std::string label_;
};

/// A bound on a speed itself, not per axis: |v_I| <= v_max on control entries I (a velocity
/// input) or state entries I, written as (|v_I|^2 - v_max^2) / (2 v_max) <= 0 (~ |v| - v_max,
/// m/s, and smooth at v = 0).
class SpeedLimitConstraint final : public ConstraintTerm {
 public:
  SpeedLimitConstraint(bool on_controls, std::vector<int> indices, double v_max, std::string label);
  int dim() const override { return 1; }
  ConstraintKind kind() const override { return ConstraintKind::Inequality; }
  bool on_controls() const override { return on_controls_; }
  void evaluate(const CVecRef& x, const CVecRef& u, VecRef c) const override;
  void jacobian(const CVecRef& x, const CVecRef& u, MatRef cx, MatRef cu) const override;
  void add_curvature(const CVecRef& x, const CVecRef& w, MatRef Hxx) const override;
  std::vector<int> curvature_indices() const override;
  void add_control_curvature(const CVecRef& u, const CVecRef& w, MatRef Huu) const override;
  std::vector<int> control_curvature_indices() const override;
  bool support(std::vector<int>& states, std::vector<int>& controls) const override;
  std::string describe() const override { return label_; }

 private:
  bool on_controls_;
  std::vector<int> idx_;
  double v_max_;
  std::string label_;
};

/// Point a keeps out of a vertical cylinder centred on b's position (radius r, height h: the
/// paper's people as cylinders): violated only while horizontally within r *and* vertically
/// within h/2. c = min(c_h, c_v) <= 0 with c_h = (r^2 - d_xy^2) / (2 r) (~ r - d_xy) and
/// c_v = h/2 - |z_a - z_b|; positions are 3-D (x, y, z). The min is smooth wherever one piece is
/// strictly smaller; at a tie the horizontal piece is used.
class CylinderClearanceConstraint final : public ConstraintTerm {
 public:
  CylinderClearanceConstraint(std::vector<int> a, std::vector<int> b, double radius, double height,
                              std::string label, PairDerivatives which = PairDerivatives::Both);
  int dim() const override { return 1; }
  ConstraintKind kind() const override { return ConstraintKind::Inequality; }
  bool on_controls() const override { return false; }
  void evaluate(const CVecRef& x, const CVecRef& u, VecRef c) const override;
  void jacobian(const CVecRef& x, const CVecRef& u, MatRef cx, MatRef cu) const override;
  void add_curvature(const CVecRef& x, const CVecRef& w, MatRef Hxx) const override;
  std::vector<int> curvature_indices() const override;
  bool support(std::vector<int>& states, std::vector<int>& controls) const override;
  std::string describe() const override { return label_; }

 private:
  double horizontal(const CVecRef& x) const;
  double vertical(const CVecRef& x) const;
  std::vector<int> a_, b_;
  double radius_, height_;
  std::string label_;
  PairSides sides_;
};

/// Violation of one constraint value: max(c, 0) for inequalities, |c| for equalities.
double violation(ConstraintKind kind, double c);

}  // namespace gameplan
