#pragma once
// The Nash certificate. For every agent, with the other agents held to their trajectories:
//  - first order: the agent's own KKT stationarity (its cost gradient plus its active shared
//    constraints with fitted multipliers) relative to the size of the terms that cancel in it.
//    This sees a trajectory a distance eps from an equilibrium as eps, where a cost gain sees
//    only eps^2;
//  - second order, where the first-order test passed: the Hessian of the agent's Lagrangian
//    (exact costs, constraint curvature, the dynamics' curvature) is positive definite on the
//    tangent space of its priced active constraints. With the first-order conditions this
//    proves the candidate a strict local minimiser of the agent's problem;
//  - best response: the agent's own constrained problem solved from the candidate (when the
//    first-order test fails: a stationary candidate's local solve returns to it), from
//    perturbed starts (where the second-order test did not pass) and from its solo optimum
//    (its own cost alone, ignoring the others), and the largest relative gain found.
// A candidate is certified only when it is finite and feasible, every agent's cost and residual
// are finite, every agent has at least one feasible best-response start or a proven local
// minimum, and the tests pass for every agent. What that proves: a local open-loop generalized
// Nash equilibrium (strict, for the agents that passed the second-order test); a better
// response far from the candidate and from the starts that were tried is not excluded.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "gameplan/game/game.hpp"
#include "gameplan/process_group.hpp"
#include "gameplan/solvers/altro.hpp"

namespace gameplan {

inline AltroOptions best_response_solver_options() {
  AltroOptions o;
  o.penalty_initial = 100.0;
  return o;
}

struct CertificateOptions {
  double relative_tolerance = 1e-6;    // largest relative cost improvement that still certifies
  double stationarity_tolerance = 1e-5;  // largest relative KKT residual that still certifies
  int perturbed_starts = 3;
  double perturbation = 0.05;          // std. deviation of the perturbed starts, times (1 + |u|)
  /// A perturbed start probes the candidate's neighbourhood: where the draw raises J^i by more
  /// than this times |J^i| (or the cost of a typical control step when J^i ~ 0), it is halved
  /// until it does not. Controls that a model integrates twice (a car's jerk and steering rate)
  /// otherwise throw the start far away: on the intersection the draws started car1 at 200-400
  /// times its cost, and those best responses spent 0.9 s stalling at 15 times it.
  double perturbation_cost_growth = 1.0;
  /// Before the perturbed starts, the second-order sufficient conditions at a candidate that
  /// passed the first-order test (AltroSolver::second_order_sufficient): where they hold the
  /// candidate is a strict local minimiser of the agent's problem and the perturbed starts are
  /// skipped.
  bool second_order_test = true;
  double second_order_penalty = 1e4;   // on the constraints it prices, in the scaled cost's units
  /// Perturbed starts that still run where the second-order conditions hold. They look for a
  /// better minimum away from the candidate (measured on 200 random crossings: at 2 proven
  /// minima the third of three perturbed starts found one 0.04 % and 0.6 % lower, 0.09 away
  /// in controls; the solo optimum found the second too). 0: the solo optimum alone does.
  int perturbed_starts_at_minimum = 0;
  bool solo_start = true;              // also start from the agent's solo optimum
  /// The agents' solo optima (solo_optimum with `solver`, one m x T matrix per agent of the
  /// game), computed once by a caller that certifies many candidates of one game (the
  /// equilibrium search); null: each certificate solves them itself.
  std::shared_ptr<const std::vector<Mat>> solo_optima;
  unsigned seed = 7;
  double active_tolerance = 1e-5;      // inequalities this close to 0 count as active (KKT)
  /// For the best responses. They start at or near a feasible candidate, so the initial
  /// penalty is higher than a cold solve's: with penalty 1 a start that wanders off the
  /// constraints was measured to stall infeasible (3 of 200 random crossings).
  AltroOptions solver = best_response_solver_options();
  /// Several processes certify together (each judges its share of the agents, every process
  /// gets the whole certificate; see ProcessGroup). Not owned; null: this process alone.
  const ProcessGroup* processes = nullptr;
  /// Called after each agent's verdict with (agents judged, agents in the game), one call at a
  /// time, from the thread that judged it (a progress display). Empty: nothing is called.
  std::function<void(int, int)> on_agent;
  void validate() const;
};

struct AgentCertificate {
  std::string agent;
  double cost = 0.0;                 // J^i at the candidate
  double best_response_cost = 0.0;   // the lowest feasible J^i found with the others fixed
  double improvement = 0.0;          // cost - best_response_cost (> 0: the agent can gain)
  /// improvement / max(|cost|, cost of one step of a typical control): scale-free
  double relative_improvement = 0.0;
  double kkt_residual = 0.0;         // absolute stationarity of the agent's Lagrangian
  /// kkt_residual / the agent's gradient scale: max(size of the terms that cancel in it,
  /// curvature x typical control); scale-free in the agent's own cost
  double stationarity = 0.0;
  /// The second-order sufficient conditions held (a strict local minimiser): the perturbed
  /// starts were skipped.
  bool second_order_sufficient = false;
  int starts = 0;
  int feasible_starts = 0;           // best-response solves that ended feasible
  int inner_iterations = 0;          // of its best-response solves (deterministic, unlike time_ms)
  std::string best_start;            // which start found best_response_cost ("candidate", ...)
  Mat best_response_controls;        // the agent's best controls found (empty if none beat the candidate)
  double time_ms = 0.0;              // spent on its tests (one thread runs one agent)
};

struct Certificate {
  bool certified = false;
  std::string reason;                // why not, when not
  double max_relative_improvement = 0.0;  // NaN if any agent's is
  double max_stationarity = 0.0;          // relative; NaN if any agent's is
  double max_kkt_residual = 0.0;
  double max_violation = 0.0;        // of the candidate
  std::vector<AgentCertificate> agents;
  double time_ms = 0.0;
};

/// Agent `agent`'s solo optimum: its own cost alone, its dynamics and the constraints on it alone
/// (bounds), as if the other agents did not exist; its controls (m x T), from zero controls.
/// `result` (optional) gets the solve's status, iterations and time.
Mat solo_optimum(const Game& game, int agent, const AltroOptions& options, AltroResult* result = nullptr);

Certificate certify(const Game& game, const Trajectory& candidate,
                    const CertificateOptions& options = {});

/// The certificate of a candidate whose agents split into interaction groups that never come
/// within range of each other's pair terms (game/decompose.hpp): every agent is judged in its
/// group's game, the others' agents left out. Sound for the whole game: the pair terms left out
/// are costs >= 0 that vanish at the candidate and constraints satisfied there, so a group's
/// best-response problem is a relaxation of the whole game's (never a higher optimum, the same
/// KKT conditions at the candidate): no gain found in it means none in the whole game either.
/// When two groups do meet on the candidate, the whole game is certified instead.
Certificate certify_groups(const Game& game, const std::vector<std::vector<int>>& groups,
                           const Trajectory& candidate, const CertificateOptions& options = {});
/// The starts the certificate tries, in words (for reports).
std::string certificate_starts(const CertificateOptions& options);

}  // namespace gameplan
