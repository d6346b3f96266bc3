#pragma once
// Discrete-time dynamics x_{k+1} = f(x_k, u_k) of one agent, with analytic derivatives.
#include <memory>
#include <string>
#include <vector>

#include "gameplan/types.hpp"

namespace gameplan {

class Dynamics {
 public:
  virtual ~Dynamics() = default;
  virtual int state_dim() const = 0;
  virtual int control_dim() const = 0;
  virtual std::string type_name() const = 0;

  /// x_next = f(x, u)
  virtual void step(const CVecRef& x, const CVecRef& u, VecRef x_next) const = 0;
  /// A = df/dx (n x n), B = df/du (n x m)
  virtual void linearize(const CVecRef& x, const CVecRef& u, MatRef A, MatRef B) const = 0;
  /// H = sum_r lambda_r d^2 f_r / d(x,u)^2, an (n+m) x (n+m) matrix ordered (x, u).
  /// The costate contraction is what Newton-type solvers need; it avoids a rank-3 tensor.
  virtual void second_order(const CVecRef& x, const CVecRef& u, const CVecRef& lambda,
                            MatRef H) const = 0;
  /// Indices of the state entries that are the agent's position (for interaction costs and
  /// distance constraints). Empty when the model has no notion of position.
  const std::vector<int>& position_indices() const { return position_indices_; }

 protected:
  std::vector<int> position_indices_;
};

using DynamicsPtr = std::shared_ptr<const Dynamics>;

/// x_{k+1} = A x_k + B u_k
class LinearDynamics final : public Dynamics {
 public:
  LinearDynamics(Mat A, Mat B, std::vector<int> position_indices = {});
  int state_dim() const override { return static_cast<int>(A_.rows()); }
  int control_dim() const override { return static_cast<int>(B_.cols()); }
  std::string type_name() const override { return "linear"; }
  void step(const CVecRef& x, const CVecRef& u, VecRef x_next) const override;
  void linearize(const CVecRef& x, const CVecRef& u, MatRef A, MatRef B) const override;
  void second_order(const CVecRef& x, const CVecRef& u, const CVecRef& lambda,
                    MatRef H) const override;
  const Mat& A() const { return A_; }
  const Mat& B() const { return B_; }

 private:
  Mat A_, B_;
};

/// How a continuous-time model is turned into a step: explicit Euler (the paper's unicycle) or
/// the classical Runge-Kutta method of order 4 with the control held over the step.
enum class Integrator { Euler, RK4 };
std::string to_string(Integrator i);

/// A continuous-time model xdot = f(x, u) discretised with step dt. The step's Jacobians are
/// exact for both integrators (the chain rule through the RK4 stages), and so is the costate
/// contraction of the second derivatives (for RK4 the second-order adjoint of the stages).
/// At most kMaxStates states and kMaxControls controls, so that steps never allocate.
class ContinuousDynamics : public Dynamics {
 public:
  static constexpr int kMaxStates = 8, kMaxControls = 4;
  ContinuousDynamics(double dt, Integrator integrator);
  void step(const CVecRef& x, const CVecRef& u, VecRef x_next) const override;
  void linearize(const CVecRef& x, const CVecRef& u, MatRef A, MatRef B) const override;
  void second_order(const CVecRef& x, const CVecRef& u, const CVecRef& lambda,
                    MatRef H) const override;
  Integrator integrator() const { return integrator_; }
  double dt() const { return dt_; }

 protected:
  /// xdot = f(x, u)
  virtual void flow(const CVecRef& x, const CVecRef& u, VecRef xdot) const = 0;
  /// fx = df/dx (n x n), fu = df/du (n x m), overwritten.
  virtual void flow_jacobian(const CVecRef& x, const CVecRef& u, MatRef fx, MatRef fu) const = 0;
  /// H = sum_r lambda_r d^2 f_r / d(x,u)^2, ordered (x, u), overwritten.
  virtual void flow_hessian(const CVecRef& x, const CVecRef& u, const CVecRef& lambda,
                            MatRef H) const = 0;

 private:
  double dt_;
  Integrator integrator_;
};

/// The paper's unicycle (eq. unicycle_dynamics): state (p, q, theta, v), control (omega, alpha),
/// pdot = v cos(theta), qdot = v sin(theta), thetadot = omega, vdot = alpha; explicit Euler with
/// step dt by default, as in the paper.
class UnicycleDynamics final : public ContinuousDynamics {
 public:
  explicit UnicycleDynamics(double dt, Integrator integrator = Integrator::Euler);
  int state_dim() const override { return 4; }
  int control_dim() const override { return 2; }
  std::string type_name() const override { return "unicycle"; }

 protected:
  void flow(const CVecRef& x, const CVecRef& u, VecRef xdot) const override;
  void flow_jacobian(const CVecRef& x, const CVecRef& u, MatRef fx, MatRef fu) const override;
  void flow_hessian(const CVecRef& x, const CVecRef& u, const CVecRef& lambda,
                    MatRef H) const override;
};

/// A walking person (the paper's human model): a kinematic unicycle at a constant height, state
/// (x, y, z, theta), controls (speed v, turn rate omega): xdot = v cos(theta),
/// ydot = v sin(theta), zdot = 0, thetadot = omega. Its position is 3-D (x, y, z) so that
/// clearances to drones are measured in the room.
class KinematicUnicycleDynamics final : public ContinuousDynamics {
 public:
  explicit KinematicUnicycleDynamics(double dt, Integrator integrator = Integrator::Euler);
  int state_dim() const override { return 4; }
  int control_dim() const override { return 2; }
  std::string type_name() const override { return "kinematic_unicycle"; }

 protected:
  void flow(const CVecRef& x, const CVecRef& u, VecRef xdot) const override;
  void flow_jacobian(const CVecRef& x, const CVecRef& u, MatRef fx, MatRef fu) const override;
  void flow_hessian(const CVecRef& x, const CVecRef& u, const CVecRef& lambda,
                    MatRef H) const override;
};

/// A kinematic bicycle (ilqgames' SinglePlayerCar5D): state (x, y, theta, phi, v) with phi the
/// front-wheel steering angle, controls (steering rate omega, acceleration a):
/// xdot = v cos(theta), ydot = v sin(theta), thetadot = v tan(phi) / L, phidot = omega, vdot = a,
/// with L the inter-axle distance (wheelbase).
class CarDynamics final : public ContinuousDynamics {
 public:
  CarDynamics(double dt, double wheelbase, Integrator integrator = Integrator::Euler);
  int state_dim() const override { return 5; }
  int control_dim() const override { return 2; }
  std::string type_name() const override { return "car"; }
  double wheelbase() const { return L_; }

 protected:
  void flow(const CVecRef& x, const CVecRef& u, VecRef xdot) const override;
  void flow_jacobian(const CVecRef& x, const CVecRef& u, MatRef fx, MatRef fu) const override;
  void flow_hessian(const CVecRef& x, const CVecRef& u, const CVecRef& lambda,
                    MatRef H) const override;

 private:
  double L_;
};

/// x_{k+1} = x_k + dt u_k in any dimension; the first `position_dims` entries are the position.
class SingleIntegratorDynamics final : public Dynamics {
 public:
  SingleIntegratorDynamics(int dim, double dt, int position_dims);
  int state_dim() const override { return dim_; }
  int control_dim() const override { return dim_; }
  std::string type_name() const override { return "single_integrator"; }
  void step(const CVecRef& x, const CVecRef& u, VecRef x_next) const override;
  void linearize(const CVecRef& x, const CVecRef& u, MatRef A, MatRef B) const override;
  void second_order(const CVecRef& x, const CVecRef& u, const CVecRef& lambda,
                    MatRef H) const override;

 private:
  int dim_;
  double dt_;
};

}  // namespace gameplan
