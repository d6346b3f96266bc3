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

std::string to_string(Integrator i) { return i == Integrator::Euler ? "euler" : "rk4"; }

namespace {
// Fixed-capacity matrices: the integrator's scratch lives on the stack.
using SVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, ContinuousDynamics::kMaxStates, 1>;
using SMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, ContinuousDynamics::kMaxStates,
                           ContinuousDynamics::kMaxStates>;
using SMatU = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, ContinuousDynamics::kMaxStates,
                            ContinuousDynamics::kMaxControls>;
}  // namespace

ContinuousDynamics::ContinuousDynamics(double dt, Integrator integrator)
    : dt_(dt), integrator_(integrator) {
  if (!(dt > 0) || !std::isfinite(dt)) throw std::invalid_argument("dynamics: dt must be > 0");
}

void ContinuousDynamics::step(const CVecRef& x, const CVecRef& u, VecRef x_next) const {
  const int n = state_dim();
  const double h = dt_;
  if (integrator_ == Integrator::Euler) {
    SVec f(n);
    flow(x, u, f);
    x_next = x + h * f;
    return;
  }
  SVec k1(n), k2(n), k3(n), k4(n), y(n);
  flow(x, u, k1);
  y = x + 0.5 * h * k1;
  flow(y, u, k2);
  y = x + 0.5 * h * k2;
  flow(y, u, k3);
  y = x + h * k3;
  flow(y, u, k4);
  x_next = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

// RK4 Jacobians by the chain rule: with y_i the stage points and K_i = dk_i/d(x, u),
// K_1 = [F_1x, F_1u], K_i = F_ix [I + c h K_{i-1,x}, c h K_{i-1,u}] + [0, F_iu].
void ContinuousDynamics::linearize(const CVecRef& x, const CVecRef& u, MatRef A, MatRef B) const {
  const int n = state_dim(), m = control_dim();
  const double h = dt_;
  SMat fx(n, n);
  SMatU fu(n, m);
  if (integrator_ == Integrator::Euler) {
    flow_jacobian(x, u, fx, fu);
    A = SMat::Identity(n, n) + h * fx;
    B = h * fu;
    return;
  }
  SVec k(n), y(n);
  SMat Kx(n, n), Ax(n, n);
  SMatU Ku(n, m), Au(n, m);
  // stage 1
  flow_jacobian(x, u, fx, fu);
  flow(x, u, k);
  Kx = fx;
  Ku = fu;
  Ax = Kx;
  Au = Ku;
  const double c[3] = {0.5, 0.5, 1.0}, w[3] = {2.0, 2.0, 1.0};
  for (int s = 0; s < 3; ++s) {
    y = x + c[s] * h * k;
    flow_jacobian(y, u, fx, fu);
    const SMat Kx_prev = Kx;
    Kx = fx + c[s] * h * fx * Kx_prev;
    Ku = fu + c[s] * h * fx * Ku;
    flow(y, u, k);
    Ax += w[s] * Kx;
    Au += w[s] * Ku;
  }
  A = SMat::Identity(n, n) + (h / 6.0) * Ax;
  B = (h / 6.0) * Au;
}

void ContinuousDynamics::second_order(const CVecRef& x, const CVecRef& u, const CVecRef& lambda,
                                      MatRef H) const {
  const int n = state_dim(), m = control_dim();
  if (integrator_ == Integrator::Euler) {
    flow_hessian(x, u, lambda, H);
    H *= dt_;
    return;
  }
  // d/dz ([A B]' lambda) by central differences of the exact Jacobians, symmetrised.
  SVec z(n + m), gp(n + m), gm(n + m);
  z << x, u;
  SMat A(n, n);
  SMatU B(n, m);
  auto grad = [&](const SVec& zz, SVec& g) {
    linearize(zz.head(n), zz.tail(m), A, B);
    g.head(n) = A.transpose() * lambda;
    g.tail(m) = B.transpose() * lambda;
  };
  for (int j = 0; j < n + m; ++j) {
    const double e = 1e-6 * (1.0 + std::abs(z(j)));
    SVec zp = z, zm = z;
    zp(j) += e;
    zm(j) -= e;
    grad(zp, gp);
    grad(zm, gm);
    H.col(j) = (gp - gm) / (2.0 * e);
  }
  // Symmetrise in place: DDP calls this inside solver iterations, which must not allocate.
  for (int r = 0; r < n + m; ++r)
    for (int c = r + 1; c < n + m; ++c) H(r, c) = H(c, r) = 0.5 * (H(r, c) + H(c, r));
}

UnicycleDynamics::UnicycleDynamics(double dt, Integrator integrator)
    : ContinuousDynamics(dt, integrator) {
  position_indices_ = {0, 1};
}

void UnicycleDynamics::flow(const CVecRef& x, const CVecRef& u, VecRef f) const {
  f(0) = x(3) * std::cos(x(2));
  f(1) = x(3) * std::sin(x(2));
  f(2) = u(0);
  f(3) = u(1);
}

void UnicycleDynamics::flow_jacobian(const CVecRef& x, const CVecRef&, MatRef fx, MatRef fu) const {
  const double c = std::cos(x(2)), s = std::sin(x(2)), v = x(3);
  fx.setZero();
  fx(0, 2) = -v * s;
  fx(0, 3) = c;
  fx(1, 2) = v * c;
  fx(1, 3) = s;
  fu.setZero();
  fu(2, 0) = 1.0;
  fu(3, 1) = 1.0;
}

void UnicycleDynamics::flow_hessian(const CVecRef& x, const CVecRef&, const CVecRef& lambda,
                                    MatRef H) const {
  const double c = std::cos(x(2)), s = std::sin(x(2)), v = x(3);
  H.setZero();
  // f_0 = v cos(th): d2/dth2 = -v cos, d2/dth dv = -sin; f_1 = v sin(th): -v sin, cos
  H(2, 2) = -lambda(0) * v * c - lambda(1) * v * s;
  H(2, 3) = H(3, 2) = -lambda(0) * s + lambda(1) * c;
}

KinematicUnicycleDynamics::KinematicUnicycleDynamics(double dt, Integrator integrator)
    : ContinuousDynamics(dt, integrator) {
  position_indices_ = {0, 1, 2};
}

void KinematicUnicycleDynamics::flow(const CVecRef& x, const CVecRef& u, VecRef f) const {
  f(0) = u(0) * std::cos(x(3));
  f(1) = u(0) * std::sin(x(3));
  f(2) = 0.0;
  f(3) = u(1);
}

void KinematicUnicycleDynamics::flow_jacobian(const CVecRef& x, const CVecRef& u, MatRef fx,
                                              MatRef fu) const {
  const double c = std::cos(x(3)), s = std::sin(x(3)), v = u(0);
  fx.setZero();
  fx(0, 3) = -v * s;
  fx(1, 3) = v * c;
  fu.setZero();
  fu(0, 0) = c;
  fu(1, 0) = s;
  fu(3, 1) = 1.0;
}

void KinematicUnicycleDynamics::flow_hessian(const CVecRef& x, const CVecRef& u,
                                             const CVecRef& lambda, MatRef H) const {
  const double c = std::cos(x(3)), s = std::sin(x(3)), v = u(0);
  H.setZero();
  // (x, u) order: theta is entry 3, v is entry 4.
  H(3, 3) = -lambda(0) * v * c - lambda(1) * v * s;
  H(3, 4) = H(4, 3) = -lambda(0) * s + lambda(1) * c;
}

CarDynamics::CarDynamics(double dt, double wheelbase, Integrator integrator)
    : ContinuousDynamics(dt, integrator), L_(wheelbase) {
  if (!(wheelbase > 0) || !std::isfinite(wheelbase))
    throw std::invalid_argument("car: wheelbase must be a positive number (metres)");
  position_indices_ = {0, 1};
}

void CarDynamics::flow(const CVecRef& x, const CVecRef& u, VecRef f) const {
  f(0) = x(4) * std::cos(x(2));
  f(1) = x(4) * std::sin(x(2));
  f(2) = x(4) * std::tan(x(3)) / L_;
  f(3) = u(0);
  f(4) = u(1);
}

void CarDynamics::flow_jacobian(const CVecRef& x, const CVecRef&, MatRef fx, MatRef fu) const {
  const double c = std::cos(x(2)), s = std::sin(x(2)), v = x(4), t = std::tan(x(3));
  fx.setZero();
  fx(0, 2) = -v * s;
  fx(0, 4) = c;
  fx(1, 2) = v * c;
  fx(1, 4) = s;
  fx(2, 3) = v * (1.0 + t * t) / L_;  // d tan / d phi = sec^2
  fx(2, 4) = t / L_;
  fu.setZero();
  fu(3, 0) = 1.0;
  fu(4, 1) = 1.0;
}

void CarDynamics::flow_hessian(const CVecRef& x, const CVecRef&, const CVecRef& lambda,
                               MatRef H) const {
  const double c = std::cos(x(2)), s = std::sin(x(2)), v = x(4), t = std::tan(x(3));
  const double sec2 = 1.0 + t * t;
  H.setZero();
  H(2, 2) = -lambda(0) * v * c - lambda(1) * v * s;
  H(2, 4) = H(4, 2) = -lambda(0) * s + lambda(1) * c;
  // f_2 = v tan(phi) / L: d2/dphi2 = 2 v sec^2 tan / L, d2/dphi dv = sec^2 / L
  H(3, 3) = lambda(2) * 2.0 * v * sec2 * t / L_;
  H(3, 4) = H(4, 3) = lambda(2) * sec2 / L_;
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
