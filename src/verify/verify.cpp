#include "gameplan/verify/verify.hpp"

#include <fmt/format.h>

#include <stdexcept>

#include "gameplan/equilibrium.hpp"
#include "gameplan/game/decompose.hpp"
#include "gameplan/game/potential.hpp"

namespace gameplan {

Verification verify_trajectory(const Game& game, const Trajectory& t, const CertificateOptions& options) {
  const int T = game.horizon;
  if (t.X.rows() != game.joint_state_dim() || t.X.cols() != T + 1 || t.U.rows() != game.joint_control_dim() ||
      t.U.cols() != T)
    throw std::invalid_argument(fmt::format(
        "the trajectory is {}x{} states and {}x{} controls; the game has {}x{} and {}x{} (joint dimension x steps)",
        t.X.rows(), t.X.cols(), t.U.rows(), t.U.cols(), game.joint_state_dim(), T + 1, game.joint_control_dim(), T));
  Verification v;
  // The trajectory must be what the controls produce from the initial states.
  Ocp check = make_agent_cost_ocp(game, 0);
  Mat X;
  check.rollout(t.U, X);
  v.dynamics_gap = (X - t.X).cwiseAbs().maxCoeff();
  // Agents that never come within a pair term's range (+ the margin) of each other are judged
  // in their groups' games (a relaxation of the whole game's best responses: see certify_groups).
  const auto groups = trajectory_groups(game, t, EquilibriumOptions{}.decomposition_margin);
  v.certificate = certify_groups(game, groups, t, options);
  if (!(v.dynamics_gap <= 1e-6 * (1.0 + t.X.cwiseAbs().maxCoeff()))) {
    v.certificate.certified = false;
    v.certificate.reason =
        fmt::format("the states do not follow from the controls and initial states (gap {:.2e})", v.dynamics_gap);
  }
  return v;
}

}  // namespace gameplan
