#pragma once
#include <string>

namespace gameplan {

/// How a solve ended. Only `Converged` means the tolerances were met.
enum class SolveStatus {
  Converged,
  MaxIterations,
  Stalled,                 // no step decreased the objective although tolerances are not met
  RegularizationLimit,     // the local model could not be made convex
  NonFinite,               // NaN or Inf appeared in the trajectory or the objective
  ConstraintsNotSatisfied, // the constrained solver ended with violation above tolerance
  TimeLimit                // the solve's time budget ran out first
};

std::string to_string(SolveStatus s);

}  // namespace gameplan
