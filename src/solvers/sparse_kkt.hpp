#pragma once
// The Newton step of iLQR's linear-quadratic subproblem as one sparse linear solve over the whole
// horizon, instead of the Riccati recursion. The Riccati recursion is one elimination order (time
// first); with many coupled agents its value function fills in densely, O(nf^3) per stage. The
// same step is the solution of the whole-horizon KKT system
//
//     [ H   G' ] [ z  ]   [ -g ]      z = (du_0, dx_1, du_1, dx_2, ..., dx_T), nu the dynamics'
//     [ G   0  ] [ nu ] = [  0 ]      multipliers, G z = 0: dx_{k+1} = A_k dx_k + B_k du_k,
//
// whose pattern is the agents' own blocks plus the pairs that a term couples at a stage, and a
// fill-reducing ordering (AMD or METIS, CHOLMOD's choice) exploits it. CHOLMOD factors it as
// LDL' (simplicial: its supernodal factorisation is LL' only, and this matrix is indefinite)
// with small quasi-definite shifts (+delta on the primal diagonal, -delta on the dual one) so that
// every ordering has non-zero pivots, and iterative refinement against the unshifted system takes
// the shifts out again. The Riccati's test "every Quu_k positive definite" is the inertia of this
// matrix: as many positive pivots as primal unknowns (Sylvester's law of inertia).
//
// The pattern is the union of the agent pairs coupled at each stage since the last reset: it only
// grows, so the symbolic analysis is redone only when a new pair comes within range.
#include <cstdint>
#include <memory>
#include <vector>

#include "gameplan/ocp/ocp.hpp"

namespace gameplan::detail {

struct SparseKktStats {
  long long analyses = 0;        // symbolic analyses (pattern changes) so far
  long long factorizations = 0;
  long long refused = 0;         // factorisations without the inertia of a convex step
  long long refinements = 0;     // iterative-refinement steps after the first solve
  double matrix_nonzeros = 0;    // of the upper triangle of the KKT matrix
  double factor_nonzeros = 0;    // of L (CHOLMOD's lnz)
  double factor_flops = 0;       // of one numeric factorisation (CHOLMOD's fl)
  int unknowns = 0;
  const char* ordering = "";     // the fill-reducing ordering CHOLMOD chose
};

class SparseKkt {
 public:
  /// For a problem whose blocks are all free (x and xc coincide).
  SparseKkt(int horizon, std::vector<FreeBlock> blocks, int nx, int nu);
  ~SparseKkt();
  SparseKkt(const SparseKkt&) = delete;
  SparseKkt& operator=(const SparseKkt&) = delete;

  /// Forgets the pairs seen so far (a new solve).
  void reset_pattern();
  /// Adds the agent pairs whose off-diagonal blocks of the stage models l_0..l_T are non-zero
  /// (the culling is exact: a pair term out of range writes exact zeros) and re-analyses when
  /// the pattern grew. Allocates only then.
  void update_pattern(const std::vector<StageDerivatives>& l, const std::vector<Mat>& A,
                      const std::vector<Mat>& B);
  /// The costate-weighted dynamics Hessian of block b at stage k ((n+m) x (n+m), [xx xu; ux uu]),
  /// added to the stage's own blocks when `with_dynamics_curvature` is passed to solve().
  Eigen::Block<Mat> dynamics_hessian(int k, int b);

  /// The Newton step for the stage models l, A, B of the current pattern, with `reg` added to
  /// the controls' diagonal (the Riccati's regularised Quu): du (nu x T), dx (nx x (T+1), column
  /// 0 zero), and dV1 = g'z (the model's first-order decrease; its second-order term is -dV1/2).
  /// false when the matrix does not have the inertia of a subproblem that is convex in the
  /// controls, or a number is not finite.
  bool solve(double reg, bool with_dynamics_curvature, Mat& du, Mat& dx, double& dV1);

  const SparseKktStats& stats() const { return stats_; }

 private:
  struct Cholmod;
  // One stored entry of the upper triangle: s1 * *p1 + *p2 (a dynamics Hessian entry, when the
  // curvature is asked for) + constant.
  struct Slot {
    const double* p1 = nullptr;
    double s1 = 1.0;
    const double* p2 = nullptr;
    double constant = 0.0;
  };
  struct Entry {
    int r, c;  // r <= c
    Slot s;
    bool control_diagonal;
  };
  std::vector<Entry> entries() const;  // the pattern's entries, in the unknowns' own order
  void assemble(std::vector<Entry>& e);  // K, slots and diagonals from the entries
  void build();  // the ordering, K in that order, and the symbolic analysis
  std::vector<int> pos_;  // an unknown's place in K (the fill-reducing order)
  int u_index(int k) const { return k * stride_; }
  int x_index(int k) const { return (k - 1) * stride_ + nu_; }  // k >= 1
  int nu_index(int k) const { return (k - 1) * stride_ + nu_ + nx_; }  // row of dx_k's dynamics

  int T_, nx_, nu_, N_, stride_, n_;
  std::vector<FreeBlock> blocks_;
  std::vector<int> local_;               // Ocp block index -> index in blocks_, or -1
  int local_of(int block) const {
    return block >= 0 && block < static_cast<int>(local_.size()) ? local_[static_cast<size_t>(block)] : -1;
  }
  std::vector<int> ddp_offset_;          // column of block b in a stage's dynamics Hessians
  std::vector<Mat> ddp_;                 // per stage
  std::vector<std::vector<std::uint8_t>> coupled_;  // per stage, N x N (a < b): a pair term acts
  const std::vector<StageDerivatives>* l_ = nullptr;
  const std::vector<Mat>* A_ = nullptr;
  const std::vector<Mat>* B_ = nullptr;
  bool dirty_ = true;
  std::vector<std::vector<std::uint8_t>> analysed_;  // the pattern the current analysis is for
  std::vector<Slot> slots_;
  std::vector<int> diagonal_;            // the slot of each unknown's diagonal entry
  std::vector<int> control_diagonal_;    // slots of the controls' diagonal (reg)
  std::vector<char> primal_;             // 1 on primal unknowns, 0 on multipliers
  int primal_count_ = 0;
  double delta_ = 0.0;
  std::unique_ptr<Cholmod> cm_;
  SparseKktStats stats_;
};

}  // namespace gameplan::detail
