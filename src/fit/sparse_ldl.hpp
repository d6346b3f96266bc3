#pragma once
// A symmetric indefinite sparse matrix (a KKT matrix) factored by CHOLMOD's simplicial LDL'
// with its fill-reducing ordering, after quasi-definite shifts (+delta on the primal unknowns,
// -delta on the multipliers) so that no pivot is zero whatever the order; a caller refines
// its solves against the unshifted matrix. Where the agents interact in few pairs (a crowd)
// the factor's fill follows the pairs, where a Riccati recursion is dense in the joint state.
#include <Eigen/SparseCore>

#include <memory>
#include <vector>

#include "gameplan/types.hpp"

namespace gameplan::detail {

class SparseLdl {
 public:
  /// K symmetric (both triangles stored); primal[j] true for a primal unknown.
  SparseLdl(const Eigen::SparseMatrix<double>& K, const std::vector<char>& primal);
  ~SparseLdl();
  SparseLdl(const SparseLdl&) = delete;
  SparseLdl& operator=(const SparseLdl&) = delete;
  /// The numeric factorisation; false where CHOLMOD refuses it (a zero pivot).
  bool factor();
  /// Flops of one numeric factorisation (the symbolic analysis's count).
  double flops() const { return flops_; }
  /// The shifted matrix's solve (refine against K for K's).
  Vec solve(const Vec& b) const;

 private:
  struct Cholmod;
  std::unique_ptr<Cholmod> cm_;
  double flops_ = 0.0;
};

}  // namespace gameplan::detail
