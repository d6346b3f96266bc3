// Analytic dynamics derivatives against finite differences.
#include <gtest/gtest.h>

#include <random>

#include "gameplan/model/dynamics.hpp"
#include "test_helpers.hpp"

using namespace gameplan;
using namespace gameplan::test;

namespace {

// `steering` > 0 keeps state entry 3 (a car's steering angle) within +-steering, away from the
// tan(phi) pole where finite differences lose their digits.
void check_dynamics(const Dynamics& d, unsigned seed, double steering = 0.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const int n = d.state_dim(), m = d.control_dim();
  for (int trial = 0; trial < 5; ++trial) {
    Vec x(n), u(m), lam(n);
    for (int r = 0; r < n; ++r) x(r) = n01(rng);
    for (int r = 0; r < m; ++r) u(r) = n01(rng);
    for (int r = 0; r < n; ++r) lam(r) = n01(rng);
    if (steering > 0) x(3) = steering * std::tanh(x(3));
    Mat A(n, n), B(n, m);
    d.linearize(x, u, A, B);
    auto f_of_x = [&](const Vec& y) {
      Vec out(n);
      d.step(y, u, out);
      return out;
    };
    auto f_of_u = [&](const Vec& v) {
      Vec out(n);
      d.step(x, v, out);
      return out;
    };
    EXPECT_LT((A - fd_jacobian(f_of_x, x)).cwiseAbs().maxCoeff(), 1e-7) << d.type_name();
    EXPECT_LT((B - fd_jacobian(f_of_u, u)).cwiseAbs().maxCoeff(), 1e-7) << d.type_name();
    // Second order: H = d^2 (lambda' f) / d(x,u)^2, by differencing the analytic Jacobian.
    Mat H(n + m, n + m);
    d.second_order(x, u, lam, H);
    Vec z(n + m);
    z << x, u;
    auto grad_lf = [&](const Vec& zz) {
      Mat Az(n, n), Bz(n, m);
      d.linearize(zz.head(n), zz.tail(m), Az, Bz);
      Vec g(n + m);
      g << Az.transpose() * lam, Bz.transpose() * lam;
      return g;
    };
    EXPECT_LT((H - fd_jacobian(grad_lf, z)).cwiseAbs().maxCoeff(), 1e-6) << d.type_name();
    EXPECT_LT((H - H.transpose()).cwiseAbs().maxCoeff(), 1e-14);
  }
}

}  // namespace

TEST(Dynamics, UnicycleDerivativesMatchFiniteDifferences) { check_dynamics(UnicycleDynamics(0.1), 1); }

TEST(Dynamics, KinematicUnicycleDerivativesMatchFiniteDifferences) {
  check_dynamics(KinematicUnicycleDynamics(0.1), 11);
  check_dynamics(KinematicUnicycleDynamics(0.1, Integrator::RK4), 12);
  // A person walks at constant height: z never changes.
  KinematicUnicycleDynamics d(0.1);
  Vec x(4), u(2), xn(4);
  x << 1.0, 2.0, 1.0, 0.5;
  u << 1.5, -0.3;
  d.step(x, u, xn);
  EXPECT_EQ(xn(2), 1.0);
  EXPECT_NEAR(xn(0), 1.0 + 0.1 * 1.5 * std::cos(0.5), 1e-15);
  EXPECT_EQ(d.position_indices(), (std::vector<int>{0, 1, 2}));
}

TEST(Dynamics, SingleIntegratorDerivativesMatchFiniteDifferences) {
  check_dynamics(SingleIntegratorDynamics(6, 0.1, 3), 2);
  check_dynamics(SingleIntegratorDynamics(1, 0.5, 1), 3);
}

TEST(Dynamics, LinearDerivativesMatchFiniteDifferences) {
  Mat A(3, 3), B(3, 2);
  A << 1, 0.1, 0, 0, 1, 0.1, 0.2, 0, 0.9;
  B << 0, 0, 1, 0, 0, 1;
  check_dynamics(LinearDynamics(A, B), 4);
}

TEST(Dynamics, UnicycleStepFollowsThePaper) {
  UnicycleDynamics d(0.5);
  Vec x(4), u(2), xn(4);
  x << 1, 2, M_PI / 2, 2;
  u << 0.2, -1;
  d.step(x, u, xn);
  EXPECT_NEAR(xn(0), 1.0, 1e-12);
  EXPECT_NEAR(xn(1), 3.0, 1e-12);
  EXPECT_NEAR(xn(2), M_PI / 2 + 0.1, 1e-12);
  EXPECT_NEAR(xn(3), 1.5, 1e-12);
  EXPECT_EQ(d.position_indices(), (std::vector<int>{0, 1}));
}

TEST(Dynamics, RejectsBadConstruction) {
  EXPECT_THROW(UnicycleDynamics(0.0), std::invalid_argument);
  EXPECT_THROW(SingleIntegratorDynamics(2, 0.1, 3), std::invalid_argument);
  EXPECT_THROW(LinearDynamics(Mat::Identity(2, 3), Mat::Identity(2, 1)), std::invalid_argument);
  EXPECT_THROW(LinearDynamics(Mat::Identity(2, 2), Mat::Identity(3, 1)), std::invalid_argument);
}

TEST(Dynamics, Rk4UnicycleDerivativesMatchFiniteDifferences) {
  check_dynamics(UnicycleDynamics(0.1, Integrator::RK4), 5);
}

TEST(Dynamics, CarDerivativesMatchFiniteDifferencesForBothIntegrators) {
  check_dynamics(CarDynamics(0.1, 4.0, Integrator::Euler), 6, 0.6);
  check_dynamics(CarDynamics(0.1, 4.0, Integrator::RK4), 7, 0.6);
  EXPECT_THROW(CarDynamics(0.1, 0.0), std::invalid_argument);
}

TEST(Dynamics, Rk4IsFourthOrderAccurate) {
  // A car on a circle: constant speed and steering angle. The exact flow turns the heading by
  // v tan(phi) / L t; halving dt must shrink RK4's error about 16 times (Euler's about 2).
  const double L = 4.0, v = 5.0, phi = 0.3, t_end = 2.0;
  const double rate = v * std::tan(phi) / L, radius = v / rate;
  auto error = [&](Integrator in, int steps) {
    CarDynamics d(t_end / steps, L, in);
    Vec x(5), u = Vec::Zero(2), xn(5);
    x << 0, 0, 0, phi, v;
    for (int k = 0; k < steps; ++k) {
      d.step(x, u, xn);
      x = xn;
    }
    const double th = rate * t_end;
    return std::hypot(x(0) - radius * std::sin(th), x(1) - radius * (1 - std::cos(th)));
  };
  EXPECT_NEAR(error(Integrator::RK4, 20) / error(Integrator::RK4, 40), 16.0, 1.5);
  EXPECT_NEAR(error(Integrator::Euler, 200) / error(Integrator::Euler, 400), 2.0, 0.1);
  EXPECT_LT(error(Integrator::RK4, 20), 1e-4);
}
