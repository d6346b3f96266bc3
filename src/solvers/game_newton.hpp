#pragma once
// Internal: the direct solvers' Newton step on the players' first-order conditions, with the
// curvature each player's own problem needs (the game's version of IPOPT's inertia correction).
//
// Newton on the stacked KKT conditions treats a player's maximum like its minimum: the step
// heads for any stationary point. IPOPT keeps a minimiser's step by counting the negative pivots
// of the KKT matrix and shifting the Hessian of the Lagrangian by delta I until the inertia is
// right. Here each player has its own problem, so each is checked on its own: player p's own
// Riccati recursion (its controls only, the others' held, so only its own states move) factorises
// S^p_k = Quu^pp + B_p' V^p B_p
// by Cholesky at every stage, which succeeds exactly when p's reduced Hessian is positive
// definite. Where it fails, p's primal Hessian (its control rows and its state rows) is shifted
// by delta_p, with IPOPT's rule (1e-4 the first time, then a third of the last shift; x100, then
// x8, until it holds). The coupled step then comes from the stage recursion (game_riccati.hpp),
// or from a general sparse LU of the same matrix where a stage's coupled system is singular.
#include <Eigen/Cholesky>
#include <Eigen/SparseLU>
#include <vector>

#include "game_kkt.hpp"
#include "game_riccati.hpp"

namespace gameplan::detail {

struct GameNewtonStats {
  int shifted_players = 0;  // players whose Hessian this step shifted
  double largest_shift = 0.0;
  bool sparse_fallback = false;  // a stage's coupled system was singular: the step came from the sparse LU
};

class GameNewton {
 public:
  /// q's stage blocks are read and shifted in place by step().
  explicit GameNewton(GameKkt& q);
  /// dz (the stage unknowns) with J dz = -G for the blocks in q.stages (linearized by the caller,
  /// with whatever it added to them), each player's Hessian shifted as its own problem needs.
  /// False when no step exists (a shift beyond 1e20, or the sparse LU also singular).
  bool step(const Vec& G, Vec& dz, GameNewtonStats& stats);
  /// Turns the curvature check off (the step of the unshifted matrix, as plain Newton).
  void set_inertia_correction(bool on) { correct_ = on; }

 private:
  bool player_convex(int p);  // player p's own Riccati recursion, by Cholesky at every stage

  GameKkt& q_;
  GameRiccati riccati_;
  FixedPatternMatrix J_;
  Eigen::SparseLU<Eigen::SparseMatrix<double>, Eigen::COLAMDOrdering<int>> lu_;
  bool analyzed_ = false, correct_ = true;
  std::vector<double> last_shift_;  // per player: the shift of the last step that needed one
  std::vector<Eigen::LLT<Mat>> llt_;  // per player: of S^p_k (m_p x m_p)
  Mat V_, VA_, VB_, Sux_, Z_;
  std::vector<Mat> Suu_;
};

}  // namespace gameplan::detail
