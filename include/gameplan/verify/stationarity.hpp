#pragma once
// First-order optimality (KKT stationarity) of an optimal-control problem at a trajectory,
// computed in O(T): the multipliers of the active constraints are fitted by least squares
// through a Riccati recursion over the costates, never a dense T x T sensitivity matrix.
#include <vector>

#include "gameplan/ocp/ocp.hpp"

namespace gameplan {

struct Stationarity {
  /// max_k |l_u(k) + B_k' lambda_{k+1} + C_u(k)' nu_k|_inf with the best multipliers nu
  /// (non-negative for inequalities): the absolute residual of the control conditions.
  double residual = 0.0;
  /// Size of the terms that cancel in it: max_k max(|l_u|, |B' lambda|, |C_u' nu|) (inf-norms).
  double scale = 0.0;
  /// residual / scale: what a scale-aware decision uses (0 when both are 0; NaN if non-finite).
  double relative = 0.0;
  int active_rows = 0;  // constraint rows treated as active
  /// max_k of the largest diagonal entry of l_uu(k): the cost's direct curvature in the
  /// controls, so that callers can tell how large a gradient a control of a given size makes.
  double curvature = 0.0;
  /// The fitted multipliers, per constraint term of the problem: dim x (T+1), zero on the rows
  /// and steps treated as inactive (the problem's own cost units). A best response started
  /// near the candidate starts from them instead of from zero.
  std::vector<Mat> multipliers;
};

/// Stationarity of `ocp` at `t` with respect to its decision variables (the controls of its free
/// blocks). Inequalities with c > -active_tolerance (in the constraint's units) count as active.
/// Costates of blocks whose controls are fixed are not needed: their states do not depend on
/// the decisions, so only the free blocks' states enter the recursion. With `control_residuals`
/// it gets the control rows themselves, r_k as column k (control_dim x T): the vector an
/// inverse problem drives to zero.
Stationarity stationarity(const Ocp& ocp, const Trajectory& t, double active_tolerance = 1e-5,
                          Mat* control_residuals = nullptr);

}  // namespace gameplan
