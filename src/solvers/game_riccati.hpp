#pragma once
// Internal: the Newton step of the players' first-order conditions (game_kkt.hpp) by a backward
// recursion over the stages, as the open-loop Nash solution of an LQ game is computed (Basar &
// Olsder, ch. 6; iLQGames' open-loop variant), instead of a general sparse LU of the whole
// matrix. Each player p carries a costate map dmu^p_{k-1} = M^p_k dX_k + m^p_k; at each stage
// the players' control rows, with the dynamics substituted, form one coupled system
//   S_k dU_k = -P_k dX_k - s_k,   S_k = Quu + [B_p' M^p_{k+1} B]_p,  P_k = Qux + [B_p' M^p_{k+1} A]_p,
// solved by an LU of S_k (nu x nu), and
//   M^p_k = Qxx^p + Qxu^p K_k + A' M^p_{k+1} (A + B K_k),   K_k = -S_k^-1 P_k.
// The step is the exact solution of the same linear system; A and B are block diagonal (each
// agent moves itself), which the products use: O(T N nx^2 (nu + n_p)) and no allocation after
// construction. It fails (factorize returns false) when an S_k is singular: the
// players' coupled control system at that stage has no unique solution, and a caller then
// regularises or factorises the whole matrix.
#include <Eigen/LU>
#include <vector>

#include "game_kkt.hpp"

namespace gameplan::detail {

class GameRiccati {
 public:
  explicit GameRiccati(const GameKkt& q);
  /// Factorises the stage blocks in q.stages (GameKkt::linearize, plus whatever the solver added
  /// to them). An S_k whose smallest LU pivot is below `min_pivot_ratio` times its largest
  /// counts as singular.
  bool factorize(const GameKkt& q, double min_pivot_ratio = 1e-13);
  /// The stage part of dz with J dz = -G (G's stage rows as GameKkt::residual lays them out).
  void solve(const GameKkt& q, const Vec& G, Vec& dz);
  /// The stage whose S_k failed the last factorize (-1 when it succeeded).
  int failed_stage() const { return failed_; }

 private:
  std::vector<Eigen::PartialPivLU<Mat>> lu_;  // of S_k, k = 0..T-1
  std::vector<Mat> K_;                        // k = 1..T-1 (K_0 unused: dX_0 = 0)
  std::vector<std::vector<Mat>> M_;           // M_[k][p], k = 1..T
  std::vector<Vec> kff_;                      // per stage, from solve
  std::vector<std::vector<Vec>> mvec_;        // m^p_k, k = 1..T
  std::vector<Mat> W_, MA_;                   // per player, one stage: M^p B and M^p A
  Mat S_, P_, X_;
  Vec s_, w_, v_, dx_;
  int failed_ = -1;
};

/// Products with the block-diagonal A and B of one stage (game_kkt.hpp's xoff, n, uoff, m).
struct StageProducts {
  const GameKkt& q;
  const GameKkt::StageBlocks& st;
  /// out = M B, out = M A (M: rows x nx).
  template <class In, class Out>
  void right_B(const In& M, Out&& out) const {
    for (size_t a = 0; a < q.n.size(); ++a)
      out.middleCols(q.uoff[a], q.m[a]).noalias() =
          M.middleCols(q.xoff[a], q.n[a]) * st.B.block(q.xoff[a], q.uoff[a], q.n[a], q.m[a]);
  }
  template <class In, class Out>
  void right_A(const In& M, Out&& out) const {
    for (size_t a = 0; a < q.n.size(); ++a)
      out.middleCols(q.xoff[a], q.n[a]).noalias() =
          M.middleCols(q.xoff[a], q.n[a]) * st.A.block(q.xoff[a], q.xoff[a], q.n[a], q.n[a]);
  }
  /// out += A' X (X: nx x cols).
  template <class In, class Out>
  void add_left_At(const In& X, Out&& out) const {
    for (size_t a = 0; a < q.n.size(); ++a)
      out.middleRows(q.xoff[a], q.n[a]).noalias() +=
          st.A.block(q.xoff[a], q.xoff[a], q.n[a], q.n[a]).transpose() * X.middleRows(q.xoff[a], q.n[a]);
  }
  /// out += B_p' X (player p's controls' rows; X: nx x cols).
  template <class In, class Out>
  void add_left_Bpt(size_t p, const In& X, Out&& out) const {
    out.noalias() += st.B.block(q.xoff[p], q.uoff[p], q.n[p], q.m[p]).transpose() * X.middleRows(q.xoff[p], q.n[p]);
  }
};

}  // namespace gameplan::detail
