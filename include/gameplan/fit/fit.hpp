#pragma once
// Parameters of a game from observed trajectories: the inverse game on the potential. For a
// WCPDG the equilibrium is the potential's KKT point z*(theta), so a maximum-likelihood fit
// under Gaussian position noise is the least-squares problem
//     min_theta  sum_obs |p_obs - p(z*(theta))|^2,
// solved by Levenberg-Marquardt: each step's Jacobian is the equilibrium's sensitivity
// (fit/sensitivity: one solve with the factored KKT matrix per parameter), each trial an
// equilibrium solve warm-started from the last. Bounds (weights >= 0) by projection. The
// Gauss-Newton approximation at the answer gives standard errors; a parameter the data do not
// determine (a near-zero singular value of the scaled Jacobian: the whole cost scaled, say) is
// named as not identifiable instead of being given a number that means nothing.
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "gameplan/equilibrium.hpp"
#include "gameplan/game/parameterized.hpp"

namespace gameplan {

/// One observed state entry: agent's joint state entry `entry` at step `step` (0..T).
struct Observation {
  int agent = 0, step = 0, entry = 0;
  double value = 0.0;
};

struct FitProgress {
  int iteration = 0, solves = 0;
  double rms = 0.0;  // root-mean-square residual of the current parameters (observation units)
};

/// Likelihood: the equilibrium's positions against the observations (a solve per trial; the
/// statistically right fit). Residual: the potential's KKT conditions at the observed
/// trajectory (Keshavarz et al. 2011's inverse optimal control, on the potential): each agent's
/// trajectory is smoothed through its own dynamics from its observations, and the parameters
/// minimise the potential's control stationarity there, |r(theta)|^2 with r_k = l_u + B' lambda
/// + C_u' nu (costates by the backward recursion, active rows' multipliers >= 0 by least
/// squares). No equilibrium is solved inside it (one at the answer, for its residual and
/// standard errors); it is biased where the smoother is (noise, unobserved states), and is the
/// likelihood's start.
enum class FitMethod { Likelihood, Residual };

struct FitOptions {
  FitMethod method = FitMethod::Likelihood;
  /// Likelihood: the KKT-residual fit first (unless the start's equilibrium is within 3 noise
  /// of the observations already), its answer the start where its equilibrium is nearer the
  /// observations than the starting parameters' is.
  bool start_from_residual = true;
  /// Per parameter [lower, upper]; empty: unbounded. NaN entries: no bound on that side.
  std::vector<std::pair<double, double>> bounds;
  /// The observations' noise (standard deviation) for the standard errors; <= 0: estimated
  /// from the residual (|r|^2 / (observations - parameters)).
  double noise = 0.0;
  int max_iterations = 50;
  /// Converged when a step changes no parameter by more than this relative to max(|theta|, 1e-3)
  /// or the cost's relative decrease is below it squared.
  double step_tolerance = 1e-9;
  /// ... or the gradient is orthogonal to every parameter's column of the Jacobian to this
  /// cosine (MINPACK's gtol), or a Gauss-Newton step would lower the squared residual by less
  /// than this fraction of it (below what the equilibrium solves resolve).
  double gradient_tolerance = 1e-8;
  double model_tolerance = 1e-10;
  /// A singular value of the column-scaled Jacobian below this times the largest: a direction
  /// of the parameters the data do not determine.
  double identifiability_tolerance = 1e-7;
  /// The first equilibrium is also solved from controls that make each agent follow its own
  /// observations, and the start nearer the observations kept: the observed way of passing,
  /// which a cold solve of the starting parameters may miss.
  bool start_from_observations = true;
  /// The equilibrium solves (the potential: certify and the search are off inside the fit).
  EquilibriumOptions solve;
  std::function<void(const FitProgress&)> progress;
};

struct FitParameter {
  std::string name;
  double value = 0.0;
  double standard_error = std::numeric_limits<double>::quiet_NaN();  // NaN when not identifiable
  bool identifiable = true;
  bool at_bound = false;
};

struct FitResult {
  SolveStatus status = SolveStatus::MaxIterations;  // Converged, Stalled or MaxIterations
  std::string message;
  std::vector<FitParameter> parameters;
  Vec values;
  double rms = 0.0;             // root-mean-square residual at the answer
  /// Non-empty when the answer is suspect though the iterations converged: a residual far
  /// above the given noise (a local minimum: often the agents passing each other another way
  /// than observed).
  std::string warning;
  double initial_rms = 0.0;     // at the starting parameters
  /// Residual method: the root-mean-square control stationarity at the answer (cost units per
  /// control unit). NaN for the likelihood.
  double kkt_rms = std::numeric_limits<double>::quiet_NaN();
  /// Likelihood: whether the KKT-residual fit's answer was its start.
  bool started_from_residual = false;
  int iterations = 0, solves = 0;
  /// Of several cases, those left out because their first equilibrium did not converge.
  int dropped_cases = 0;
  double time_ms = 0.0;
  Trajectory trajectory;        // the equilibrium at the answer
};

/// One game and what was observed of its equilibrium: a fit of parameters several games share
/// (a population's, over many recorded scenes) takes one case per game, each with the same
/// parameter names.
struct FitCase {
  ParameterizedGame family;
  std::vector<Observation> observations;
  Mat start;  // the first solve's controls (empty: the solver's cold start)
};

/// Throws std::invalid_argument for observations outside the game (an agent, step or entry it
/// does not have), no observations, non-finite values, or a starting equilibrium that does not
/// converge.
FitResult fit_parameters(const ParameterizedGame& family, const std::vector<Observation>& observations,
                         const FitOptions& options = {});
/// The same over several cases (their residuals stacked, warm-started each from its own last
/// equilibrium). `trajectory` of the result is the first case's.
FitResult fit_parameters(const std::vector<FitCase>& cases, const FitOptions& options = {});

/// Default bounds for scenario paths: weights, coefficients and ranges are >= 0 (the cost's Q,
/// R, Q_terminal, lane weights, interaction coefficients and d_m); other numbers are free.
std::pair<double, double> default_bounds(const std::string& path);

}  // namespace gameplan
