#include "sparse_kkt.hpp"

#include <cholmod.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>

namespace gameplan::detail {

// CHOLMOD's state: its common block, S (values rewritten in place) and H (S's pattern, the
// regularised cost Hessian alone, for the refinement's residuals), the symbolic and numeric
// factor, and dense vectors reused by every solve (cholmod_solve2 keeps X, Y and E).
struct SparseKkt::Cholmod {
  cholmod_common c;
  cholmod_sparse* K = nullptr;
  cholmod_sparse* H = nullptr;
  cholmod_factor* L = nullptr;
  cholmod_dense *b = nullptr, *z = nullptr, *r = nullptr, *dz = nullptr, *Y = nullptr, *E = nullptr;
  Cholmod() {
    cholmod_start(&c);
    c.print = 0;  // a solver never prints: failures come back as a status
    c.error_handler = nullptr;
    // Supernodal where CHOLMOD's flop count per factor entry says the dense updates pay
    // (its default switch), simplicial below; LL' in both, so that a matrix that is not
    // positive definite stops the factorisation at its first non-positive pivot.
    c.supernodal = CHOLMOD_AUTO;
    c.final_ll = 1;
    // Keep the numeric factor's layout between factorisations: packing it after each one made
    // the next one unpack (reallocate and copy) it again.
    c.final_pack = 0;
    c.final_monotonic = 0;
    // CHOLMOD's supernodal loops ask OpenMP for 4 threads (CHOLMOD_OMP_NUM_THREADS, fixed when
    // Debian built it), whatever the machine: on 2 cores their wake-ups and barriers were a
    // quarter of a crowd's solve (N = 128: 16.2 s, 12.6 s with OMP_THREAD_LIMIT=1). Dynamic
    // teams let OpenMP give them only the cores that are idle.
    omp_set_dynamic(1);
  }
  void free_all() {
    cholmod_free_factor(&L, &c);
    cholmod_free_sparse(&K, &c);
    cholmod_free_sparse(&H, &c);
    for (cholmod_dense** d : {&b, &z, &r, &dz, &Y, &E}) cholmod_free_dense(d, &c);
  }
  ~Cholmod() {
    free_all();
    cholmod_finish(&c);
  }
};

SparseKkt::SparseKkt(int horizon, std::vector<FreeBlock> blocks, int nx, int nu, Factorization factorization)
    : T_(horizon), nx_(nx), nu_(nu), N_(static_cast<int>(blocks.size())), stride_(nu + nx),
      n_(horizon * (nu + nx)), blocks_(std::move(blocks)), cm_(std::make_unique<Cholmod>()) {
  if (factorization != Factorization::Auto)
    cm_->c.supernodal = factorization == Factorization::Supernodal ? CHOLMOD_SUPERNODAL : CHOLMOD_SIMPLICIAL;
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
  int offset = 0, largest = 1, states = 1;
  for (int k = 0; k < T_; ++k)
    for (int b = 0; b < N_; ++b) {
      const int size = static_cast<int>(penalty_unknowns(k, b).size());
      penalty_blocks_.push_back({k, b, size, offset});
      offset += size * (size + 1) / 2;
      largest = std::max(largest, size);
      states = std::max(states, blocks_[static_cast<size_t>(b)].n);
    }
  penalty_at_.assign(static_cast<size_t>(offset), -1);
  M_ = Mat::Zero(states, largest);
  Gd_ = multipliers_ = defect_ = Vec::Zero(T_ * nx_);
  stats_.unknowns = n_;
}

std::vector<int> SparseKkt::penalty_unknowns(int k, int b) const {
  const FreeBlock& fb = blocks_[static_cast<size_t>(b)];
  std::vector<int> v;
  if (k > 0)
    for (int i = 0; i < fb.n; ++i) v.push_back(x_index(k) + fb.x + i);
  for (int i = 0; i < fb.m; ++i) v.push_back(u_index(k) + fb.u + i);
  for (int i = 0; i < fb.n; ++i) v.push_back(x_index(k + 1) + fb.x + i);
  return v;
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

void SparseKkt::entries(std::vector<Entry>& e) const {
  const std::vector<StageDerivatives>& l = *l_;
  e.clear();
  auto put = [&](int r, int c, Slot s, bool control_diagonal = false) {
    if (r > c) std::swap(r, c);
    e.push_back({r, c, s, control_diagonal, -1});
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
  // The dynamics' G'G, block by block (upper triangle, column by column).
  for (const PenaltyBlock& pb : penalty_blocks_) {
    const std::vector<int> v = penalty_unknowns(pb.k, pb.b);
    int id = pb.offset;
    for (int j = 0; j < pb.size; ++j)
      for (int i = 0; i <= j; ++i) {
        const int r = std::min(v[static_cast<size_t>(i)], v[static_cast<size_t>(j)]);
        const int c = std::max(v[static_cast<size_t>(i)], v[static_cast<size_t>(j)]);
        e.push_back({r, c, Slot{}, false, id++});
      }
  }
}

// Sorted column by column (a counting sort: O(nnz)), rows ascending within each column, into
// the CSC matrix S with one stored entry per place (a cost entry and a penalty entry at the same
// place add up), its slots, diagonal and the controls' diagonal.
void SparseKkt::assemble(std::vector<Entry>& e) {
  {
    std::vector<int>& start = column_start_;
    start.assign(static_cast<size_t>(n_) + 1, 0);
    for (const Entry& x : e) ++start[static_cast<size_t>(x.c) + 1];
    for (int j = 0; j < n_; ++j) start[static_cast<size_t>(j) + 1] += start[static_cast<size_t>(j)];
    std::vector<Entry>& sorted = sorted_;
    sorted.resize(e.size());
    std::vector<int>& next = column_next_;
    next.assign(start.begin(), start.end() - 1);
    for (const Entry& x : e) sorted[static_cast<size_t>(next[static_cast<size_t>(x.c)]++)] = x;
    for (int j = 0; j < n_; ++j)
      std::sort(sorted.begin() + start[static_cast<size_t>(j)], sorted.begin() + start[static_cast<size_t>(j) + 1],
                [](const Entry& x, const Entry& y) { return x.r < y.r; });
    e.swap(sorted);
  }
  size_t places = 0;
  for (size_t s = 0; s < e.size(); ++s) places += s == 0 || e[s].r != e[s - 1].r || e[s].c != e[s - 1].c;
  Cholmod& m = *cm_;
  cholmod_free_sparse(&m.K, &m.c);
  cholmod_free_sparse(&m.H, &m.c);
  m.K = cholmod_allocate_sparse(n_, n_, places, /*sorted*/ 1, /*packed*/ 1, /*stype*/ 1, CHOLMOD_REAL, &m.c);
  if (!m.K) throw std::bad_alloc();
  auto* Kp = static_cast<int*>(m.K->p);
  auto* Ki = static_cast<int*>(m.K->i);
  slots_.clear();
  control_diagonal_.clear();
  diagonal_.assign(static_cast<size_t>(n_), -1);
  std::fill(Kp, Kp + n_ + 1, 0);
  int at = -1;
  for (size_t s = 0; s < e.size(); ++s) {
    if (s == 0 || e[s].r != e[s - 1].r || e[s].c != e[s - 1].c) {
      ++at;
      Ki[at] = e[s].r;
      ++Kp[e[s].c + 1];
    }
    if (e[s].penalty < 0) {
      Slot sl = e[s].s;
      sl.at = at;
      slots_.push_back(sl);
    }
    if (e[s].penalty >= 0) penalty_at_[static_cast<size_t>(e[s].penalty)] = at;
    if (e[s].control_diagonal) control_diagonal_.push_back(at);
    if (e[s].r == e[s].c) diagonal_[static_cast<size_t>(e[s].r)] = at;
  }
  for (int j = 0; j < n_; ++j) Kp[j + 1] += Kp[j];
  for (int j = 0; j < n_; ++j)
    if (diagonal_[static_cast<size_t>(j)] < 0) throw std::logic_error("sparse KKT: an unknown without a diagonal entry");
  std::fill(static_cast<double*>(m.K->x), static_cast<double*>(m.K->x) + places, 1.0);
  m.H = cholmod_copy_sparse(m.K, &m.c);
  if (!m.H) throw std::bad_alloc();
}

void SparseKkt::build() {
  // The entries' buffers are kept from one analysis to the next: allocated anew, their pages
  // were most of a crowd's page faults (N = 128: 16 analyses of ~10^6 entries).
  std::vector<Entry>& e = entries_;
  entries(e);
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
  stats_.factorization = m.L->is_super ? "supernodal" : "simplicial";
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

void SparseKkt::add_penalties(double* Sx, double inv_delta) {
  for (const PenaltyBlock& pb : penalty_blocks_) {
    const FreeBlock& fb = blocks_[static_cast<size_t>(pb.b)];
    const Mat& A = (*A_)[static_cast<size_t>(pb.k)];
    const Mat& B = (*B_)[static_cast<size_t>(pb.k)];
    const int n = fb.n, m = fb.m, a = pb.k > 0 ? n : 0;
    auto M = M_.topLeftCorner(n, pb.size);
    if (a > 0) M.leftCols(n) = -A.block(fb.x, fb.x, n, n);
    M.middleCols(a, m) = -B.block(fb.x, fb.u, n, m);
    M.rightCols(n).setIdentity();
    int id = pb.offset;
    for (int j = 0; j < pb.size; ++j)
      for (int i = 0; i <= j; ++i) {
        double v = 0.0;
        for (int r = 0; r < n; ++r) v += M(r, i) * M(r, j);
        Sx[penalty_at_[static_cast<size_t>(id++)]] += inv_delta * v;
      }
  }
}

template <class Visit>
void SparseKkt::for_each_G_entry(Visit&& visit) const {
  for (int k = 0; k < T_; ++k) {
    const Mat& A = (*A_)[static_cast<size_t>(k)];
    const Mat& B = (*B_)[static_cast<size_t>(k)];
    for (const FreeBlock& b : blocks_)
      for (int r = 0; r < b.n; ++r) {
        const int row = k * nx_ + b.x + r;
        visit(row, x_index(k + 1) + b.x + r, 1.0);
        for (int q = 0; q < b.m; ++q) visit(row, u_index(k) + b.u + q, -B(b.x + r, b.u + q));
        if (k > 0)
          for (int q = 0; q < b.n; ++q) visit(row, x_index(k) + b.x + q, -A(b.x + r, b.x + q));
      }
  }
}

void SparseKkt::multiply_G(const double* z, Vec& Gz) const {
  const int* pos = pos_.data();
  Gz.setZero();
  for_each_G_entry([&](int row, int unknown, double c) { Gz(row) += c * z[pos[unknown]]; });
}

void SparseKkt::add_G_transpose(const Vec& w, double s, double* z) const {
  const int* pos = pos_.data();
  for_each_G_entry([&](int row, int unknown, double c) { z[pos[unknown]] += s * c * w(row); });
}

bool SparseKkt::solve(double reg, bool with_dynamics_curvature, Mat& du, Mat& dx, double& dV1) {
  Cholmod& m = *cm_;
  const size_t places = m.K->nzmax;
  auto* Hx = static_cast<double*>(m.H->x);
  auto* Kx = static_cast<double*>(m.K->x);
  std::fill(Hx, Hx + places, 0.0);
  for (const Slot& sl : slots_) {
    double v = *sl.p1;
    if (with_dynamics_curvature && sl.p2) v += *sl.p2;
    Hx[sl.at] += v;
  }
  double largest = 0.0;
  for (size_t s = 0; s < places; ++s) largest = std::max(largest, std::abs(Hx[s]));
  if (!std::isfinite(largest)) return false;
  // delta weighs the dynamics against the costs (1 / delta ~ 1e8 times their largest entry):
  // small enough that S's test is the KKT matrix's, large enough that S's Cholesky factor
  // stays accurate (its error grows with 1 / delta). epsilon keeps a state no cost weighs
  // off a zero pivot. Refinement takes both out.
  const double unit = std::max(1.0, largest);
  const double delta = 1e-8 * unit, epsilon = 1e-10 * unit;
  for (int s : control_diagonal_) Hx[s] += reg;
  std::copy(Hx, Hx + places, Kx);
  add_penalties(Kx, 1.0 / delta);
  for (int j = 0; j < n_; ++j) Kx[diagonal_[static_cast<size_t>(j)]] += epsilon;
  cholmod_factorize(m.K, m.L, &m.c);
  ++stats_.factorizations;
  if (m.c.status != CHOLMOD_OK || m.L->minor < static_cast<size_t>(n_)) {
    ++stats_.refused;  // not convex in the controls: the caller raises the regularisation
    return false;
  }

  // Right-hand side -g.
  auto* b = static_cast<double*>(m.b->x);
  const std::vector<StageDerivatives>& l = *l_;
  const int* pos = pos_.data();
  for (int k = 0; k < T_; ++k)
    for (int i = 0; i < nu_; ++i) b[pos[u_index(k) + i]] = -l[static_cast<size_t>(k)].lu(i);
  for (int k = 1; k <= T_; ++k)
    for (int i = 0; i < nx_; ++i) b[pos[x_index(k) + i]] = -l[static_cast<size_t>(k)].lx(i);
  double bmax = 0.0;
  for (int j = 0; j < n_; ++j) bmax = std::max(bmax, std::abs(b[j]));
  if (!std::isfinite(bmax)) return false;

  // Iterative refinement on the KKT system: with the residuals r1 = -g - H z - G' nu and
  // r2 = -G z, the regularised correction is S dz = r1 + G' r2 / delta, dnu = (G dz - r2) / delta.
  auto* z = static_cast<double*>(m.z->x);
  auto* r = static_cast<double*>(m.r->x);
  std::fill(z, z + n_, 0.0);
  std::copy(b, b + n_, r);
  multipliers_.setZero();
  defect_.setZero();
  constexpr int kMaxRefinements = 6;
  double one[2] = {1, 0}, minus_one[2] = {-1, 0};
  double previous = INFINITY;
  for (int it = 0;; ++it) {
    if (it > 0) add_G_transpose(defect_, 1.0 / delta, r);  // (r2 = 0 at the first solve)
    if (!cholmod_solve2(CHOLMOD_A, m.L, m.r, nullptr, &m.dz, nullptr, &m.Y, &m.E, &m.c)) return false;
    const auto* d = static_cast<const double*>(m.dz->x);
    for (int j = 0; j < n_; ++j) z[j] += d[j];
    multiply_G(d, Gd_);
    multipliers_ += (Gd_ - defect_) / delta;
    defect_ -= Gd_;  // r2 = -G z for the new z
    if (it > 0) ++stats_.refinements;
    // The residuals of the unregularised system.
    std::copy(b, b + n_, r);
    cholmod_sdmult(m.H, 0, minus_one, one, m.z, m.r, &m.c);
    add_G_transpose(multipliers_, -1.0, r);
    double rmax = defect_.size() > 0 ? defect_.cwiseAbs().maxCoeff() : 0.0, zmax = 0.0;
    for (int j = 0; j < n_; ++j) {
      rmax = std::max(rmax, std::abs(r[j]));
      zmax = std::max(zmax, std::abs(z[j]));
    }
    if (!std::isfinite(rmax)) return false;
    // Done at round-off, or when a step no longer halves the residual (its floor).
    if (rmax <= 1e-14 * (bmax + largest * zmax) || rmax > 0.5 * previous || it == kMaxRefinements) break;
    previous = rmax;
  }
  dV1 = 0.0;
  dx.col(0).setZero();
  for (int k = 0; k < T_; ++k) {
    for (int i = 0; i < nu_; ++i) du(i, k) = z[pos[u_index(k) + i]];
    for (int i = 0; i < nx_; ++i) dx(i, k + 1) = z[pos[x_index(k + 1) + i]];
  }
  for (int j = 0; j < n_; ++j) dV1 -= b[j] * z[j];
  return du.allFinite() && dx.allFinite() && std::isfinite(dV1);
}

}  // namespace gameplan::detail
