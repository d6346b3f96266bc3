#pragma once
// Sensitivities of an equilibrium: how the equilibrium's states and controls move when a
// parameter of the game moves. For a WCPDG the equilibrium is a KKT point z*(theta) of one OCP,
// the potential's (Theorem 1), so the implicit function theorem on its KKT conditions
// F(z, y; theta) = 0 (z the states and controls, y the costates and the active rows'
// multipliers) gives
//     K [dz; dy] = -dF/dtheta,        K = [ H  J' ; J  0 ]  (the KKT matrix at the solution),
// one linear solve per parameter for the Jacobian, and for the gradient of a loss l(z) the
// adjoint K a = [dl/dz; 0] once, then dl/dtheta = -a' dF/dtheta for every parameter at once.
// K is factored once, stage by stage (a Riccati recursion, the held rows by their Schur
// complement; a sparse LU of the whole horizon where a stage is singular). dF/dtheta is the derivative of the
// Lagrangian's gradient at the fixed solution, by central differences in theta of the game
// rebuilt at theta +- h (F is smooth in theta; its error is O(h^2), ~1e-10 relative), so that
// every number of a scenario can be a parameter without a hand-written derivative per kind.
//
// The active set comes from the multipliers: an inequality row with slack and multiplier both
// within tolerance is weakly active, its derivative one-sided; it is held inactive and
// reported, never guessed.
#include <memory>
#include <string>
#include <vector>

#include "gameplan/game/parameterized.hpp"

namespace gameplan {

struct SensitivityOptions {
  /// A row is active when its slack is at most this (in the constraint's units: m^2 for the
  /// squared-distance rows)...
  double slack_tolerance = 1e-6;
  /// ... and strongly active when its multiplier exceeds this times the largest term of the
  /// stationarity conditions (the cost gradient's scale). Both small: weakly active.
  double multiplier_tolerance = 1e-6;
  /// The difference step in theta: h = relative_step * max(|theta|, floor) with floor 1e-2.
  double relative_step = 1e-5;
};

/// A constraint row at the solution whose slack and multiplier are both within tolerance.
struct WeakRow {
  std::string constraint;  // the term's description
  int term = 0, step = 0, row = 0;
  double slack = 0.0, multiplier = 0.0;
};

/// Jacobian of the joint trajectory with respect to one parameter: dX/dtheta (nx x T+1) and
/// dU/dtheta (nu x T), in the Game's joint layout.
struct TrajectoryDerivative {
  Mat dX, dU;
};

struct SensitivityStats {
  int unknowns = 0;          // of the KKT system
  int active_rows = 0;       // strongly active rows held as equalities
  double kkt_residual = 0;   // relative: |F| over the size of its terms (0 at an exact KKT point)
  double feasibility = 0;    // largest |dynamics defect| or active-row violation
  double build_ms = 0;       // the games at theta +- h and dF/dtheta
  double factor_ms = 0;      // the KKT matrix's assembly and factorisation
  /// "riccati": stage by stage (the held rows by their Schur complement), or "sparse-lu" where
  /// the recursion meets a singular stage.
  std::string linear_solve;
};

/// The equilibrium's sensitivities at a solution of G(theta0) (a WCPDG). Throws
/// std::invalid_argument when the game is not a WCPDG, the trajectory's sizes do not match, a
/// parameter changes the game's structure (a term appears or vanishes), or the KKT matrix is
/// singular at the solution (a degenerate equilibrium: its derivative does not exist).
class EquilibriumSensitivity {
 public:
  EquilibriumSensitivity(const ParameterizedGame& family, const Trajectory& equilibrium,
                         const SensitivityOptions& options = {});
  ~EquilibriumSensitivity();
  EquilibriumSensitivity(EquilibriumSensitivity&&) noexcept;
  EquilibriumSensitivity& operator=(EquilibriumSensitivity&&) noexcept;

  int num_parameters() const;
  const std::vector<std::string>& names() const;
  /// d(trajectory)/d(theta_p): one solve with the factored KKT matrix.
  TrajectoryDerivative derivative(int p) const;
  /// Every parameter's derivative.
  std::vector<TrajectoryDerivative> jacobian() const;
  /// The vector-Jacobian product: for a loss l with gradient (dl/dX, dl/dU) at the solution,
  /// dl/dtheta for every parameter, by one adjoint solve. Zero-size matrices count as zero.
  Vec vjp(const Mat& dX, const Mat& dU) const;
  /// The Newton step on the KKT conditions at the solution with the active set held, -K^-1 F:
  /// applied to the trajectory it refines a converged solve to round-off (quadratically).
  TrajectoryDerivative newton_step() const;
  const std::vector<WeakRow>& weakly_active() const;
  const SensitivityStats& stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A converged equilibrium of a WCPDG refined by `iterations` Newton steps on the potential's
/// KKT conditions (the active set held; the states rolled out from the controls after each),
/// e.g. to 1e-14 from a solve at 1e-7. Throws as EquilibriumSensitivity.
Trajectory refine_equilibrium(const Game& game, const Trajectory& equilibrium, int iterations = 2);

}  // namespace gameplan
