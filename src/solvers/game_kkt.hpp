#pragma once
// Internal: every player's first-order conditions of an open-loop game, for the direct solvers
// (algames.cpp, mcp.cpp). The unknowns, stage by stage: z = [u_0, x_1, mu^1_0 .. mu^N_0, u_1,
// x_2, ...] with mu^p_k player p's multiplier on the joint dynamics f(x_k, u_k) - x_{k+1};
// the rows follow the same layout, [player rows of u_k; dynamics k; players' rows of x_{k+1}],
// so row and column blocks pair up and the Jacobian is block banded. A solver may append
// unknowns and rows after the T stage blocks (the MCP's constraint multipliers).
//   r_u^p(k) = d l^p/du^p_k + B_k(:, p)' mu^p_k
//   r_x^p(k) = d l^p/dx_k + A_k' mu^p_k - mu^p_{k-1}   (no A term at k = T)
// with l^p the player's stage objective (its cost, plus whatever the solver adds).
#include <Eigen/SparseCore>
#include <algorithm>
#include <memory>
#include <vector>

#include "gameplan/game/game.hpp"
#include "gameplan/solvers/ilqr.hpp"

namespace gameplan::detail {

struct GameKkt {
  explicit GameKkt(const Game& g);

  Ocp joint;                                  // the dynamics and every shared constraint
  std::vector<int> joint_sources;             // SharedConstraint of each joint constraint term
  std::vector<std::unique_ptr<Ocp>> player;   // J^p and the constraints p is part of
  std::vector<std::vector<int>> player_sources;
  std::vector<std::unique_ptr<StageObjective>> objective;  // set by the solver
  std::vector<int> uoff, m;   // player p's controls: m[p] from uoff[p]
  std::vector<int> xoff, n;   // player p's own states: n[p] from xoff[p] (A and B are block diagonal)
  int N = 0, T = 0, nx = 0, nu = 0, stride = 0;
  int stage_unknowns() const { return T * stride; }
  int u(int k) const { return k * stride; }
  int x(int k) const { return (k - 1) * stride + nu; }  // k >= 1
  int mu(int p, int k) const { return k * stride + nu + nx + p * nx; }
  int row_u(int k) const { return k * stride; }
  int row_dyn(int k) const { return k * stride + nu; }
  int row_x(int p, int k) const { return (k - 1) * stride + nu + nx + p * nx; }  // k >= 1

  CVecRef state(const Vec& z, int k) const { return k == 0 ? CVecRef(x0) : CVecRef(z.segment(x(k), nx)); }
  CVecRef control(const Vec& z, int k) const { return k == T ? CVecRef(zero_u) : CVecRef(z.segment(u(k), nu)); }

  /// z from controls (the states their rollout, the multipliers zero); and back.
  void from_controls(const Mat& U, Vec& z);
  /// traj.U from z and traj.X the states in z (not a rollout).
  void to_trajectory(const Vec& z, Trajectory& traj) const;

  /// The stationarity and dynamics rows of G (the first stage_unknowns() entries).
  void residual(const Vec& z, Vec& G);
  /// max |stationarity rows| and max |dynamics rows| of G.
  void measure(const Vec& G, double& optimality, double& dynamics) const;

  /// The stage rows' Jacobian at z by stage, into `stages`: `reg` is added to every player's
  /// primal Hessian diagonal (its own controls' rows and its state rows).
  void linearize(const Vec& z, double reg);
  /// Adds delta to player p's primal Hessian diagonal in the stage blocks (its control rows'
  /// own controls and its state rows), at every stage.
  void shift_primal(int p, double delta);
  /// Every structural entry of the stage blocks as they are now (no linearization).
  template <class Emit>
  void emit_jacobian(Emit&& emit) const;

  /// The Jacobian's blocks at stage k (0..T). Rows of the players' control conditions are
  /// stacked by player as the controls are: Quu.row(uoff[p] + i) is player p's i-th.
  ///   player p's control rows:  Quu dU_k + Qux dX_k + B_p' dmu^p_k
  ///   the dynamics rows:        A dX_k + B dU_k - dX_{k+1}
  ///   player p's state rows:    Qxx[p] dX_k + Qxu[p] dU_k + A' dmu^p_k - dmu^p_{k-1}
  /// (k = T: no dynamics, no control rows, Qxu and A unused; k = 0: no state rows, Qux unused).
  struct StageBlocks {
    Mat A, B, Quu, Qux;
    std::vector<Mat> Qxx, Qxu;
  };
  std::vector<StageBlocks> stages;

  // scratch
  StageDerivatives d;
  Mat A, B, Hxx, Hux, Huu, Hb;
  Vec f, x0, zero_u, scratch;

 private:
  // mu^p_k contracted with the second derivatives of the joint dynamics at stage k.
  void dynamics_curvature(const Vec& z, int p, int k);
};

/// A sparse matrix with a fixed pattern whose values are written in place: the pattern is built
/// once from a visit, then each visit in the same order adds into the entries' slots.
class FixedPatternMatrix {
 public:
  void build(int n, const std::vector<Eigen::Triplet<double>>& entries);
  void zero() { std::fill(J_.valuePtr(), J_.valuePtr() + J_.nonZeros(), 0.0); }
  void add(size_t entry, double v) { J_.valuePtr()[slot_[entry]] += v; }
  const Eigen::SparseMatrix<double>& matrix() const { return J_; }

 private:
  Eigen::SparseMatrix<double> J_;
  std::vector<int> slot_;
};

template <class Emit>
void GameKkt::emit_jacobian(Emit&& emit) const {
  auto block = [&](int r0, int c0, const Mat& M) {
    for (int j = 0; j < M.cols(); ++j)
      for (int i = 0; i < M.rows(); ++i) emit(r0 + i, c0 + j, M(i, j));
  };
  auto minus_identity = [&](int r0, int c0, int size) {
    for (int i = 0; i < size; ++i) emit(r0 + i, c0 + i, -1.0);
  };
  for (int k = 0; k <= T; ++k) {
    const StageBlocks& s = stages[static_cast<size_t>(k)];
    if (k < T) {
      if (k >= 1) block(row_dyn(k), x(k), s.A);
      block(row_dyn(k), u(k), s.B);
      minus_identity(row_dyn(k), x(k + 1), nx);
    }
    for (int p = 0; p < N; ++p) {
      const int uo = uoff[static_cast<size_t>(p)], mp = m[static_cast<size_t>(p)];
      if (k < T) {
        for (int j = 0; j < nu; ++j)
          for (int i = 0; i < mp; ++i) emit(row_u(k) + uo + i, u(k) + j, s.Quu(uo + i, j));
        if (k >= 1)
          for (int j = 0; j < nx; ++j)
            for (int i = 0; i < mp; ++i) emit(row_u(k) + uo + i, x(k) + j, s.Qux(uo + i, j));
        for (int j = 0; j < nx; ++j)
          for (int i = 0; i < mp; ++i) emit(row_u(k) + uo + i, mu(p, k) + j, s.B(j, uo + i));
      }
      if (k >= 1) {
        block(row_x(p, k), x(k), s.Qxx[static_cast<size_t>(p)]);
        if (k < T) {
          block(row_x(p, k), u(k), s.Qxu[static_cast<size_t>(p)]);
          for (int j = 0; j < nx; ++j)
            for (int i = 0; i < nx; ++i) emit(row_x(p, k) + i, mu(p, k) + j, s.A(j, i));
        }
        minus_identity(row_x(p, k), mu(p, k - 1), nx);
      }
    }
  }
}

}  // namespace gameplan::detail
