#pragma once
// The Nash certificate: hold every other agent to its trajectory, solve the agent's own
// constrained problem from the candidate and from perturbed starts, and measure how much the
// agent could gain. A candidate is certified only when it is finite, feasible, and no agent
// gains more than the tolerance.
#include <string>
#include <vector>

#include "gameplan/game/game.hpp"
#include "gameplan/solvers/altro.hpp"

namespace gameplan {

struct CertificateOptions {
  double relative_tolerance = 1e-6;  // largest relative improvement that still certifies
  int perturbed_starts = 3;
  double perturbation = 0.05;        // std. deviation of the perturbed starts, times (1 + |u|)
  unsigned seed = 7;
  double active_tolerance = 1e-5;    // inequalities this close to 0 count as active (KKT)
  AltroOptions solver;               // for the best responses
  void validate() const;
};

struct AgentCertificate {
  std::string agent;
  double cost = 0.0;                 // J^i at the candidate
  double best_response_cost = 0.0;   // the lowest feasible J^i found with the others fixed
  double improvement = 0.0;          // cost - best_response_cost (> 0: the agent can gain)
  double relative_improvement = 0.0; // improvement / max(|cost|, 1e-8)
  double kkt_residual = 0.0;         // stationarity of the agent's Lagrangian at the candidate
  int starts = 0;
  int feasible_starts = 0;           // best-response solves that ended feasible
  Mat best_response_controls;        // the agent's best controls found (empty if none beat the candidate)
  double time_ms = 0.0;
};

struct Certificate {
  bool certified = false;
  std::string reason;                // why not, when not
  double max_relative_improvement = 0.0;
  double max_kkt_residual = 0.0;
  double max_violation = 0.0;        // of the candidate
  std::vector<AgentCertificate> agents;
  double time_ms = 0.0;
};

Certificate certify(const Game& game, const Trajectory& candidate,
                    const CertificateOptions& options = {});

/// Stationarity of an OCP at a trajectory, |dJ/dU + J_a' lambda|_inf over the controls, with
/// least-squares multipliers (non-negative for inequalities) of the active constraints
/// (equalities, and inequalities with c > -active_tolerance).
double kkt_residual(const Ocp& ocp, const Trajectory& t, double active_tolerance = 1e-6);

}  // namespace gameplan
