#pragma once
// Constraints of an optimal-control problem: c(x_k, u_k) <= 0 or c(x_k, u_k) = 0, with
// analytic Jacobians. Like cost terms they address the problem's vectors by index lists.
#include <memory>
#include <string>
#include <vector>

#include "gameplan/types.hpp"

namespace gameplan {

enum class ConstraintKind { Inequality, Equality };

class ConstraintTerm {
 public:
  virtual ~ConstraintTerm() = default;
  virtual int dim() const = 0;
  virtual ConstraintKind kind() const = 0;
  /// Control constraints act at k = 0..T-1; state constraints at k = 1..T (x_0 is given).
  virtual bool on_controls() const = 0;
  bool active_at(int k, int horizon) const {
    return on_controls() ? k < horizon : k >= 1 && k <= horizon;
  }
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
};

using ConstraintPtr = std::shared_ptr<const ConstraintTerm>;

/// Collision avoidance on squared distance (no sqrt singularity), in metres:
/// (d_min^2 - |p_a - p_b|^2) / (2 d_min) <= 0, which is d_min - d to first order.
class MinDistanceConstraint final : public ConstraintTerm {
 public:
  MinDistanceConstraint(std::vector<int> a, std::vector<int> b, double d_min, std::string label);
  int dim() const override { return 1; }
  ConstraintKind kind() const override { return ConstraintKind::Inequality; }
  bool on_controls() const override { return false; }
  void evaluate(const CVecRef& x, const CVecRef& u, VecRef c) const override;
  void jacobian(const CVecRef& x, const CVecRef& u, MatRef cx, MatRef cu) const override;
  void add_curvature(const CVecRef& x, const CVecRef& w, MatRef Hxx) const override;
  std::vector<int> curvature_indices() const override;
  std::string describe() const override { return label_; }

 private:
  std::vector<int> a_, b_;
  double d_min_;
  std::string label_;
};

/// A rod of fixed length between two agents: (|p_a - p_b|^2 - L^2) / (2 L) = 0, ~ d - L.
class DistanceEqualityConstraint final : public ConstraintTerm {
 public:
  DistanceEqualityConstraint(std::vector<int> a, std::vector<int> b, double length,
                             std::string label);
  int dim() const override { return 1; }
  ConstraintKind kind() const override { return ConstraintKind::Equality; }
  bool on_controls() const override { return false; }
  void evaluate(const CVecRef& x, const CVecRef& u, VecRef c) const override;
  void jacobian(const CVecRef& x, const CVecRef& u, MatRef cx, MatRef cu) const override;
  void add_curvature(const CVecRef& x, const CVecRef& w, MatRef Hxx) const override;
  std::vector<int> curvature_indices() const override;
  std::string describe() const override { return label_; }

 private:
  std::vector<int> a_, b_;
  double length_;
  std::string label_;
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

/// Violation of one constraint value: max(c, 0) for inequalities, |c| for equalities.
double violation(ConstraintKind kind, double c);

}  // namespace gameplan
