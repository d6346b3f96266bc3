#include "gameplan/model/dynamics.hpp"

#include <cmath>
#include <numeric>
#include <stdexcept>

namespace gameplan {

LinearDynamics::LinearDynamics(Mat A, Mat B, std::vector<int> position_indices)
    : A_(std::move(A)), B_(std::move(B)) {
  if (A_.rows() != A_.cols() || A_.rows() == 0)
    throw std::invalid_argument("linear dynamics: A must be square and non-empty");
  if (B_.rows() != A_.rows() || B_.cols() == 0)
    throw std::invalid_argument("linear dynamics: B must have as many rows as A and >= 1 column");
  for (int i : position_indices)
    if (i < 0 || i >= A_.rows())
      throw std::invalid_argument("linear dynamics: position index out of range");
  position_indices_ = std::move(position_indices);
}

void LinearDynamics::step(const CVecRef& x, const CVecRef& u, VecRef x_next) const {
  x_next.noalias() = A_ * x;
  x_next.noalias() += B_ * u;
}

void LinearDynamics::linearize(const CVecRef&, const CVecRef&, MatRef A, MatRef B) const {
  A = A_;
  B = B_;
}

void LinearDynamics::second_order(const CVecRef&, const CVecRef&, const CVecRef&,
                                  MatRef H) const {
  H.setZero();
}

UnicycleDynamics::UnicycleDynamics(double dt) : dt_(dt) {
  if (!(dt > 0) || !std::isfinite(dt)) throw std::invalid_argument("unicycle: dt must be > 0");
  position_indices_ = {0, 1};
}

void UnicycleDynamics::step(const CVecRef& x, const CVecRef& u, VecRef x_next) const {
  const double th = x(2), v = x(3);
  x_next(0) = x(0) + dt_ * v * std::cos(th);
  x_next(1) = x(1) + dt_ * v * std::sin(th);
  x_next(2) = th + dt_ * u(0);
  x_next(3) = v + dt_ * u(1);
}

void UnicycleDynamics::linearize(const CVecRef& x, const CVecRef&, MatRef A, MatRef B) const {
  const double th = x(2), v = x(3), c = std::cos(th), s = std::sin(th);
  A.setIdentity();
  A(0, 2) = -dt_ * v * s;
  A(0, 3) = dt_ * c;
  A(1, 2) = dt_ * v * c;
  A(1, 3) = dt_ * s;
  B.setZero();
  B(2, 0) = dt_;
  B(3, 1) = dt_;
}

void UnicycleDynamics::second_order(const CVecRef& x, const CVecRef&, const CVecRef& lambda,
                                    MatRef H) const {
  const double th = x(2), v = x(3), c = std::cos(th), s = std::sin(th);
  H.setZero();
  // f_0 = p + dt v cos(th): d2/dth2 = -dt v cos, d2/dth dv = -dt sin
  // f_1 = q + dt v sin(th): d2/dth2 = -dt v sin, d2/dth dv =  dt cos
  H(2, 2) = lambda(0) * (-dt_ * v * c) + lambda(1) * (-dt_ * v * s);
  H(2, 3) = lambda(0) * (-dt_ * s) + lambda(1) * (dt_ * c);
  H(3, 2) = H(2, 3);
}

SingleIntegratorDynamics::SingleIntegratorDynamics(int dim, double dt, int position_dims)
    : dim_(dim), dt_(dt) {
  if (dim < 1) throw std::invalid_argument("single integrator: dimension must be >= 1");
  if (!(dt > 0) || !std::isfinite(dt))
    throw std::invalid_argument("single integrator: dt must be > 0");
  if (position_dims < 0 || position_dims > dim)
    throw std::invalid_argument("single integrator: position_dims must be in [0, dimension]");
  position_indices_.resize(position_dims);
  std::iota(position_indices_.begin(), position_indices_.end(), 0);
}

void SingleIntegratorDynamics::step(const CVecRef& x, const CVecRef& u, VecRef x_next) const {
  x_next = x + dt_ * u;
}

void SingleIntegratorDynamics::linearize(const CVecRef&, const CVecRef&, MatRef A,
                                         MatRef B) const {
  A.setIdentity();
  B.setIdentity();
  B *= dt_;
}

void SingleIntegratorDynamics::second_order(const CVecRef&, const CVecRef&, const CVecRef&,
                                            MatRef H) const {
  H.setZero();
}

}  // namespace gameplan
