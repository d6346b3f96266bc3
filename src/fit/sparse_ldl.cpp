#include "sparse_ldl.hpp"

#include <cholmod.h>

#include <algorithm>
#include <cmath>
#include <new>

namespace gameplan::detail {

struct SparseLdl::Cholmod {
  cholmod_common c;
  cholmod_sparse* K = nullptr;
  cholmod_factor* L = nullptr;
  Cholmod() {
    cholmod_start(&c);
    c.print = 0;
    c.error_handler = nullptr;
    c.supernodal = CHOLMOD_SIMPLICIAL;  // LDL' of an indefinite matrix
    c.final_ll = 0;
  }
  ~Cholmod() {
    cholmod_free_factor(&L, &c);
    cholmod_free_sparse(&K, &c);
    cholmod_finish(&c);
  }
};

SparseLdl::SparseLdl(const Eigen::SparseMatrix<double>& K, const std::vector<char>& primal)
    : cm_(std::make_unique<Cholmod>()) {
  Cholmod& m = *cm_;
  const int n = static_cast<int>(K.rows());
  // The upper triangle with the shifts, column by column (CHOLMOD's stype 1).
  double largest = 0.0;
  for (int j = 0; j < K.outerSize(); ++j)
    for (Eigen::SparseMatrix<double>::InnerIterator it(K, j); it; ++it) largest = std::max(largest, std::abs(it.value()));
  const double delta = 1e-10 * std::max(1.0, largest);
  std::vector<Eigen::Triplet<double>> upper;
  upper.reserve(static_cast<size_t>(K.nonZeros()) / 2 + static_cast<size_t>(n));
  for (int j = 0; j < K.outerSize(); ++j)
    for (Eigen::SparseMatrix<double>::InnerIterator it(K, j); it; ++it)
      if (it.row() <= it.col()) upper.emplace_back(static_cast<int>(it.row()), static_cast<int>(it.col()), it.value());
  for (int j = 0; j < n; ++j) upper.emplace_back(j, j, primal[static_cast<size_t>(j)] ? delta : -delta);
  Eigen::SparseMatrix<double> U(n, n);
  U.setFromTriplets(upper.begin(), upper.end());
  U.makeCompressed();
  m.K = cholmod_allocate_sparse(n, n, static_cast<size_t>(U.nonZeros()), 1, 1, 1, CHOLMOD_REAL, &m.c);
  if (!m.K) throw std::bad_alloc();
  std::copy(U.outerIndexPtr(), U.outerIndexPtr() + n + 1, static_cast<int*>(m.K->p));
  std::copy(U.innerIndexPtr(), U.innerIndexPtr() + U.nonZeros(), static_cast<int*>(m.K->i));
  std::copy(U.valuePtr(), U.valuePtr() + U.nonZeros(), static_cast<double*>(m.K->x));
  m.L = cholmod_analyze(m.K, &m.c);
  if (!m.L) throw std::bad_alloc();
  flops_ = m.c.fl;
}

SparseLdl::~SparseLdl() = default;

bool SparseLdl::factor() {
  Cholmod& m = *cm_;
  cholmod_factorize(m.K, m.L, &m.c);
  return m.c.status == CHOLMOD_OK;
}

Vec SparseLdl::solve(const Vec& b) const {
  Cholmod& m = *cm_;
  cholmod_dense B;
  B.nrow = B.d = static_cast<size_t>(b.size());
  B.ncol = 1;
  B.nzmax = B.nrow;
  B.x = const_cast<double*>(b.data());
  B.z = nullptr;
  B.xtype = CHOLMOD_REAL;
  B.dtype = CHOLMOD_DOUBLE;
  cholmod_dense* X = cholmod_solve(CHOLMOD_A, m.L, &B, &m.c);
  if (!X) return Vec::Constant(b.size(), std::nan(""));
  Vec out = Eigen::Map<const Vec>(static_cast<const double*>(X->x), b.size());
  cholmod_free_dense(&X, &m.c);
  return out;
}

}  // namespace gameplan::detail
