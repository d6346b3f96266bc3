#include "gameplan/model/constraints.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gameplan {

namespace {
void check_positions(const std::vector<int>& a, const std::vector<int>& b, const std::string& l) {
  if (a.size() != b.size() || a.empty())
    throw std::invalid_argument(l + ": both agents need positions of the same dimension");
}
double squared_distance(const CVecRef& x, const std::vector<int>& a, const std::vector<int>& b) {
  double d2 = 0.0;
  for (size_t r = 0; r < a.size(); ++r) d2 += (x(a[r]) - x(b[r])) * (x(a[r]) - x(b[r]));
  return d2;
}
// Jacobian of s * |p_a - p_b|^2 written into row 0 of cx (the columns of the positions with
// derivatives).
void squared_distance_jacobian(const CVecRef& x, const std::vector<int>& a,
                               const std::vector<int>& b, double s, PairSides sides, MatRef cx) {
  for (size_t r = 0; r < a.size(); ++r) {
    const double e = x(a[r]) - x(b[r]);
    if (sides.first) cx(0, a[r]) += 2.0 * s * e;
    if (sides.second) cx(0, b[r]) -= 2.0 * s * e;
  }
}
// Hxx += s * d^2 |p_a - p_b|^2 = 2 s [I -I; -I I] on the position entries with derivatives.
void add_squared_distance_curvature(const std::vector<int>& a, const std::vector<int>& b, double s,
                                    PairSides sides, MatRef Hxx) {
  for (size_t r = 0; r < a.size(); ++r) {
    if (sides.first) Hxx(a[r], a[r]) += 2.0 * s;
    if (sides.second) Hxx(b[r], b[r]) += 2.0 * s;
    if (sides.first && sides.second) {
      Hxx(a[r], b[r]) -= 2.0 * s;
      Hxx(b[r], a[r]) -= 2.0 * s;
    }
  }
}
}  // namespace

double violation(ConstraintKind kind, double c) {
  return kind == ConstraintKind::Equality ? std::abs(c) : std::max(c, 0.0);
}

MinDistanceConstraint::MinDistanceConstraint(std::vector<int> a, std::vector<int> b, double d_min,
                                             std::string label, PairDerivatives which)
    : a_(std::move(a)), b_(std::move(b)), d_min_(d_min), label_(std::move(label)),
      sides_(which) {
  check_positions(a_, b_, label_);
  if (!(d_min > 0) || !std::isfinite(d_min))
    throw std::invalid_argument(label_ + ": minimum distance must be positive");
}

// Written on squared distance (no sqrt singularity at d = 0) and divided by 2 d_min, so that
// c ~ d_min - d near the boundary: a violation in metres, and a Jacobian of unit size whatever
// the distance (a 6 m clearance is not a 36 m^2 quantity).
void MinDistanceConstraint::evaluate(const CVecRef& x, const CVecRef&, VecRef c) const {
  c(0) = (d_min_ * d_min_ - squared_distance(x, a_, b_)) / (2.0 * d_min_);
}

void MinDistanceConstraint::jacobian(const CVecRef& x, const CVecRef&, MatRef cx,
                                     MatRef cu) const {
  cx.setZero();
  cu.setZero();
  squared_distance_jacobian(x, a_, b_, -1.0 / (2.0 * d_min_), sides_, cx);
}

DistanceEqualityConstraint::DistanceEqualityConstraint(std::vector<int> a, std::vector<int> b,
                                                       double length, std::string label,
                                                       PairDerivatives which)
    : a_(std::move(a)), b_(std::move(b)), length_(length), label_(std::move(label)),
      sides_(which) {
  check_positions(a_, b_, label_);
  if (!(length > 0) || !std::isfinite(length))
    throw std::invalid_argument(label_ + ": length must be positive");
}

void DistanceEqualityConstraint::evaluate(const CVecRef& x, const CVecRef&, VecRef c) const {
  c(0) = (squared_distance(x, a_, b_) - length_ * length_) / (2.0 * length_);  // ~ d - L, metres
}

void DistanceEqualityConstraint::jacobian(const CVecRef& x, const CVecRef&, MatRef cx,
                                          MatRef cu) const {
  cx.setZero();
  cu.setZero();
  squared_distance_jacobian(x, a_, b_, 1.0 / (2.0 * length_), sides_, cx);
}

void MinDistanceConstraint::add_curvature(const CVecRef&, const CVecRef& w, MatRef Hxx) const {
  add_squared_distance_curvature(a_, b_, -w(0) / (2.0 * d_min_), sides_, Hxx);
}
std::vector<int> MinDistanceConstraint::curvature_indices() const { return sides_.entries(a_, b_); }

void DistanceEqualityConstraint::add_curvature(const CVecRef&, const CVecRef& w, MatRef Hxx) const {
  add_squared_distance_curvature(a_, b_, w(0) / (2.0 * length_), sides_, Hxx);
}
std::vector<int> DistanceEqualityConstraint::curvature_indices() const { return sides_.entries(a_, b_); }

bool MinDistanceConstraint::support(std::vector<int>& states, std::vector<int>& controls) const {
  states = sides_.entries(a_, b_);
  controls.clear();
  return true;
}
bool DistanceEqualityConstraint::support(std::vector<int>& states, std::vector<int>& controls) const {
  states = sides_.entries(a_, b_);
  controls.clear();
  return true;
}

BoxConstraint::BoxConstraint(bool on_controls, std::vector<int> indices, Vec lower, Vec upper,
                             std::string label)
    : on_controls_(on_controls), label_(std::move(label)) {
  if (lower.size() != static_cast<Eigen::Index>(indices.size()) || upper.size() != lower.size())
    throw std::invalid_argument(label_ + ": bounds must have one entry per index");
  for (size_t r = 0; r < indices.size(); ++r) {
    const auto i = static_cast<Eigen::Index>(r);
    if (std::isnan(lower(i)) || std::isnan(upper(i)) || lower(i) > upper(i))
      throw std::invalid_argument(label_ + ": lower bound above upper bound (or NaN)");
    if (std::isfinite(upper(i))) rows_.push_back({indices[r], 1.0, upper(i)});
    if (std::isfinite(lower(i))) rows_.push_back({indices[r], -1.0, lower(i)});
  }
}

void BoxConstraint::evaluate(const CVecRef& x, const CVecRef& u, VecRef c) const {
  const CVecRef& v = on_controls_ ? u : x;
  for (size_t r = 0; r < rows_.size(); ++r)
    c(static_cast<Eigen::Index>(r)) = rows_[r].sign * (v(rows_[r].index) - rows_[r].bound);
}

void BoxConstraint::jacobian(const CVecRef&, const CVecRef&, MatRef cx, MatRef cu) const {
  cx.setZero();
  cu.setZero();
  MatRef& J = on_controls_ ? cu : cx;
  for (size_t r = 0; r < rows_.size(); ++r)
    J(static_cast<Eigen::Index>(r), rows_[r].index) = rows_[r].sign;
}

bool BoxConstraint::support(std::vector<int>& states, std::vector<int>& controls) const {
  std::vector<int>& v = on_controls_ ? controls : states;
  (on_controls_ ? states : controls).clear();
  v.clear();
  for (const Row& r : rows_)
    if (std::find(v.begin(), v.end(), r.index) == v.end()) v.push_back(r.index);
  return true;
}

SpeedLimitConstraint::SpeedLimitConstraint(bool on_controls, std::vector<int> indices, double v_max,
                                           std::string label)
    : on_controls_(on_controls), idx_(std::move(indices)), v_max_(v_max), label_(std::move(label)) {
  if (idx_.empty()) throw std::invalid_argument(label_ + ": a speed limit needs at least one entry");
  if (!(v_max > 0) || !std::isfinite(v_max))
    throw std::invalid_argument(label_ + ": the speed limit must be a positive number");
}

void SpeedLimitConstraint::evaluate(const CVecRef& x, const CVecRef& u, VecRef c) const {
  const CVecRef& v = on_controls_ ? u : x;
  double s2 = 0.0;
  for (int i : idx_) s2 += v(i) * v(i);
  c(0) = (s2 - v_max_ * v_max_) / (2.0 * v_max_);
}

void SpeedLimitConstraint::jacobian(const CVecRef& x, const CVecRef& u, MatRef cx, MatRef cu) const {
  cx.setZero();
  cu.setZero();
  const CVecRef& v = on_controls_ ? u : x;
  MatRef& J = on_controls_ ? cu : cx;
  for (int i : idx_) J(0, i) = v(i) / v_max_;
}

void SpeedLimitConstraint::add_curvature(const CVecRef&, const CVecRef& w, MatRef Hxx) const {
  if (on_controls_) return;
  for (int i : idx_) Hxx(i, i) += w(0) / v_max_;
}
std::vector<int> SpeedLimitConstraint::curvature_indices() const {
  return on_controls_ ? std::vector<int>{} : idx_;
}
void SpeedLimitConstraint::add_control_curvature(const CVecRef&, const CVecRef& w, MatRef Huu) const {
  if (!on_controls_) return;
  for (int i : idx_) Huu(i, i) += w(0) / v_max_;
}
std::vector<int> SpeedLimitConstraint::control_curvature_indices() const {
  return on_controls_ ? idx_ : std::vector<int>{};
}
bool SpeedLimitConstraint::support(std::vector<int>& states, std::vector<int>& controls) const {
  states.clear();
  controls.clear();
  (on_controls_ ? controls : states) = idx_;
  return true;
}

CylinderClearanceConstraint::CylinderClearanceConstraint(std::vector<int> a, std::vector<int> b,
                                                         double radius, double height,
                                                         std::string label, PairDerivatives which)
    : a_(std::move(a)), b_(std::move(b)), radius_(radius), height_(height), label_(std::move(label)),
      sides_(which) {
  if (a_.size() != 3 || b_.size() != 3)
    throw std::invalid_argument(label_ + ": a cylinder clearance needs 3-D positions (x, y, z) for both agents");
  if (!(radius > 0) || !std::isfinite(radius))
    throw std::invalid_argument(label_ + ": the cylinder radius must be a positive number");
  if (!(height > 0) || !std::isfinite(height))
    throw std::invalid_argument(label_ + ": the cylinder height must be a positive number");
}

double CylinderClearanceConstraint::horizontal(const CVecRef& x) const {
  const double dx = x(a_[0]) - x(b_[0]), dy = x(a_[1]) - x(b_[1]);
  return (radius_ * radius_ - dx * dx - dy * dy) / (2.0 * radius_);
}
double CylinderClearanceConstraint::vertical(const CVecRef& x) const {
  return 0.5 * height_ - std::abs(x(a_[2]) - x(b_[2]));
}

void CylinderClearanceConstraint::evaluate(const CVecRef& x, const CVecRef&, VecRef c) const {
  c(0) = std::min(horizontal(x), vertical(x));
}

void CylinderClearanceConstraint::jacobian(const CVecRef& x, const CVecRef&, MatRef cx,
                                           MatRef cu) const {
  cx.setZero();
  cu.setZero();
  if (horizontal(x) <= vertical(x)) {
    for (int r = 0; r < 2; ++r) {
      const double e = x(a_[static_cast<size_t>(r)]) - x(b_[static_cast<size_t>(r)]);
      if (sides_.first) cx(0, a_[static_cast<size_t>(r)]) = -e / radius_;
      if (sides_.second) cx(0, b_[static_cast<size_t>(r)]) = e / radius_;
    }
  } else {
    const double s = x(a_[2]) - x(b_[2]) >= 0 ? 1.0 : -1.0;
    if (sides_.first) cx(0, a_[2]) = -s;
    if (sides_.second) cx(0, b_[2]) = s;
  }
}

void CylinderClearanceConstraint::add_curvature(const CVecRef& x, const CVecRef& w, MatRef Hxx) const {
  if (horizontal(x) > vertical(x)) return;  // the vertical piece is linear
  const std::vector<int> ha{a_[0], a_[1]}, hb{b_[0], b_[1]};
  add_squared_distance_curvature(ha, hb, -w(0) / (2.0 * radius_), sides_, Hxx);
}
std::vector<int> CylinderClearanceConstraint::curvature_indices() const {
  return sides_.entries({a_[0], a_[1]}, {b_[0], b_[1]});
}
bool CylinderClearanceConstraint::support(std::vector<int>& states, std::vector<int>& controls) const {
  states = sides_.entries(a_, b_);
  controls.clear();
  return true;
}

}  // namespace gameplan
