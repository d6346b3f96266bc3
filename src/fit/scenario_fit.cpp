#include "gameplan/fit/scenario_fit.hpp"

#include <algorithm>
#include <cmath>
#include <set>

namespace gameplan {

ScenarioFit fit_scenario(const ScenarioDocument& document, const std::vector<Observation>& observations,
                         const ScenarioFitRequest& request, FitOptions options) {
  const Scenario sc = document.scenario();
  const FitSettings& fs = sc.fit;
  ScenarioFit out;
  // Shared groups first; then every other path on its own.
  std::vector<std::string> singles = request.parameters.empty() ? fs.parameters : request.parameters;
  for (const auto& group : fs.shared) {
    out.groups.push_back(group);
    std::erase_if(singles, [&](const std::string& p) { return std::find(group.begin(), group.end(), p) != group.end(); });
  }
  std::set<std::string> seen;
  for (const auto& p : singles) {
    if (!seen.insert(p).second) throw ScenarioError(document.source() + ": fit: '" + p + "' is named twice");
    out.groups.push_back({p});
  }
  if (out.groups.empty())
    throw ScenarioError(document.source() + ": nothing to fit: give --fit PATH or the scenario's fit.parameters");
  const ParameterizedGame family = parameterized_game(document, out.groups);
  options.bounds.clear();
  for (const auto& group : out.groups) options.bounds.push_back(default_bounds(group.front()));
  for (const auto& [path, bound] : fs.bounds) {
    size_t p = 0;
    while (p < out.groups.size() &&
           std::find(out.groups[p].begin(), out.groups[p].end(), path) == out.groups[p].end())
      ++p;
    if (p == out.groups.size())
      throw ScenarioError(document.source() + ": fit.bounds." + path + ": not a parameter of this fit");
    options.bounds[p] = bound;
  }
  if (options.noise <= 0) options.noise = request.noise > 0 ? request.noise : fs.noise;
  out.result = fit_parameters(family, observations, options);
  ScenarioDocument fitted = document;
  for (size_t p = 0; p < out.groups.size(); ++p)
    for (const auto& path : out.groups[p]) fitted.set(path, out.result.values(static_cast<Eigen::Index>(p)));
  out.fitted_text = fitted.text();
  return out;
}

}  // namespace gameplan
