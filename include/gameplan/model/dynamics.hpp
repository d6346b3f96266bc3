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

/// The paper's discrete unicycle (eq. unicycle_dynamics): state (p, q, theta, v),
/// control (omega, alpha), explicit Euler with step dt.
class UnicycleDynamics final : public Dynamics {
 public:
  explicit UnicycleDynamics(double dt);
  int state_dim() const override { return 4; }
  int control_dim() const override { return 2; }
  std::string type_name() const override { return "unicycle"; }
  void step(const CVecRef& x, const CVecRef& u, VecRef x_next) const override;
  void linearize(const CVecRef& x, const CVecRef& u, MatRef A, MatRef B) const override;
  void second_order(const CVecRef& x, const CVecRef& u, const CVecRef& lambda,
                    MatRef H) const override;

 private:
  double dt_;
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
