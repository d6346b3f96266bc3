#include "gameplan/solvers/ilqr.hpp"

#include <Eigen/Cholesky>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "../model/support.hpp"
#include "../ocp/stage_blocks.hpp"
#include "sparse_kkt.hpp"

namespace gameplan {

std::string to_string(LinearSolver s) {
  switch (s) {
    case LinearSolver::Auto: return "auto";
    case LinearSolver::Riccati: return "riccati";
    case LinearSolver::Sparse: return "sparse";
  }
  return "?";
}

void StepStats::add(const StepStats& o) {
  accepted += o.accepted;
  full += o.full;
  short_steps += o.short_steps;
  regularized += o.regularized;
  refused += o.refused;
  not_factored += o.not_factored;
  sum_log2_alpha += o.sum_log2_alpha;
  sum_log10_ratio += o.sum_log10_ratio;
  ratios += o.ratios;
}

double StepStats::mean_alpha() const {
  return accepted > 0 ? std::exp2(sum_log2_alpha / static_cast<double>(accepted)) : 1.0;
}

double StepStats::mean_ratio() const {
  return ratios > 0 ? std::pow(10.0, sum_log10_ratio / static_cast<double>(ratios)) : 1.0;
}

LinearSolver linear_solver_named(const std::string& name) {
  return name == "riccati" ? LinearSolver::Riccati : name == "sparse" ? LinearSolver::Sparse : LinearSolver::Auto;
}

double OcpCostObjective::value(int k, const CVecRef& x, const CVecRef& u) const {
  return factor_ * (k == ocp_.horizon() ? ocp_.terminal_cost(x) : ocp_.stage_cost(k, x, u));
}

OcpCostObjective::OcpCostObjective(const Ocp& ocp, HessianMode mode, double factor)
    : ocp_(ocp), mode_(mode), factor_(factor) {
  // The entries the costs write (the union of their supports) of the free blocks' states: a
  // best response's costs touch one agent's block and its partners' positions, and only the
  // free block's entries are read (the Riccati recursion's coordinates), so scaling only those
  // saves scaling all of it. Entries of fixed blocks are left unscaled.
  std::vector<bool> free(static_cast<size_t>(ocp.state_dim()), false);
  for (const FreeBlock& b : ocp.free_blocks())
    for (int i = b.x; i < b.x + b.n; ++i) free[static_cast<size_t>(i)] = true;
  std::vector<bool> xs(static_cast<size_t>(ocp.state_dim()), false), us(static_cast<size_t>(ocp.control_dim()), false);
  for (const auto& c : ocp.costs()) {
    const detail::TermSupport s = detail::support_or_all(*c, ocp.state_dim(), ocp.control_dim());
    for (int i : s.states)
      if (free[static_cast<size_t>(i)]) xs[static_cast<size_t>(i)] = true;
    for (int i : s.controls) us[static_cast<size_t>(i)] = true;
  }
  for (size_t i = 0; i < xs.size(); ++i)
    if (xs[i]) states_.push_back(static_cast<int>(i));
  for (size_t i = 0; i < us.size(); ++i)
    if (us[i]) controls_.push_back(static_cast<int>(i));
  dense_ = 2 * (states_.size() + controls_.size()) > xs.size() + us.size();
}

void OcpCostObjective::derivatives(int k, const CVecRef& x, const CVecRef& u,
                                   StageDerivatives& d) const {
  ocp_.cost_derivatives(k, x, u, mode_, d);
  if (factor_ == 1.0) return;
  d.value *= factor_;
  if (d.pairs_known) {  // only the agents' and the coupled pairs' blocks can be non-zero
    d.lx *= factor_;
    d.lu *= factor_;
    const double f = factor_;
    detail::for_each_stage_block(ocp_, d, [f](auto&& block) { block *= f; });
    return;
  }
  if (dense_) {
    d.lx *= factor_;
    d.lu *= factor_;
    d.lxx *= factor_;
    d.luu *= factor_;
    d.lux *= factor_;
    return;
  }
  for (int i : states_) {
    d.lx(i) *= factor_;
    for (int j : states_) d.lxx(i, j) *= factor_;
  }
  for (int i : controls_) {
    d.lu(i) *= factor_;
    for (int j : controls_) d.luu(i, j) *= factor_;
    for (int j : states_) d.lux(i, j) *= factor_;
  }
}

double cost_scale(const Ocp& ocp, const Trajectory& guess, Trajectory& scratch) {
  scratch.U = guess.U;
  ocp.rollout(scratch.U, scratch.X);
  const double at_guess = std::abs(ocp.total_cost(scratch));
  if (std::isfinite(at_guess) && at_guess > 0) return at_guess;
  scratch.U.setZero();
  ocp.rollout(scratch.U, scratch.X);
  const double at_zero = std::abs(ocp.total_cost(scratch));
  if (std::isfinite(at_zero) && at_zero > 0) return at_zero;
  return 1.0;
}

void IlqrOptions::validate() const {
  auto bad = [](const std::string& what) { throw std::invalid_argument("ilqr options: " + what); };
  if (max_iterations < 1) bad("max_iterations must be >= 1");
  if (!(gradient_tolerance > 0 && gradient_tolerance < 1)) bad("gradient_tolerance must be in (0, 1)");
  if (!(regularization_initial >= 0)) bad("regularization_initial must be >= 0");
  if (!(regularization_min > 0) || !(regularization_max > regularization_min))
    bad("need 0 < regularization_min < regularization_max");
  if (!(regularization_factor > 1)) bad("regularization_factor must be > 1");
  if (!(armijo > 0 && armijo < 0.5)) bad("armijo must be in (0, 0.5)");
  if (!(step_shrink > 0 && step_shrink < 1)) bad("step_shrink must be in (0, 1)");
  if (max_line_search < 1) bad("max_line_search must be >= 1");
  if (!(time_budget_ms >= 0)) bad("time_budget_ms must be >= 0");
  if (!(gradient_floor >= 0)) bad("gradient_floor must be >= 0");
  if (linear_rate_exit < 0) bad("linear_rate_exit must be >= 0");
  if (!(roundoff_acceptable >= 1)) bad("roundoff_acceptable must be >= 1");
}

IlqrSolver::IlqrSolver(const Ocp& ocp, IlqrOptions options)
    : ocp_(ocp), options_(options), nx_(ocp.state_dim()), nu_(ocp.control_dim()),
      T_(ocp.horizon()), own_objective_(ocp, options.hessian) {
  options_.validate();
  if (nu_ == 0) throw std::invalid_argument("ilqr: the problem has no decision variables");
  // The Riccati recursion runs over the free blocks' states only: a fixed block's states
  // follow given controls from a given start, so their deviations are zero (a best response
  // carries the other agents as fixed blocks and costs as much as a one-agent problem).
  int largest = 1;
  for (const auto& b : ocp.blocks())
    largest = std::max(largest, b.dynamics->state_dim() + b.dynamics->control_dim());
  blocks_ = ocp.free_blocks();
  for (const auto& b : blocks_) nf_ += b.n;
  all_free_ = nf_ == nx_;
  A_.assign(T_, Mat::Zero(nf_, nf_));
  B_.assign(T_, Mat::Zero(nf_, nu_));
  K_.assign(T_, Mat::Zero(nf_, nu_));  // transposed gains
  d_.assign(T_, Vec::Zero(nu_));
  l_.resize(T_ + 1);
  for (auto& l : l_) l.resize(nx_, nu_);
  Vx_ = Qx_ = lam_ = lam_next_ = dx_ = Vec::Zero(nf_);
  Qu_ = Vec::Zero(nu_);
  Vxx_ = Qxx_ = VxxA_ = Mat::Zero(nf_, nf_);
  Quu_ = Mat::Zero(nu_, nu_);
  Qxu_ = Mat::Zero(nf_, nu_);
  w_ = Vec::Zero(nu_);
  VxxB_ = Mat::Zero(nf_, nu_);
  X_new_ = Mat::Zero(nx_, T_ + 1);
  U_new_ = Mat::Zero(nu_, T_);
  grad_ = Mat::Zero(nu_, T_);
  Btl_ = Vec::Zero(nu_);
  scratch_.U = Mat::Zero(nu_, T_);
  scratch_.X = Mat::Zero(nx_, T_ + 1);
  H_ = Mat::Zero(largest, largest);
  many_controls_ = nu_ > kManyControls;
  if (many_controls_) gain_factors_.assign(T_, Mat::Zero(nu_, nu_));
  // auto considers the sparse step only beyond kAutoSparseControls: below it the Riccati was
  // faster on every crowd measured (N = 8..64 unicycles), and deciding costs a symbolic analysis.
  if (all_free_ && (options_.linear_solver == LinearSolver::Sparse ||
                    (options_.linear_solver == LinearSolver::Auto && nu_ > kAutoSparseControls))) {
    kkt_ = std::make_unique<detail::SparseKkt>(T_, blocks_, nx_, nu_);
    du_ = Mat::Zero(nu_, T_);
    dx_step_ = Mat::Zero(nx_, T_ + 1);
    costates_ = Mat::Zero(nx_, T_ + 1);
    int n = 1, m = 1;
    for (const auto& b : blocks_) n = std::max(n, b.n), m = std::max(m, b.m);
    feedback_.assign(T_, Mat::Zero(m, nx_));
    fb_V_ = fb_Qxx_ = fb_VA_ = Mat::Zero(n, n);
    fb_Quu_ = Mat::Zero(m, m);
    fb_Qux_ = Mat::Zero(m, n);
    fb_VB_ = Mat::Zero(n, m);
  }
}

IlqrSolver::~IlqrSolver() = default;

// One backward pass's multiply-adds, counted from its products (see backward_pass): the
// A' Vxx A and B' Vxx B block products (depth n per agent), the Cholesky factor of Quu, the
// solves with it and the rank update of Vxx.
double IlqrSolver::riccati_flops() const {
  const double nf = nf_, nu = nu_;
  const double depth = blocks_.empty() ? 0.0 : nf / static_cast<double>(blocks_.size());
  return 2.0 * T_ * (nf * nf * (nu + 4.0 * depth) + nf * nu * nu + nu * nu * nu / 3.0);
}

bool IlqrSolver::choose_sparse() {
  if (!kkt_) return false;
  kkt_->update_pattern(l_, A_, B_);
  if (options_.linear_solver == LinearSolver::Sparse) return true;
  // CHOLMOD's simplicial factorisations run at a fraction of the Riccati's rate per flop
  // (scalar column updates against register-blocked products): measured on random crowds, 0.3
  // GFlop/s at N = 16 (2 MFlop factors) and 0.9 at N = 32 (62 MFlop) against the Riccati's
  // 2.7-4; counted kSparseFlopCost times, with a solve and a refinement step (4 lnz each).
  constexpr double kSparseFlopCost = 10.0;
  const auto& st = kkt_->stats();
  return kSparseFlopCost * (st.factor_flops + 8.0 * st.factor_nonzeros) < riccati_flops();
}

bool IlqrSolver::sparse_step(double reg, double& dV1, double& dV2) {
  const bool curvature = options_.second_order_dynamics && current_ != nullptr;
  if (curvature) {
    const auto& dyn = ocp_.blocks();
    for (int k = 0; k < T_; ++k)
      for (size_t b = 0; b < blocks_.size(); ++b) {
        const FreeBlock& fb = blocks_[b];
        auto H = kkt_->dynamics_hessian(k, static_cast<int>(b));
        dyn[static_cast<size_t>(fb.block)].dynamics->second_order(
            current_->X.col(k).segment(fb.x, fb.n), current_->U.col(k).segment(fb.u, fb.m),
            costates_.col(k + 1).segment(fb.x, fb.n), H);
      }
  }
  if (!kkt_->solve(reg, curvature, du_, dx_step_, dV1)) return false;
  dV2 = -0.5 * dV1;
  if (!(dV1 <= 0.0)) return false;
  block_feedback(reg, curvature);
  return true;
}

void IlqrSolver::block_feedback(double reg, bool curvature) {
  for (size_t bi = 0; bi < blocks_.size(); ++bi) {
    const FreeBlock& b = blocks_[bi];
    auto V = fb_V_.topLeftCorner(b.n, b.n);
    auto Qxx = fb_Qxx_.topLeftCorner(b.n, b.n);
    auto Quu = fb_Quu_.topLeftCorner(b.m, b.m);
    auto Qux = fb_Qux_.topLeftCorner(b.m, b.n);
    auto VA = fb_VA_.topLeftCorner(b.n, b.n);
    auto VB = fb_VB_.topLeftCorner(b.n, b.m);
    V = l_[T_].lxx.block(b.x, b.x, b.n, b.n).selfadjointView<Eigen::Lower>();
    for (int k = T_ - 1; k >= 0; --k) {
      const auto A = A_[k].block(b.x, b.x, b.n, b.n);
      const auto B = B_[k].block(b.x, b.u, b.n, b.m);
      const StageDerivatives& l = l_[k];
      VA.noalias() = V * A;
      VB.noalias() = V * B;
      Qxx = l.lxx.block(b.x, b.x, b.n, b.n).selfadjointView<Eigen::Lower>();
      Qxx.noalias() += A.transpose() * VA;
      Quu = l.luu.block(b.u, b.u, b.m, b.m).selfadjointView<Eigen::Lower>();
      Quu.noalias() += B.transpose() * VB;
      Quu.diagonal().array() += reg;
      Qux = l.lux.block(b.u, b.x, b.m, b.n);
      Qux.noalias() += B.transpose() * VA;
      if (curvature) {  // the costate-weighted dynamics Hessian the step was computed with
        const auto H = kkt_->dynamics_hessian(k, static_cast<int>(bi));
        Qxx += H.topLeftCorner(b.n, b.n);
        Quu += H.bottomRightCorner(b.m, b.m);
        Qux += H.bottomLeftCorner(b.m, b.n);
      }
      auto K = feedback_[k].block(0, b.x, b.m, b.n);
      Eigen::LLT<Eigen::Ref<Mat>> llt(Quu);
      if (llt.info() != Eigen::Success) {
        K.setZero();
        V = Qxx;
        continue;
      }
      K = -Qux;
      llt.solveInPlace(K);
      V = Qxx;
      V.noalias() += Qux.transpose() * K;
      V.triangularView<Eigen::StrictlyUpper>() = V.transpose();  // symmetric, from its lower triangle
    }
  }
}

double IlqrSolver::evaluate(const StageObjective& obj, const Mat& X, const Mat& U) const {
  double J = 0.0;
  for (int k = 0; k < T_; ++k) J += obj.value(k, X.col(k), U.col(k));
  return J + obj.value(T_, X.col(T_), ocp_.no_control());
}

void IlqrSolver::linearize_all(const StageObjective& obj, const Trajectory& t) {
  const auto& dyn = ocp_.blocks();
  for (int k = 0; k < T_; ++k) {
    // Only the diagonal blocks are written: the rest were zeroed once in the constructor.
    for (const auto& b : blocks_)
      dyn[static_cast<size_t>(b.block)].dynamics->linearize(
          t.X.col(k).segment(b.x, b.n), t.U.col(k).segment(b.u, b.m),
          A_[k].block(b.xc, b.xc, b.n, b.n), B_[k].block(b.xc, b.u, b.n, b.m));
    obj.derivatives(k, t.X.col(k), t.U.col(k), l_[k]);
  }
  obj.derivatives(T_, t.X.col(T_), ocp_.no_control(), l_[T_]);
}

namespace {

// The longest run of accepted steps that keeps a regularisation level after the level below it
// failed (see solve).
constexpr int kMaxRegularizationHold = 16;

// Lower Cholesky factor of a symmetric matrix, in place (the upper triangle is left as it
// was); false when the matrix is not positive definite (or not finite). Written out: for the
// small blocks of a game (nu ~ 8) Eigen's blocked factorisation spends more time packing than
// computing.
bool cholesky_in_place(Mat& M) {
  const int n = static_cast<int>(M.rows());
  for (int j = 0; j < n; ++j) {
    double d = M(j, j);
    for (int p = 0; p < j; ++p) d -= M(j, p) * M(j, p);
    if (!(d > 0)) return false;
    const double l = std::sqrt(d);
    M(j, j) = l;
    for (int i = j + 1; i < n; ++i) {
      double v = M(i, j);
      for (int p = 0; p < j; ++p) v -= M(i, p) * M(j, p);
      M(i, j) = v / l;
    }
  }
  return true;
}

// Xt <- Xt L^{-T}: column p minus its multiples of the earlier columns, then scaled (axpys
// over contiguous columns). A vector w as one row (Xt = w') gives w <- L^{-1} w.
template <class M>
void solve_right_lower_transposed(const Mat& L, M&& Xt) {
  const int n = static_cast<int>(L.rows());
  const Eigen::Index rows = Xt.rows();
  for (int p = 0; p < n; ++p) {
    double* xp = Xt.data() + p * rows;
    for (int q = 0; q < p; ++q) {
      const double l = L(p, q);
      if (l == 0.0) continue;
      const double* xq = Xt.data() + q * rows;
      for (Eigen::Index i = 0; i < rows; ++i) xp[i] -= l * xq[i];
    }
    const double inv = 1.0 / L(p, p);
    for (Eigen::Index i = 0; i < rows; ++i) xp[i] *= inv;
  }
}

// Kt <- Kt L^{-1} (back substitution over columns). A vector as one row gives w <- L^{-T} w.
template <class M>
void solve_right_lower(const Mat& L, M&& Kt) {
  const int n = static_cast<int>(L.rows());
  const Eigen::Index rows = Kt.rows();
  for (int p = n - 1; p >= 0; --p) {
    double* kp = Kt.data() + p * rows;
    for (int q = p + 1; q < n; ++q) {
      const double l = L(q, p);
      if (l == 0.0) continue;
      const double* kq = Kt.data() + q * rows;
      for (Eigen::Index i = 0; i < rows; ++i) kp[i] -= l * kq[i];
    }
    const double inv = 1.0 / L(p, p);
    for (Eigen::Index i = 0; i < rows; ++i) kp[i] *= inv;
  }
}

// The Riccati recursion's block products, written as plain loops over contiguous columns:
// their depth is one agent's state size (~4), where Eigen's expression set-up for dynamic
// blocks costs more than the arithmetic (and GEMM's packing more still).

// out.col(oc + j) = V.middleCols(c0, n) * M.block(c0, mc + j, n, 1) for j < cols: the n column
// axpys fused into one pass over out (unrolled when n is known at compile time, N > 0).
template <int N>
void panel_times_block_n(const Mat& V, int c0, int n, const Mat& M, int mc, int cols, Mat& out, int oc) {
  const int depth = N > 0 ? N : n;
  const Eigen::Index rows = V.rows();
  const double* v = V.data() + c0 * rows;
  for (int j = 0; j < cols; ++j) {
    double* o = out.data() + (oc + j) * rows;
    const double* m = M.data() + (mc + j) * M.rows() + c0;
    for (Eigen::Index i = 0; i < rows; ++i) {
      double s = 0.0;
      for (int p = 0; p < depth; ++p) s += m[p] * v[p * rows + i];
      o[i] = s;
    }
  }
}

void panel_times_block(const Mat& V, int c0, int n, const Mat& M, int mc, int cols, Mat& out, int oc) {
  switch (n) {
    case 2: return panel_times_block_n<2>(V, c0, n, M, mc, cols, out, oc);
    case 3: return panel_times_block_n<3>(V, c0, n, M, mc, cols, out, oc);
    case 4: return panel_times_block_n<4>(V, c0, n, M, mc, cols, out, oc);
    case 5: return panel_times_block_n<5>(V, c0, n, M, mc, cols, out, oc);
    case 6: return panel_times_block_n<6>(V, c0, n, M, mc, cols, out, oc);
    default: return panel_times_block_n<0>(V, c0, n, M, mc, cols, out, oc);
  }
}

// out.block(orow, 0, cols, pcols) += M.block(r0, mc, n, cols)' * P.block(r0, 0, n, pcols).
// pcols < P.cols() computes only the columns left of a symmetric result's diagonal block (its
// lower triangle). With the block's size known at compile time (N x C > 0) the block is held
// transposed in registers and each column of the result is C-wide multiply-adds (one vector
// for an agent's 4 states); otherwise dot products of depth n.
template <int N, int C, class PM, class OM>
void block_transpose_times_rows_nc(const Mat& M, int r0, int mc, int n, int cols, const PM& P,
                                   Eigen::Index pcols, OM& out, int orow) {
  const Eigen::Index pr = P.rows(), outr = out.rows();
  if constexpr (N > 0 && C > 0) {
    double mt[N][C];
    for (int p = 0; p < N; ++p)
      for (int i = 0; i < C; ++i) mt[p][i] = M(r0 + p, mc + i);
    for (Eigen::Index c = 0; c < pcols; ++c) {
      const double* pc = P.data() + c * pr + r0;
      double* oc = out.data() + c * outr + orow;
      double acc[C] = {};
      for (int p = 0; p < N; ++p) {
        const double v = pc[p];
        for (int i = 0; i < C; ++i) acc[i] += mt[p][i] * v;
      }
      for (int i = 0; i < C; ++i) oc[i] += acc[i];
    }
  } else {
    for (Eigen::Index c = 0; c < pcols; ++c) {
      const double* pc = P.data() + c * pr + r0;
      double* oc = out.data() + c * outr + orow;
      for (int i = 0; i < cols; ++i) {
        const double* mi = M.data() + (mc + i) * M.rows() + r0;
        double s = 0.0;
        for (int p = 0; p < n; ++p) s += mi[p] * pc[p];
        oc[i] += s;
      }
    }
  }
}

// Fixed sizes for the blocks gameplan's models have (4..6 states: unicycles, cars, 6-DOF
// integrators; 1..3 controls, or the square A block); others take the depth-n loops.
template <int N, class PM, class OM>
void block_transpose_times_rows_n(const Mat& M, int r0, int mc, int n, int cols, const PM& P,
                                  Eigen::Index pcols, OM& out, int orow) {
  switch (cols) {
    case 1: return block_transpose_times_rows_nc<N, 1>(M, r0, mc, n, cols, P, pcols, out, orow);
    case 2: return block_transpose_times_rows_nc<N, 2>(M, r0, mc, n, cols, P, pcols, out, orow);
    case 3: return block_transpose_times_rows_nc<N, 3>(M, r0, mc, n, cols, P, pcols, out, orow);
    case N: return block_transpose_times_rows_nc<N, N>(M, r0, mc, n, cols, P, pcols, out, orow);
    default: return block_transpose_times_rows_nc<0, 0>(M, r0, mc, n, cols, P, pcols, out, orow);
  }
}

template <class PM, class OM>
void block_transpose_times_rows(const Mat& M, int r0, int mc, int n, int cols, const PM& P, OM& out,
                                int orow, Eigen::Index pcols = -1) {
  if (pcols < 0) pcols = P.cols();
  switch (n) {
    case 4: return block_transpose_times_rows_n<4>(M, r0, mc, n, cols, P, pcols, out, orow);
    case 5: return block_transpose_times_rows_n<5>(M, r0, mc, n, cols, P, pcols, out, orow);
    case 6: return block_transpose_times_rows_n<6>(M, r0, mc, n, cols, P, pcols, out, orow);
    default: return block_transpose_times_rows_nc<0, 0>(M, r0, mc, n, cols, P, pcols, out, orow);
  }
}

// Lower triangle of out = Q - W W' (W is n x m, column-major: axpys down each column).
void lower_minus_gram(const Mat& Q, const Mat& W, Mat& out) {
  const Eigen::Index n = Q.rows(), m = W.cols();
  for (Eigen::Index c = 0; c < n; ++c) {
    double* o = out.data() + c * n;
    const double* q = Q.data() + c * n;
    for (Eigen::Index r = c; r < n; ++r) o[r] = q[r];
    for (Eigen::Index p = 0; p < m; ++p) {
      const double* w = W.data() + p * n;
      const double wc = w[c];
      if (wc == 0.0) continue;
      for (Eigen::Index r = c; r < n; ++r) o[r] -= wc * w[r];
    }
  }
}

// The upper triangle from the lower, in square tiles: copying column by column writes a row,
// one cache line per element, which at N = 32 agents (nf = 128) was half of the backward pass's
// own time. A tile's source and destination both stay in the L1 cache.
void mirror_lower_to_upper(Mat& V) {
  constexpr Eigen::Index kTile = 16;
  const Eigen::Index n = V.rows();
  for (Eigen::Index cb = 0; cb < n; cb += kTile) {
    const Eigen::Index ce = std::min(cb + kTile, n);
    for (Eigen::Index rb = cb; rb < n; rb += kTile) {
      const Eigen::Index re = std::min(rb + kTile, n);
      for (Eigen::Index c = cb; c < ce; ++c)
        for (Eigen::Index r = std::max(rb, c + 1); r < re; ++r) V(c, r) = V(r, c);
    }
  }
}

}  // namespace

// lambda_T = l_x(T), lambda_k = l_x(k) + A_k' lambda_{k+1}, dJ/du_k = l_u(k) + B_k' lambda_{k+1}.
// Stationarity is measured against the size of the two terms that cancel at a minimum, so it
// does not depend on the units of the cost.
double IlqrSolver::adjoint_gradient(double& scale, bool at_start) {
  gather_free(l_[T_].lx, lam_next_);
  double gmax = 0.0;
  scale = 0.0;
  for (int k = T_ - 1; k >= 0; --k) {
    // The sparse step's dynamics curvature is weighted by these (lambda_{k+1}, the dynamics'
    // multipliers); the Riccati weighs it by its own value gradient.
    if (store_costates_) costates_.col(k + 1) = lam_next_;
    // B and A are block diagonal: one block product per agent, not a dense (nf x nu) GEMV.
    Btl_.setZero();
    for (const auto& b : blocks_) block_transpose_times_rows(B_[k], b.xc, b.u, b.n, b.m, lam_next_, Btl_, b.u);
    grad_.col(k) = l_[k].lu + Btl_;
    gmax = std::max(gmax, grad_.col(k).cwiseAbs().maxCoeff());
    scale = std::max({scale, l_[k].lu.cwiseAbs().maxCoeff(), Btl_.cwiseAbs().maxCoeff()});
    gather_free(l_[k].lx, lam_);
    for (const auto& b : blocks_) block_transpose_times_rows(A_[k], b.xc, b.xc, b.n, b.n, lam_next_, lam_, b.xc);
    lam_next_.swap(lam_);
  }
  if (!grad_.allFinite() || !std::isfinite(scale)) return std::numeric_limits<double>::quiet_NaN();
  // At an optimum where every term vanishes (an agent at rest at its goal: cost ~1e-30) the
  // gradient and the terms it is measured against are both round-off, their ratio ~1 for
  // ever; measured against at least their round-off at the solve's start (1e-13 of them)
  // instead, such a solve converges (11 iterations; it stalled after 165). 1e-9 of them was
  // too loose: unstable LQ games start with huge costate terms and then ended 1e-6 from their
  // Riccati solution.
  if (at_start) scale_floor_ = kStartScaleFloor * scale;
  if (gmax == 0.0) return 0.0;
  return gmax / std::max({scale, options_.gradient_floor, scale_floor_});
}

void IlqrSolver::gather_free(const Vec& full, Vec& compact) const {
  if (all_free_) {
    compact = full;
    return;
  }
  for (const auto& b : blocks_) compact.segment(b.xc, b.n) = full.segment(b.x, b.n);
}

void IlqrSolver::gather_free(const Mat& full, Mat& compact) const {
  if (all_free_) {
    compact = full;
    return;
  }
  for (const auto& r : blocks_)
    for (const auto& c : blocks_)
      compact.block(r.xc, c.xc, r.n, c.n) = full.block(r.x, c.x, r.n, c.n);
}

void IlqrSolver::gather_free_transposed(const Mat& lux, Mat& compact_xu) const {
  if (all_free_) {
    compact_xu = lux.transpose();
    return;
  }
  for (const auto& c : blocks_) compact_xu.middleRows(c.xc, c.n) = lux.middleCols(c.x, c.n).transpose();
}

// The Riccati recursion in square-root form: with L L' = Quu + reg I and W = L^{-1} [Qux Qu],
// K = -L^{-T} W_x, d = -L^{-T} w_u, Vxx = Qxx - W_x'W_x and Vx = Qx - W_x'w_u (the value update
// with the regularised Quu, which damps V as well as the step). Stored transposed (nf x nu),
// so that every solve and product runs over contiguous columns.
bool IlqrSolver::backward_pass(double reg, double& dV1, double& dV2, double min_relative_pivot) {
  gather_free(l_[T_].lx, Vx_);
  gather_free(l_[T_].lxx, Vxx_);
  dV1 = dV2 = 0.0;
  const auto& dyn = ocp_.blocks();
  for (int k = T_ - 1; k >= 0; --k) {
    const Mat& A = A_[k];
    const Mat& B = B_[k];
    const StageDerivatives& l = l_[k];
    // A and B are block diagonal (separable dynamics, one block per agent): multiply block by
    // block, which is N times cheaper than the dense products for N agents.
    gather_free(l.lx, Qx_);
    gather_free(l.lxx, Qxx_);
    gather_free_transposed(l.lux, Qxu_);
    Qu_ = l.lu;
    Quu_ = l.luu;
    for (const auto& b : blocks_) {
      // Qx += A' Vx, Qu += B' Vx (one block each).
      block_transpose_times_rows(A, b.xc, b.xc, b.n, b.n, Vx_, Qx_, b.xc);
      block_transpose_times_rows(B, b.xc, b.u, b.n, b.m, Vx_, Qu_, b.u);
      // VxxA = Vxx blockdiag(A), VxxB = Vxx blockdiag(B): column axpys of Vxx's columns.
      panel_times_block(Vxx_, b.xc, b.n, A, b.xc, b.n, VxxA_, b.xc);
      panel_times_block(Vxx_, b.xc, b.n, B, b.u, b.m, VxxB_, b.u);
    }
    // Qxx += A' VxxA, Qxu += A' VxxB, Quu += B' VxxB, block row by block row; of the symmetric
    // Qxx and Quu only the lower triangle (the columns up to the block's diagonal) is read.
    for (const auto& b : blocks_) {
      block_transpose_times_rows(A, b.xc, b.xc, b.n, b.n, VxxA_, Qxx_, b.xc, b.xc + b.n);
      block_transpose_times_rows(A, b.xc, b.xc, b.n, b.n, VxxB_, Qxu_, b.xc);
      block_transpose_times_rows(B, b.xc, b.u, b.n, b.m, VxxB_, Quu_, b.u, b.u + b.m);
    }
    if (options_.second_order_dynamics && current_ != nullptr) {
      // DDP: the costate contraction of the dynamics' second derivatives, per block.
      for (const auto& b : blocks_) {
        auto H = H_.topLeftCorner(b.n + b.m, b.n + b.m);
        dyn[static_cast<size_t>(b.block)].dynamics->second_order(
            current_->X.col(k).segment(b.x, b.n), current_->U.col(k).segment(b.u, b.m),
            Vx_.segment(b.xc, b.n), H);
        Qxx_.block(b.xc, b.xc, b.n, b.n) += H.topLeftCorner(b.n, b.n);
        Quu_.block(b.u, b.u, b.m, b.m) += H.bottomRightCorner(b.m, b.m);
        Qxu_.block(b.xc, b.u, b.n, b.m) += H.topRightCorner(b.n, b.m);
      }
    }
    Quu_.diagonal().array() += reg;
    const double largest_diagonal = min_relative_pivot > 0 ? Quu_.diagonal().maxCoeff() : 0.0;
    // Many agents: Eigen's blocked factorisation and triangular solves, whose GEMM kernels
    // beat the column loops once the panels are large (circle swap N = 32: nf = 128, nu = 64).
    // A non-finite factor is caught by the finiteness test of the gains below.
    if (many_controls_) {
      const Eigen::LLT<Eigen::Ref<Mat>> llt(Quu_);  // in place: the lower triangle becomes L
      if (llt.info() != Eigen::Success) return false;
    } else if (!cholesky_in_place(Quu_)) {
      return false;
    }
    if (min_relative_pivot > 0 &&
        !(Quu_.diagonal().array().square().minCoeff() > min_relative_pivot * largest_diagonal))
      return false;
    // Wt = Qxu L^{-T} (= W_x'), w = L^{-1} Qu.
    if (many_controls_) Quu_.triangularView<Eigen::Lower>().transpose().solveInPlace<Eigen::OnTheRight>(Qxu_);
    else solve_right_lower_transposed(Quu_, Qxu_);
    w_ = Qu_;
    solve_right_lower_transposed(Quu_, Eigen::Map<Mat>(w_.data(), 1, nu_));
    Mat& Kt = K_[k];
    if (many_controls_) {
      // K = -L^{-T} Wt': kept as Wt and L, applied in the forward pass (see many_controls_).
      Kt = Qxu_;
      gain_factors_[k] = Quu_;
    } else {
      Kt = -Qxu_;
      solve_right_lower(Quu_, Kt);
    }
    d_[k] = -w_;
    solve_right_lower(Quu_, Eigen::Map<Mat>(d_[k].data(), 1, nu_));
    if (!Kt.allFinite() || !d_[k].allFinite()) return false;
    // d'Qu = -|w|^2 and d'Quu d = |w|^2.
    const double ww = w_.squaredNorm();
    dV1 -= ww;
    dV2 += 0.5 * ww;
    Vx_ = Qx_;
    Vx_.noalias() -= Qxu_ * w_;
    // Vxx = Qxx - Wt Wt', lower triangle only (Qxx's upper one carries the round-off
    // asymmetry of A'(Vxx A) and is not read), then mirrored: V stays exactly symmetric.
    if (!many_controls_) {
      lower_minus_gram(Qxx_, Qxu_, Vxx_);
    } else {
      Vxx_.triangularView<Eigen::Lower>() = Qxx_;
      Vxx_.selfadjointView<Eigen::Lower>().rankUpdate(Qxu_, -1.0);
    }
    mirror_lower_to_upper(Vxx_);
  }
  return true;
}

void IlqrSolver::forward_pass(double alpha, const Trajectory& t) {
  X_new_.col(0) = ocp_.initial_state();
  for (int k = 0; k < T_; ++k) {
    if (sparse_) {
      // u + alpha du, corrected by each agent's own gains for where the rollout leaves
      // x + alpha dx (with linear dynamics it does not: the Riccati's trial points).
      U_new_.col(k) = t.U.col(k) + alpha * du_.col(k);
      dx_ = X_new_.col(k) - t.X.col(k) - alpha * dx_step_.col(k);
      for (const auto& b : blocks_)
        U_new_.col(k).segment(b.u, b.m).noalias() += feedback_[k].block(0, b.x, b.m, b.n) * dx_.segment(b.x, b.n);
      ocp_.step(k, X_new_.col(k), U_new_.col(k), X_new_.col(k + 1));
      continue;
    }
    if (all_free_) {
      dx_ = X_new_.col(k) - t.X.col(k);
    } else {
      for (const auto& b : blocks_)
        dx_.segment(b.xc, b.n) = X_new_.col(k).segment(b.x, b.n) - t.X.col(k).segment(b.x, b.n);
    }
    U_new_.col(k) = t.U.col(k) + alpha * d_[k];
    if (many_controls_) {
      // K dx = -L^{-T} (Wt' dx)
      w_.noalias() = K_[k].transpose() * dx_;
      gain_factors_[k].triangularView<Eigen::Lower>().transpose().solveInPlace(w_);
      U_new_.col(k) -= w_;
    } else {
      U_new_.col(k).noalias() += K_[k].transpose() * dx_;
    }
    // A fixed block's states do not depend on the controls: X_new_ keeps the replayed ones
    // it got from the solve's first rollout (a best response's 31 partners at N = 32 were
    // ~10 % of its time, compared and copied at every step of every trial).
    if (all_free_) ocp_.step(k, X_new_.col(k), U_new_.col(k), X_new_.col(k + 1));
    else ocp_.step_free(k, X_new_.col(k), U_new_.col(k), X_new_.col(k + 1));
  }
}

double IlqrSolver::stationarity(const StageObjective& objective, const Trajectory& traj) {
  scale_floor_ = 0.0;
  linearize_all(objective, traj);
  double scale = 0.0;
  return adjoint_gradient(scale);
}

bool IlqrSolver::positive_definite(const StageObjective& objective, const Trajectory& traj,
                                   double min_relative_pivot) {
  linearize_all(objective, traj);
  double dV1 = 0, dV2 = 0;
  current_ = &traj;
  const bool pd = backward_pass(0.0, dV1, dV2, min_relative_pivot);
  current_ = nullptr;
  return pd;
}

IlqrResult IlqrSolver::solve(Trajectory& traj) {
  const double scale = cost_scale(ocp_, traj, scratch_);
  own_objective_.set_mode(options_.hessian);
  own_objective_.set_factor(1.0 / scale);
  IlqrResult r = solve(own_objective_, traj);
  r.cost *= scale;
  return r;
}

IlqrResult IlqrSolver::solve(const StageObjective& objective, Trajectory& traj) {
  const auto t0 = std::chrono::steady_clock::now();
  IlqrResult res;
  if (traj.U.rows() != nu_ || traj.U.cols() != T_)
    throw std::invalid_argument("ilqr: initial controls must be " + std::to_string(nu_) + " x " +
                                std::to_string(T_));
  ocp_.rollout(traj.U, traj.X);
  if (!all_free_) X_new_ = traj.X;  // the fixed blocks' rows, which forward_pass leaves alone
  sparse_ = false;
  store_costates_ = false;
  double J = evaluate(objective, traj.X, traj.U);
  double reg = options_.regularization_initial;
  auto finish = [&](SolveStatus s) {
    res.status = s;
    if (sparse_) {
      const auto& st = kkt_->stats();
      res.linear_solve.used = LinearSolver::Sparse;
      res.linear_solve.matrix_nonzeros = st.matrix_nonzeros;
      res.linear_solve.factor_nonzeros = st.factor_nonzeros;
      res.linear_solve.factor_flops = st.factor_flops;
      res.linear_solve.analyses = st.analyses;
      res.linear_solve.factorizations = st.factorizations;
      res.linear_solve.refused = st.refused;
      res.linear_solve.ordering = st.ordering;
      res.linear_solve.factorization = st.factorization;
    }
    res.cost = J;
    res.regularization = reg;
    res.solve_time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return res;
  };
  if (!std::isfinite(J) || !traj.X.allFinite()) return finish(SolveStatus::NonFinite);
  res.linear_solve.riccati_flops = riccati_flops();
  if (kkt_) kkt_->reset_pattern();

  // A decrease too small to see in J (below its round-off) cannot be checked by the line
  // search; such a step is taken only while it keeps shrinking the gradient.
  const double roundoff = 64.0 * std::numeric_limits<double>::epsilon();
  bool need_linearization = true, roundoff_step = false, full_step = false;
  double J_before_step = J;
  double last_gradient = INFINITY;
  int slow_steps = 0;
  bool decreased = false;         // reg was just decreased from working_reg
  double working_reg = 0.0;
  int hold = 0, hold_length = 0;  // accepted steps to keep reg at its level
  for (int it = 0; it < options_.max_iterations; ++it) {
    res.iterations = it + 1;
    if (options_.time_budget_ms > 0 && it > 0 &&
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() >
            options_.time_budget_ms) {
      res.iterations = it;
      return finish(SolveStatus::TimeLimit);
    }
    if (need_linearization) {
      linearize_all(objective, traj);
      if (it == 0) {
        sparse_ = choose_sparse();
        store_costates_ = sparse_ && options_.second_order_dynamics;
      } else if (sparse_) {
        kkt_->update_pattern(l_, A_, B_);
      }
      res.gradient_norm = adjoint_gradient(res.gradient_scale, it == 0);
      if (!std::isfinite(res.gradient_norm)) return finish(SolveStatus::NonFinite);
      if (res.gradient_norm <= options_.gradient_tolerance) {
        res.iterations = it;
        return finish(SolveStatus::Converged);
      }
      if (roundoff_step && !(res.gradient_norm < 0.5 * last_gradient)) {
        // Steps whose decrease J cannot resolve stopped shrinking the gradient: no further
        // progress is measurable. The answer is the iterate with the smaller gradient (X_new_
        // and U_new_ still hold the one before the step), converged when it is within the
        // acceptable level (IlqrOptions::roundoff_acceptable).
        if (res.gradient_norm > last_gradient) {
          traj.X.swap(X_new_);
          traj.U.swap(U_new_);
          J = J_before_step;
          linearize_all(objective, traj);
          res.gradient_norm = adjoint_gradient(res.gradient_scale);
        }
        res.iterations = it;
        res.roundoff_limited = true;
        return finish(res.gradient_norm <= options_.roundoff_acceptable * options_.gradient_tolerance
                          ? SolveStatus::Converged
                          : SolveStatus::Stalled);
      }
      slow_steps = full_step && res.gradient_norm > 0.5 * last_gradient ? slow_steps + 1 : 0;
      if (options_.linear_rate_exit > 0 && slow_steps >= options_.linear_rate_exit) {
        res.iterations = it;
        res.linear_rate = true;
        return finish(SolveStatus::Stalled);
      }
      last_gradient = res.gradient_norm;
      need_linearization = false;
    }
    double dV1 = 0, dV2 = 0;
    current_ = &traj;
    const bool factored = sparse_ ? sparse_step(reg, dV1, dV2) : backward_pass(reg, dV1, dV2);
    current_ = nullptr;
    if (!factored) {
      ++res.steps.not_factored;
      if (decreased) {
        // The level below the last one that worked does not factor: the iterates nearby are
        // alike, so back to that level and hold it for longer each time this repeats, instead
        // of paying a failed factorisation every other iteration (crowd of 128: 146 of 356).
        hold_length = std::min(hold_length == 0 ? 1 : 2 * hold_length, kMaxRegularizationHold);
        hold = hold_length;
        reg = working_reg;
        decreased = false;
      } else {
        reg = std::max(reg * options_.regularization_factor, options_.regularization_min);
        if (reg > options_.regularization_max) return finish(SolveStatus::RegularizationLimit);
      }
      continue;
    }
    if (decreased) hold_length = 0;  // the lower level factored
    decreased = false;
    bool accepted = false;
    double alpha = 1.0;
    roundoff_step = false;
    for (int ls = 0; ls < options_.max_line_search; ++ls, alpha *= options_.step_shrink) {
      forward_pass(alpha, traj);
      const double J_new = evaluate(objective, X_new_, U_new_);
      if (!std::isfinite(J_new)) continue;
      const double expected = -(alpha * dV1 + alpha * alpha * dV2);
      const double noise = roundoff * std::abs(J);
      const bool decrease = J_new < J && (J - J_new) >= options_.armijo * std::max(expected, 0.0);
      const bool invisible = ls == 0 && expected >= 0 && expected <= noise && J_new <= J + noise;
      if (decrease || invisible) {
        StepStats& st = res.steps;
        ++st.accepted;
        st.full += alpha == 1.0;
        st.short_steps += alpha < 0.1;
        st.regularized += reg > 0.0;
        st.sum_log2_alpha += std::log2(alpha);
        if (expected > 0 && J - J_new > 0) {
          st.sum_log10_ratio += std::log10((J - J_new) / expected);
          ++st.ratios;
        }
        J_before_step = J;
        traj.X.swap(X_new_);
        traj.U.swap(U_new_);
        J = J_new;
        accepted = true;
        roundoff_step = !decrease;
        break;
      }
    }
    full_step = accepted && alpha == 1.0 && reg == 0.0;
    if (accepted) {
      need_linearization = true;
      // Levenberg-Marquardt style: a full step trusts the model more, a heavily cut one less.
      if (alpha >= 0.5) {
        if (hold > 0) {
          --hold;
        } else if (reg > 0.0) {
          working_reg = reg;
          reg /= options_.regularization_factor;
          if (reg < options_.regularization_min) reg = 0.0;
          decreased = true;
        }
      } else if (alpha < 0.1) {
        reg = std::max(reg * std::sqrt(options_.regularization_factor), options_.regularization_min);
      }
    } else {
      ++res.steps.refused;
      reg = std::max(reg * options_.regularization_factor, options_.regularization_min);
      if (reg > options_.regularization_max) return finish(SolveStatus::Stalled);
    }
  }
  linearize_all(objective, traj);
  res.gradient_norm = adjoint_gradient(res.gradient_scale);
  if (!std::isfinite(res.gradient_norm)) return finish(SolveStatus::NonFinite);
  return finish(res.gradient_norm <= options_.gradient_tolerance ? SolveStatus::Converged
                                                                   : SolveStatus::MaxIterations);
}

}  // namespace gameplan
