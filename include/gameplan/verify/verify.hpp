#pragma once
// The check of a given joint trajectory (gameplan verify, gameplan.verify in Python).
#include "gameplan/verify/certificate.hpp"

namespace gameplan {

struct Verification {
  Certificate certificate;
  /// Largest |x - rollout(u)|: the states must follow from the controls and the initial states.
  double dynamics_gap = 0.0;
};

/// The Nash certificate of `trajectory`: the agents judged in the interaction groups it forms
/// (certify_groups), and not certified when its states do not follow from its controls. Throws
/// std::invalid_argument when its shape does not fit the game.
Verification verify_trajectory(const Game& game, const Trajectory& trajectory, const CertificateOptions& options);

}  // namespace gameplan
