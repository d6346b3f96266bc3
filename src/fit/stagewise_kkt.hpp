#pragma once
// The KKT system of an equality-constrained LQ problem over a horizon, the one that gives an
// equilibrium's sensitivities (fit/sensitivity), solved stage by stage:
//   - without the held constraint rows it is an LQR problem: a Riccati recursion factors it once
//     (O(T n^3), every Q_uu LU-factored, so it need not be positive definite, only regular) and
//     each right-hand side costs a backward and a forward sweep (O(T n^2));
//   - the m held rows E enter through their Schur complement S = E K0^-1 E' (m sweeps to form).
// Each solve is checked against the sparse matrix and refined once; a stage whose Q_uu is
// singular, a singular S, or a residual that stays large sends the caller to a sparse LU.
#include <Eigen/SparseCore>
#include <Eigen/LU>

#include <vector>

#include "gameplan/types.hpp"

namespace gameplan::detail {

/// The stage blocks of the KKT matrix, in the layout lambda_k, x_k, u_k, rows at step k.
struct KktStages {
  int T = 0, nx = 0, nu = 0;
  std::vector<Mat> Hxx, Huu, Hux, A, B;  // Hxx: T + 1; the rest T
  struct Row {
    int step;
    Vec ex, eu;  // the row's entries on x_step and u_step (eu empty at T)
  };
  std::vector<Row> rows;
};

class StagewiseKkt {
 public:
  /// Factors the recursion; ok() is false when a stage or the Schur complement is singular.
  explicit StagewiseKkt(const KktStages& stages);
  bool ok() const { return ok_; }
  /// K^-1 b in the layout's order: offsets of lambda_k / x_k / u_k per stage and of the rows.
  Vec solve(const Vec& b, const std::vector<int>& stage, const std::vector<int>& row_at) const;

 private:
  /// K0^-1 b for the problem without the rows: z as x (nx x T+1), u (nu x T), lambda. The
  /// primal right-hand side must be zero after stage `last` (bl may not be): the backward
  /// sweep starts there (a row's force acts at one stage).
  void sweep(const Mat& bx, const Mat& bu, const Mat& bl, Mat& x, Mat& u, Mat& lambda, int last) const;
  const KktStages& s_;
  bool ok_ = true;
  std::vector<Mat> P_;                       // value Hessians P_0..P_T
  std::vector<Eigen::PartialPivLU<Mat>> Quu_;
  std::vector<Mat> K_;                       // feedback gains
  Mat Zx_, Zu_, Zl_;                         // K0^-1 E' per row: states, controls, costates stacked
  Eigen::PartialPivLU<Mat> S_;
  struct Workspace {
    Mat kff;
    Vec p, g, qx, qu;
  };
  mutable Workspace work_;  // the sweeps' vectors, sized at the first (solves are const)
};

}  // namespace gameplan::detail
