#pragma once
// What the two fits (fit.cpp's likelihood, residual_fit.cpp's KKT residual) share.
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "gameplan/fit/fit.hpp"
#include "gameplan/fit/sensitivity.hpp"

namespace gameplan::fit_detail {

/// One case's equilibrium at theta and its residual against the observations.
struct Evaluation {
  bool ok = false;
  EquilibriumResult result;
  Vec residual;  // observed minus predicted, one entry per observation
  double cost = std::numeric_limits<double>::infinity();
};

Evaluation evaluate_case(const ParameterizedGame& family, const Vec& theta, const std::vector<Observation>& obs,
                         const std::vector<int>& offsets, EquilibriumOptions solve, const Mat& warm);
/// Controls that make every agent follow its observations, each alone through its own dynamics:
/// min sum |observed - x|^2 + control_weight |u|^2.
Mat tracking_start(const Game& g, const std::vector<Observation>& obs, double control_weight = 1e-2);
/// d(predicted observations)/d theta from the equilibrium's sensitivities.
Mat observation_jacobian(const EquilibriumSensitivity& s, const std::vector<Observation>& obs,
                         const std::vector<int>& offsets);
Vec project(const Vec& theta, const std::vector<std::pair<double, double>>& bounds);
/// Throws std::invalid_argument naming the first observation the game does not have.
void check_observations(const Game& g, const std::vector<Observation>& obs);
/// Standard errors and identifiability from the Gauss-Newton approximation at the answer.
void uncertainty(const Mat& J, const Vec& r, double noise, double tolerance, FitResult& out);
void hold_bounds(const Vec& theta, const std::vector<std::pair<double, double>>& bounds, Mat& JtJ, Vec& g);
bool at_minimum(const Mat& J, const Mat& JtJ, const Vec& g, const Vec& D, double cost, const FitOptions& o);
/// out.values and out.parameters (names, values, at_bound) for theta.
void describe_parameters(const std::vector<std::string>& names, const Vec& theta,
                         const std::vector<std::pair<double, double>>& bounds, FitResult& out);

/// The KKT-residual fit (FitMethod::Residual) of the cases; `solve` as the likelihood's.
FitResult residual_fit(const std::vector<FitCase>& cases, const FitOptions& options, const EquilibriumOptions& solve);
/// Its parameters alone (no solve), or an empty vector where it fails: the likelihood's start.
Vec residual_estimate(const std::vector<FitCase>& cases, const FitOptions& options);

}  // namespace gameplan::fit_detail
