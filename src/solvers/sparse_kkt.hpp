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
// fill-reducing ordering (AMD or METIS, CHOLMOD's choice) exploits it.
//
// It is solved through its regularisation [H + eps I, G'; G, -delta I] with the multipliers
// eliminated: nu = G z / delta leaves the primal system
//
//     S z = -g,   S = H + eps I + G'G / delta,
//
// which is positive definite exactly when the regularised KKT matrix has the inertia of a
// convex step (the Schur complement of its -delta I block; Sylvester's law of inertia), that is
// when the subproblem is convex in the controls on the dynamics (Finsler's lemma, delta small):
// the Riccati's test "every Quu_k positive definite". So S is factored by CHOLMOD's supernodal
// Cholesky (dense BLAS-3 updates of its supernodes, where the indefinite KKT matrix allowed only
// the simplicial LDL'), a step that is not convex fails at its first non-positive pivot instead
// of costing a whole factorisation, and iterative refinement against the unregularised KKT
// system (primal and multipliers) takes eps and delta out again.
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
  const char* factorization = "";  // supernodal or simplicial (CHOLMOD's choice by flops per entry)
};

/// CHOLMOD's choice by flops per factor entry (supernodal from 40), or one of the two forced.
enum class Factorization { Auto, Simplicial, Supernodal };

class SparseKkt {
 public:
  /// For a problem whose blocks are all free (x and xc coincide).
  SparseKkt(int horizon, std::vector<FreeBlock> blocks, int nx, int nu,
            Factorization factorization = Factorization::Auto);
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
  /// false when the subproblem is not convex in the controls (S is not positive definite), or a
  /// number is not finite.
  bool solve(double reg, bool with_dynamics_curvature, Mat& du, Mat& dx, double& dV1);

  const SparseKktStats& stats() const { return stats_; }

 private:
  struct Cholmod;
  // One cost entry of S's upper triangle: *p1 + *p2 (a dynamics Hessian entry, when the
  // curvature is asked for), added to entry `at` of S.
  struct Slot {
    const double* p1 = nullptr;
    const double* p2 = nullptr;
    int at = 0;
  };
  // An entry of the pattern before assembly: a cost slot (penalty < 0), or the place of entry
  // `penalty` of the dynamics blocks' G'G (see PenaltyBlock).
  struct Entry {
    int r, c;  // r <= c
    Slot s;
    bool control_diagonal = false;
    int penalty = -1;
  };
  // The dynamics rows of block b at stage k touch x_k (k > 0), u_k and x_{k+1} of that block:
  // M = [-A_k  -B_k  I] over those unknowns, and G'G / delta adds M'M / delta there.
  struct PenaltyBlock {
    int k, b, size, offset;  // offset: its first entry in penalty_at_ (upper triangle, column-wise)
  };
  void entries(std::vector<Entry>& e) const;  // the pattern's entries, in the unknowns' own order
  void assemble(std::vector<Entry>& e);  // S's pattern, slots and diagonals from the entries
  void build();  // the ordering, S in that order, and the symbolic analysis
  std::vector<int> penalty_unknowns(int k, int b) const;  // x_k (k > 0), u_k, x_{k+1} of block b
  void add_penalties(double* Sx, double inv_delta);
  // visit(row, unknown, coefficient) for every entry of G (the rows dx_{k+1} - A_k dx_k - B_k du_k).
  template <class Visit>
  void for_each_G_entry(Visit&& visit) const;
  void multiply_G(const double* z, Vec& Gz) const;          // Gz = G z (z in S's order)
  void add_G_transpose(const Vec& w, double s, double* z) const;  // z += s G' w
  std::vector<Entry> entries_, sorted_;  // build's and assemble's buffers
  std::vector<int> column_start_, column_next_;
  std::vector<int> pos_;  // an unknown's place in S (the fill-reducing order)
  int u_index(int k) const { return k * stride_; }
  int x_index(int k) const { return (k - 1) * stride_ + nu_; }  // k >= 1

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
  std::vector<PenaltyBlock> penalty_blocks_;
  std::vector<int> penalty_at_;          // S's entry of each penalty entry
  Mat M_;                                // one penalty block's M
  std::vector<int> diagonal_;            // S's entry of each unknown's diagonal
  std::vector<int> control_diagonal_;    // S's entries of the controls' diagonal (reg)
  Vec Gd_, multipliers_, defect_;  // per dynamics row (T nx)
  std::unique_ptr<Cholmod> cm_;
  SparseKktStats stats_;
};

}  // namespace gameplan::detail
