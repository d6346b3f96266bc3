#include "sparse_kkt.hpp"

#include <cholmod.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>

namespace gameplan::detail {

// CHOLMOD's state: its common block, the matrix (values rewritten in place), the symbolic and
// numeric factor, and dense vectors reused by every solve (cholmod_solve2 keeps X, Y and E).
struct SparseKkt::Cholmod {
  cholmod_common c;
  cholmod_sparse* K = nullptr;
  cholmod_factor* L = nullptr;
  cholmod_dense *b = nullptr, *z = nullptr, *r = nullptr, *dz = nullptr, *Y = nullptr, *E = nullptr;
  Cholmod() {
    cholmod_start(&c);
    c.print = 0;  // a solver never prints: failures come back as a status
    c.error_handler = nullptr;
    c.supernodal = CHOLMOD_SIMPLICIAL;  // LDL' of an indefinite matrix
    c.final_ll = 0;
    // Keep the numeric factor's layout between factorisations: packing it after each one made
    // the next one unpack (reallocate and copy) it again.
    c.final_pack = 0;
    c.final_monotonic = 0;
  }
  void free_all() {
    cholmod_free_factor(&L, &c);
    cholmod_free_sparse(&K, &c);
    for (cholmod_dense** d : {&b, &z, &r, &dz, &Y, &E}) cholmod_free_dense(d, &c);
  }
  ~Cholmod() {
    free_all();
    cholmod_finish(&c);
  }
};

SparseKkt::SparseKkt(int horizon, std::vector<FreeBlock> blocks, int nx, int nu)
    : T_(horizon), nx_(nx), nu_(nu), N_(static_cast<int>(blocks.size())), stride_(nu + 2 * nx),
      n_(horizon * (nu + 2 * nx)), blocks_(std::move(blocks)), cm_(std::make_unique<Cholmod>()) {
  int cols = 0, rows = 1;
  for (const FreeBlock& b : blocks_) {
    if (b.x != b.xc) throw std::logic_error("sparse KKT: the problem's blocks must all be free");
    ddp_offset_.push_back(cols);
    cols += b.n + b.m;
    rows = std::max(rows, b.n + b.m);
  }
  ddp_.assign(static_cast<size_t>(T_), Mat::Zero(rows, std::max(cols, 1)));
  for (size_t i = 0; i < blocks_.size(); ++i) {
    const int b = blocks_[i].block;
    if (b >= static_cast<int>(local_.size())) local_.resize(static_cast<size_t>(b) + 1, -1);
    local_[static_cast<size_t>(b)] = static_cast<int>(i);
  }
  coupled_.assign(static_cast<size_t>(T_ + 1), std::vector<std::uint8_t>(static_cast<size_t>(N_ * N_), 0));
  stats_.unknowns = n_;
}

SparseKkt::~SparseKkt() = default;

Eigen::Block<Mat> SparseKkt::dynamics_hessian(int k, int b) {
  const FreeBlock& fb = blocks_[static_cast<size_t>(b)];
  return ddp_[static_cast<size_t>(k)].block(0, ddp_offset_[static_cast<size_t>(b)], fb.n + fb.m, fb.n + fb.m);
}

void SparseKkt::reset_pattern() {
  for (auto& c : coupled_) std::fill(c.begin(), c.end(), 0);
  dirty_ = true;
}

namespace {

constexpr int kPairDilation = 3;

bool any_nonzero(const Mat& M, int r0, int c0, int rows, int cols) {
  for (int c = 0; c < cols; ++c)
    for (int r = 0; r < rows; ++r)
      if (M(r0 + r, c0 + c) != 0.0) return true;
  return false;
}

}  // namespace

void SparseKkt::update_pattern(const std::vector<StageDerivatives>& l, const std::vector<Mat>& A,
                               const std::vector<Mat>& B) {
  const bool moved = &l != l_ || &A != A_ || &B != B_;
  if (moved) dirty_ = true;  // the slots point into these buffers
  l_ = &l;
  A_ = &A;
  B_ = &B;
  for (int k = 0; k <= T_; ++k) {
    const StageDerivatives& d = l[static_cast<size_t>(k)];
    auto& c = coupled_[static_cast<size_t>(k)];
    auto visit = [&](int a, int bb) {
      std::uint8_t& flag = c[static_cast<size_t>(a * N_ + bb)];
      if (flag) return;
      const FreeBlock& p = blocks_[static_cast<size_t>(a)];
      const FreeBlock& q = blocks_[static_cast<size_t>(bb)];
      // The lower triangles of lxx and luu (as the Riccati reads them), both blocks of lux.
      // x_0 is not an unknown: stage 0's state blocks do not enter.
      bool on = k < T_ && any_nonzero(d.luu, q.u, p.u, q.m, p.m);
      if (k > 0) {
        on = on || any_nonzero(d.lxx, q.x, p.x, q.n, p.n);
        if (k < T_) on = on || any_nonzero(d.lux, p.u, q.x, p.m, q.n) || any_nonzero(d.lux, q.u, p.x, q.m, p.n);
      }
      if (on) {
        // A pair that comes within range at step k is usually within range at the steps
        // around it a few iterations later: taking them now saves analyses.
        for (int j = std::max(0, k - kPairDilation); j <= std::min(T_, k + kPairDilation); ++j)
          coupled_[static_cast<size_t>(j)][static_cast<size_t>(a * N_ + bb)] = 1;
        dirty_ = true;
      }
    };
    if (d.pairs_known) {
      // Only the pairs the stage's terms coupled can be non-zero (the rest were culled).
      for (const auto& [ba, bb] : d.pairs) {
        const int a = local_of(ba), b = local_of(bb);
        if (a >= 0 && b >= 0) visit(std::min(a, b), std::max(a, b));
      }
      continue;
    }
    for (int a = 0; a < N_; ++a)
      for (int bb = a + 1; bb < N_; ++bb) visit(a, bb);
  }
  // A pattern the current analysis was made for (a new solve's first, after an augmented-
  // Lagrangian round that ended with the same pairs) needs no new one.
  if (dirty_ && !moved && coupled_ == analysed_) dirty_ = false;
  if (dirty_) build();
}

std::vector<SparseKkt::Entry> SparseKkt::entries() const {
  const std::vector<StageDerivatives>& l = *l_;
  std::vector<Entry> e;
  auto put = [&](int r, int c, Slot s, bool cd = false) {
    if (r > c) std::swap(r, c);
    e.push_back({r, c, s, cd});
  };
  auto ddp = [&](int k, int b, int r, int c) -> const double* {
    return &ddp_[static_cast<size_t>(k)](r, ddp_offset_[static_cast<size_t>(b)] + c);
  };
  for (int k = 0; k <= T_; ++k) {
    const StageDerivatives& d = l[static_cast<size_t>(k)];
    const auto& cpl = coupled_[static_cast<size_t>(k)];
    for (int a = 0; a < N_; ++a) {
      const FreeBlock& p = blocks_[static_cast<size_t>(a)];
      for (int bb = a; bb < N_; ++bb) {
        if (bb != a && !cpl[static_cast<size_t>(a * N_ + bb)]) continue;
        const FreeBlock& q = blocks_[static_cast<size_t>(bb)];
        const bool same = a == bb;
        // luu: rows of q, columns of p (lower triangle; within the block i >= j).
        if (k < T_)
          for (int j = 0; j < p.m; ++j)
            for (int i = same ? j : 0; i < q.m; ++i) {
              Slot s{&d.luu(q.u + i, p.u + j)};
              if (same) s.p2 = ddp(k, a, p.n + i, p.n + j);
              put(u_index(k) + q.u + i, u_index(k) + p.u + j, s, same && i == j);
            }
        if (k == 0) continue;
        for (int j = 0; j < p.n; ++j)
          for (int i = same ? j : 0; i < q.n; ++i) {
            Slot s{&d.lxx(q.x + i, p.x + j)};
            if (same && k < T_) s.p2 = ddp(k, a, i, j);
            put(x_index(k) + q.x + i, x_index(k) + p.x + j, s);
          }
        if (k == T_) continue;
        // lux: controls of one, states of the other, both ways round for a pair.
        for (int j = 0; j < q.n; ++j)
          for (int i = 0; i < p.m; ++i) {
            Slot s{&d.lux(p.u + i, q.x + j)};
            if (same) s.p2 = ddp(k, a, p.n + i, j);
            put(u_index(k) + p.u + i, x_index(k) + q.x + j, s);
          }
        if (!same)
          for (int j = 0; j < p.n; ++j)
            for (int i = 0; i < q.m; ++i) put(u_index(k) + q.u + i, x_index(k) + p.x + j, Slot{&d.lux(q.u + i, p.x + j)});
      }
    }
  }
  // The dynamics rows: dx_{k+1} - A_k dx_k - B_k du_k = 0, block by block; -delta on their
  // diagonal (set in solve).
  for (int k = 0; k < T_; ++k)
    for (const FreeBlock& b : blocks_)
      for (int r = 0; r < b.n; ++r) {
        const int row = nu_index(k + 1) + b.x + r;
        put(x_index(k + 1) + b.x + r, row, Slot{nullptr, 1.0, nullptr, 1.0});
        put(row, row, Slot{});
        for (int q = 0; q < b.m; ++q)
          put(u_index(k) + b.u + q, row, Slot{&(*B_)[static_cast<size_t>(k)](b.x + r, b.u + q), -1.0});
        if (k > 0)
          for (int q = 0; q < b.n; ++q)
            put(x_index(k) + b.x + q, row, Slot{&(*A_)[static_cast<size_t>(k)](b.x + r, b.x + q), -1.0});
      }
  return e;
}

// Sorted column by column (a counting sort: O(nnz)), rows ascending within each column, into
// the CSC matrix K with its slots, diagonal and the controls' diagonal.
void SparseKkt::assemble(std::vector<Entry>& e) {
  {
    std::vector<int> start(static_cast<size_t>(n_) + 1, 0);
    for (const Entry& x : e) ++start[static_cast<size_t>(x.c) + 1];
    for (int j = 0; j < n_; ++j) start[static_cast<size_t>(j) + 1] += start[static_cast<size_t>(j)];
    std::vector<Entry> sorted(e.size());
    std::vector<int> next(start.begin(), start.end() - 1);
    for (const Entry& x : e) sorted[static_cast<size_t>(next[static_cast<size_t>(x.c)]++)] = x;
    for (int j = 0; j < n_; ++j)
      std::sort(sorted.begin() + start[static_cast<size_t>(j)], sorted.begin() + start[static_cast<size_t>(j) + 1],
                [](const Entry& x, const Entry& y) { return x.r < y.r; });
    e.swap(sorted);
  }
  Cholmod& m = *cm_;
  cholmod_free_sparse(&m.K, &m.c);
  m.K = cholmod_allocate_sparse(n_, n_, e.size(), /*sorted*/ 1, /*packed*/ 1, /*stype*/ 1, CHOLMOD_REAL, &m.c);
  if (!m.K) throw std::bad_alloc();
  auto* Kp = static_cast<int*>(m.K->p);
  auto* Ki = static_cast<int*>(m.K->i);
  slots_.resize(e.size());
  control_diagonal_.clear();
  diagonal_.assign(static_cast<size_t>(n_), -1);
  std::fill(Kp, Kp + n_ + 1, 0);
  for (size_t s = 0; s < e.size(); ++s) {
    Ki[s] = e[s].r;
    ++Kp[e[s].c + 1];
    slots_[s] = e[s].s;
    if (e[s].control_diagonal) control_diagonal_.push_back(static_cast<int>(s));
    if (e[s].r == e[s].c) diagonal_[static_cast<size_t>(e[s].r)] = static_cast<int>(s);
  }
  for (int j = 0; j < n_; ++j) Kp[j + 1] += Kp[j];
  for (int j = 0; j < n_; ++j)
    if (diagonal_[static_cast<size_t>(j)] < 0) throw std::logic_error("sparse KKT: an unknown without a diagonal entry");
  std::fill(static_cast<double*>(m.K->x), static_cast<double*>(m.K->x) + e.size(), 1.0);
}

void SparseKkt::build() {
  std::vector<Entry> e = entries();
  Cholmod& m = *cm_;
  m.free_all();
  // The fill-reducing ordering (CHOLMOD's choice of AMD or METIS, postordered), then the matrix
  // stored in that order and analysed as it stands: factorising a matrix in its own order
  // skips the two permuted transposes CHOLMOD makes of an upper-stored matrix at every
  // factorisation (~10 % of a crowd's solve, perf).
  assemble(e);
  cholmod_factor* ordered = cholmod_analyze(m.K, &m.c);
  if (!ordered) throw std::bad_alloc();
  switch (m.c.method[m.c.selected].ordering) {
    case CHOLMOD_AMD: stats_.ordering = "AMD"; break;
    case CHOLMOD_METIS: stats_.ordering = "METIS"; break;
    case CHOLMOD_NESDIS: stats_.ordering = "NESDIS"; break;
    case CHOLMOD_COLAMD: stats_.ordering = "COLAMD"; break;
    default: stats_.ordering = "natural"; break;
  }
  const auto* perm = static_cast<const int*>(ordered->Perm);
  pos_.resize(static_cast<size_t>(n_));
  for (int j = 0; j < n_; ++j) pos_[static_cast<size_t>(perm[j])] = j;
  cholmod_free_factor(&ordered, &m.c);
  for (Entry& x : e) {
    x.r = pos_[static_cast<size_t>(x.r)];
    x.c = pos_[static_cast<size_t>(x.c)];
    if (x.r > x.c) std::swap(x.r, x.c);
  }
  assemble(e);
  const int nmethods = m.c.nmethods, ordering = m.c.method[0].ordering, postorder = m.c.postorder;
  m.c.nmethods = 1;
  m.c.method[0].ordering = CHOLMOD_NATURAL;
  m.c.postorder = 0;
  m.L = cholmod_analyze(m.K, &m.c);
  m.c.nmethods = nmethods;
  m.c.method[0].ordering = ordering;
  m.c.postorder = postorder;
  if (!m.L) throw std::bad_alloc();
  primal_.assign(static_cast<size_t>(n_), 1);
  for (int k = 1; k <= T_; ++k)
    for (int r = 0; r < nx_; ++r) primal_[static_cast<size_t>(pos_[static_cast<size_t>(nu_index(k) + r)])] = 0;
  primal_count_ = static_cast<int>(std::count(primal_.begin(), primal_.end(), 1));
  for (cholmod_dense** d : {&m.b, &m.z, &m.r, &m.dz}) {
    *d = cholmod_zeros(n_, 1, CHOLMOD_REAL, &m.c);
    if (!*d) throw std::bad_alloc();
  }
  ++stats_.analyses;
  stats_.matrix_nonzeros = static_cast<double>(e.size());
  stats_.factor_nonzeros = m.c.lnz;
  stats_.factor_flops = m.c.fl;
  analysed_ = coupled_;
  dirty_ = false;
}

bool SparseKkt::solve(double reg, bool with_dynamics_curvature, Mat& du, Mat& dx, double& dV1) {
  Cholmod& m = *cm_;
  auto* Kx = static_cast<double*>(m.K->x);
  double largest = 0.0;
  for (size_t s = 0; s < slots_.size(); ++s) {
    const Slot& sl = slots_[s];
    double v = sl.constant;
    if (sl.p1) v += sl.s1 * *sl.p1;
    if (with_dynamics_curvature && sl.p2) v += *sl.p2;
    Kx[s] = v;
    largest = std::max(largest, std::abs(v));
  }
  if (!std::isfinite(largest)) return false;
  for (int s : control_diagonal_) Kx[s] += reg;
  // Quasi-definite shifts: a state no cost weighs has a zero diagonal, and an ordering that
  // eliminates it before its dynamics row would meet a zero pivot. Refinement removes them.
  delta_ = 1e-10 * std::max(1.0, largest);
  for (int j = 0; j < n_; ++j) Kx[diagonal_[static_cast<size_t>(j)]] += primal_[static_cast<size_t>(j)] ? delta_ : -delta_;
  cholmod_factorize(m.K, m.L, &m.c);
  ++stats_.factorizations;
  if (m.c.status != CHOLMOD_OK) {
    ++stats_.refused;
    return false;
  }
  // Inertia: one positive pivot per primal unknown, one negative per multiplier.
  const auto* Lx = static_cast<const double*>(m.L->x);
  const auto* Lp = static_cast<const int*>(m.L->p);
  int positive = 0;
  for (int j = 0; j < n_; ++j) {
    const double dj = Lx[Lp[j]];
    if (!std::isfinite(dj)) {
      ++stats_.refused;
      return false;
    }
    positive += dj > 0;
  }
  if (positive != primal_count_) {
    ++stats_.refused;  // not convex in the controls: the caller raises the regularisation
    return false;
  }

  // Right-hand side -g (zero in the dynamics rows).
  auto* b = static_cast<double*>(m.b->x);
  const std::vector<StageDerivatives>& l = *l_;
  std::fill(b, b + n_, 0.0);
  const int* pos = pos_.data();
  for (int k = 0; k < T_; ++k)
    for (int i = 0; i < nu_; ++i) b[pos[u_index(k) + i]] = -l[static_cast<size_t>(k)].lu(i);
  for (int k = 1; k <= T_; ++k)
    for (int i = 0; i < nx_; ++i) b[pos[x_index(k) + i]] = -l[static_cast<size_t>(k)].lx(i);
  double bmax = 0.0;
  for (int j = 0; j < n_; ++j) bmax = std::max(bmax, std::abs(b[j]));
  if (!cholmod_solve2(CHOLMOD_A, m.L, m.b, nullptr, &m.z, nullptr, &m.Y, &m.E, &m.c)) return false;
  // Iterative refinement against the unshifted matrix: r = b - (K - shifts) z.
  auto* z = static_cast<double*>(m.z->x);
  auto* r = static_cast<double*>(m.r->x);
  constexpr int kMaxRefinements = 4;
  double one[2] = {1, 0}, minus_one[2] = {-1, 0};
  double previous = INFINITY;
  for (int it = 0; it <= kMaxRefinements; ++it) {
    std::copy(b, b + n_, r);
    cholmod_sdmult(m.K, 0, minus_one, one, m.z, m.r, &m.c);
    double rmax = 0.0, zmax = 0.0;
    for (int j = 0; j < n_; ++j) {
      r[j] += (primal_[static_cast<size_t>(j)] ? delta_ : -delta_) * z[j];
      rmax = std::max(rmax, std::abs(r[j]));
      zmax = std::max(zmax, std::abs(z[j]));
    }
    if (!std::isfinite(rmax)) return false;
    // Done at round-off, or when a step no longer halves the residual (its floor).
    if (rmax <= 1e-14 * (bmax + largest * zmax) || rmax > 0.5 * previous || it == kMaxRefinements) break;
    previous = rmax;
    if (!cholmod_solve2(CHOLMOD_A, m.L, m.r, nullptr, &m.dz, nullptr, &m.Y, &m.E, &m.c)) return false;
    const auto* d = static_cast<const double*>(m.dz->x);
    for (int j = 0; j < n_; ++j) z[j] += d[j];
    ++stats_.refinements;
  }
  dV1 = 0.0;
  dx.col(0).setZero();
  for (int k = 0; k < T_; ++k) {
    for (int i = 0; i < nu_; ++i) du(i, k) = z[pos[u_index(k) + i]];
    for (int i = 0; i < nx_; ++i) dx(i, k + 1) = z[pos[x_index(k + 1) + i]];
  }
  for (int j = 0; j < n_; ++j)
    if (primal_[static_cast<size_t>(j)]) dV1 -= b[j] * z[j];
  return du.allFinite() && dx.allFinite() && std::isfinite(dV1);
}

}  // namespace gameplan::detail
