#include "gameplan/solvers/status.hpp"

namespace gameplan {

std::string to_string(SolveStatus s) {
  switch (s) {
    case SolveStatus::Converged: return "converged";
    case SolveStatus::MaxIterations: return "max_iterations";
    case SolveStatus::Stalled: return "stalled";
    case SolveStatus::RegularizationLimit: return "regularization_limit";
    case SolveStatus::NonFinite: return "non_finite";
    case SolveStatus::ConstraintsNotSatisfied: return "constraints_not_satisfied";
    case SolveStatus::TimeLimit: return "time_limit";
  }
  return "unknown";
}

}  // namespace gameplan
