#pragma once
// The exact open-loop Nash equilibrium of an N-player linear-quadratic game, independent of
// the potential construction: all players' first-order conditions (dynamics, costates and
// stationarity) stacked into one sparse linear system (Basar & Olsder, Theorem 6.2). States and
// costates stay unknowns: eliminating the states into powers of A loses digits quickly.
#include <memory>
#include <vector>

#include "gameplan/game/game.hpp"

namespace gameplan {

/// x_{k+1} = A x_k + sum_i B_i u^i_k;
/// J^i = sum_{k<T} [1/2 x_k' Q^i x_k + q^i_k' x_k + 1/2 u^i_k' R^i u^i_k] + 1/2 x_T' Qf^i x_T + qf^i' x_T.
struct LqGame {
  Mat A;
  std::vector<Mat> B;            // n x m_i
  std::vector<Mat> Q, Q_terminal;  // n x n
  std::vector<Mat> q;            // n x T (linear state terms per stage); empty = 0
  std::vector<Vec> q_terminal;   // n; empty = 0
  std::vector<Mat> R;            // m_i x m_i
  int horizon = 0;
  int num_players() const { return static_cast<int>(B.size()); }
};

/// The LQ game a Game describes: linear dynamics and quadratic costs only (own costs, joint
/// state costs). Throws std::invalid_argument naming what is not linear-quadratic.
LqGame lq_game_from(const Game& game);

class LqNashSolver {
 public:
  /// Assembles and factorises the KKT system once; throws if it is singular.
  explicit LqNashSolver(const LqGame& game);
  ~LqNashSolver();
  LqNashSolver(LqNashSolver&&) noexcept;
  LqNashSolver& operator=(LqNashSolver&&) noexcept;
  /// The equilibrium trajectory from x0 (joint state; controls stacked by player).
  Trajectory solve(const Vec& x0) const;
  /// Normwise backward error |K z - b| / (|K| |z| + |b|) of the last solve's linear system.
  double last_relative_residual() const { return residual_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  mutable double residual_ = 0.0;
};

}  // namespace gameplan
