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
constexpr int kMaxZ = ContinuousDynamics::kMaxStates + ContinuousDynamics::kMaxControls;
using SMatZ = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxZ, kMaxZ>;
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
  // Exact, by the second-order adjoint of the RK4 stages: the step is linear in the stage
  // slopes k_s = f(y_s, u), so with a_s = d(lambda' x_next)/dk_s (the stage adjoints, a
  // backward sweep through the stages) and Z_s = d(y_s, u)/d(x, u) (the stage tangents, a
  // forward sweep), H = sum_s Z_s' [sum_r a_s,r d^2 f_r(y_s, u)] Z_s.
  const double h = dt_;
  const int nz = n + m;
  SVec y[4] = {SVec(n), SVec(n), SVec(n), SVec(n)}, k(n), a[4] = {SVec(n), SVec(n), SVec(n), SVec(n)};
  SMat fx[4] = {SMat(n, n), SMat(n, n), SMat(n, n), SMat(n, n)};
  SMatU fu(n, m);
  SMatZ Y[4] = {SMatZ(n, nz), SMatZ(n, nz), SMatZ(n, nz), SMatZ(n, nz)};  // dy_s/d(x, u)
  SMatZ K(n, nz), Z(nz, nz), Hs(nz, nz), HZ(nz, nz);
  const double c[4] = {0.0, 0.5, 0.5, 1.0};  // y_s = x + c_s h k_{s-1}
  for (int st = 0; st < 4; ++st) {
    if (st == 0) {
      y[0] = x;
      Y[0].setZero();
      Y[0].leftCols(n).setIdentity();
    } else {
      y[st] = x + c[st] * h * k;
      Y[st] = c[st] * h * K;
      Y[st].leftCols(n).diagonal().array() += 1.0;
    }
    flow_jacobian(y[st], u, fx[st], fu);
    flow(y[st], u, k);
    K.noalias() = fx[st] * Y[st];
    K.rightCols(m) += fu;
  }
  // x_next = x + h/6 (k_1 + 2 k_2 + 2 k_3 + k_4), and k_s feeds y_{s+1} with weight c_{s+1} h.
  const double w[4] = {h / 6.0, h / 3.0, h / 3.0, h / 6.0};
  a[3] = w[3] * lambda;
  for (int st = 2; st >= 0; --st) {
    a[st] = w[st] * lambda;
    a[st].noalias() += c[st + 1] * h * (fx[st + 1].transpose() * a[st + 1]);
  }
  H.setZero();
  Z.setZero();
  Z.bottomRightCorner(m, m).setIdentity();
  for (int st = 0; st < 4; ++st) {
    flow_hessian(y[st], u, a[st], Hs);
    Z.topRows(n) = Y[st];
    HZ.noalias() = Hs * Z;
    H.noalias() += Z.transpose() * HZ;
  }
  // Exactly symmetric (Z' (Hs Z) is up to round-off).
  for (int r = 0; r < nz; ++r)
    for (int col = r + 1; col < nz; ++col) H(r, col) = H(col, r) = 0.5 * (H(r, col) + H(col, r));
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
