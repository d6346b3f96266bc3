#pragma once
// Results out (JSON, CSV) and back in (for `gameplan verify`).
#include <string>

#include "gameplan/equilibrium.hpp"
#include "gameplan/io/scenario.hpp"

namespace gameplan {

/// The result file: dt, per agent name/states (T+1 rows)/controls (T rows)/cost, solver, status,
/// timings, structure, weights and the certificate, plus what a plot needs (goals, radii).
std::string result_json(const Scenario& scenario, const EquilibriumResult& result);

/// The potential analysis as one JSON object: structure, is_potential, weights (per agent; per
/// step when they vary), weights_time_invariant, and the diagnosis when it is not a WCPDG.
std::string analysis_json(const Game& game, const PotentialAnalysis& analysis);

/// The summary of a solve (no trajectories) as one JSON object: structure, weights, solver,
/// status, iterations, timings, costs, violation, distances and the certificate. It is the
/// head of the result file and what `gameplan solve --json` prints.
std::string solve_summary_json(const Scenario& scenario, const EquilibriumResult& result);

/// One row per agent and time step: agent, k, t, state entries, control entries.
std::string trajectories_csv(const Game& game, const Trajectory& joint);

/// Reads the joint trajectory from a result file written by result_json; throws ScenarioError
/// naming the key when it does not fit the game.
Trajectory read_result_trajectory(const std::string& json_text, const std::string& source,
                                  const Game& game);

struct SearchResult;
/// The equilibrium search as one JSON document (gameplan equilibria --out): every equilibrium
/// with its mode, certificate and whole result (as result_json writes it, for `verify
/// --equilibrium` and the plot), and every start.
std::string search_json(const Scenario& scenario, const SearchResult& result, int starts_asked);

class EquilibriumSensitivity;
/// An equilibrium's sensitivities as one JSON object: "sensitivities": {PATH: {AGENT: {"states":
/// (T+1) rows of n, "controls": T rows of m}}} (d trajectory / d parameter), "weakly_active"
/// (the rows whose slack and multiplier are both within tolerance: the derivative is one-sided
/// there) and "sensitivity_stats" (the KKT system's size, active rows, residual, timings).
std::string sensitivity_json(const Game& game, const EquilibriumSensitivity& sensitivity);

/// The certificate as JSON text (one object), shared by solve and verify.
std::string certificate_json(const Certificate& c);

}  // namespace gameplan
