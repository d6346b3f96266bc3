#pragma once
// Numeric check of Lemma 1 for costs given as functions: at sample points, is each agent's
// gradient with respect to its own state and control a positive multiple w^i of the
// potential's, with one multiplier per agent for the whole horizon (Theorem 1 needs constant
// weights)?
#include <functional>
#include <string>
#include <vector>

#include "gameplan/game/potential.hpp"

namespace gameplan {

/// l(k, x, u) on the joint state and control; at k == T only x matters.
using StageFunction = std::function<double(int k, const Vec& x, const Vec& u)>;

struct AgentBlock {
  int state_offset = 0, state_dim = 0, control_offset = 0, control_dim = 0;
};

struct Lemma1Sample {
  int k = 0;
  Vec x, u;
};

struct Lemma1Check {
  bool holds = true;
  /// Multiplier w fitted per agent and sample (NaN where both gradients vanish).
  Mat multipliers;
  double max_residual = 0.0;  // max |g_i - w g_P| / max(|g_i|, |g_P|)
  std::string message;        // the first failure, naming agent and sample
};

/// Central finite differences with step h.
Lemma1Check check_lemma1(const std::vector<StageFunction>& agent_costs,
                         const StageFunction& potential, const std::vector<AgentBlock>& blocks,
                         const std::vector<Lemma1Sample>& samples, double tolerance = 1e-6,
                         double h = 1e-6);

/// The same check on a game and its constructed potential, at `count` random states and
/// controls around the initial state (seeded); also compares the fitted multipliers with the
/// weights of the analysis.
Lemma1Check check_lemma1(const Game& game, const PotentialAnalysis& analysis, int count,
                         unsigned seed, double tolerance = 1e-5);

}  // namespace gameplan
