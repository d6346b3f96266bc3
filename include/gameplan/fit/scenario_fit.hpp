#pragma once
// `gameplan fit` on a scenario file: the parameters named by paths (its fit: section or the
// caller's), shared values, bounds, and the fitted file written back in the same schema.
#include <string>
#include <vector>

#include "gameplan/fit/fit.hpp"
#include "gameplan/io/parameters.hpp"

namespace gameplan {

struct ScenarioFitRequest {
  /// Paths to estimate; empty: the scenario's fit.parameters.
  std::vector<std::string> parameters;
  /// <= 0: the scenario's fit.noise (0 there too: estimated from the residual).
  double noise = 0.0;
};

struct ScenarioFit {
  FitResult result;
  /// The parameters' groups: groups[p] are the paths parameter p writes (one, or a shared set).
  std::vector<std::vector<std::string>> groups;
  /// The scenario file with the fitted values written in (comments and layout kept).
  std::string fitted_text;
};

/// Throws ScenarioError for a path that names no number, a bound or shared path that is not a
/// parameter, no parameters at all; std::invalid_argument as fit_parameters.
ScenarioFit fit_scenario(const ScenarioDocument& document, const std::vector<Observation>& observations,
                         const ScenarioFitRequest& request, FitOptions options = {});

}  // namespace gameplan
