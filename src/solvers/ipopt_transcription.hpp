#pragma once
// The direct transcription of an Ocp for IPOPT (internal to the library; its own header so that
// the derivative tests can evaluate it against finite differences).
#include <IpTNLP.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <utility>
#include <vector>

#include "gameplan/ocp/ocp.hpp"
#include "../model/support.hpp"

namespace gameplan::detail {

using Ipopt::Index;
using Ipopt::Number;

// The direct transcription. Variables, stage by stage: z = (u_0, x_1, u_1, x_2, ..., u_{T-1},
// x_T); x_0 is the problem's initial state, not a variable. Constraints: the dynamics
// x_{k+1} - f(x_k, u_k) = 0 (nx rows per stage), then every constraint term at every step where
// it is active (inequalities c <= 0, equalities c = 0).
// A soft term (Ocp::set_soft, price p) is the exact penalty p max(0, c) (p |c| for an equality)
// written smoothly with slack variables s >= 0 after the trajectory's: c - s <= 0 with p s in the
// objective (an equality: c - s+ + s- = 0, p (s+ + s-)). Which terms are soft is fixed when the
// transcription is built; their prices are read at every evaluation.
class Transcription final : public Ipopt::TNLP {
 public:
  explicit Transcription(const Ocp& ocp) : ocp_(ocp) {
    nx_ = ocp.state_dim();
    nu_ = ocp.control_dim();
    T_ = ocp.horizon();
    stride_ = nx_ + nu_;
    trajectory_variables_ = T_ * stride_;
    traj_.X = Mat::Zero(nx_, T_ + 1);
    traj_.U = Mat::Zero(nu_, T_);
    A_ = Mat::Zero(nx_, nx_);
    B_ = Mat::Zero(nx_, nu_);
    deriv_.resize(nx_, nu_);
    next_ = Vec::Zero(nx_);
    build_rows();
    build_jacobian_pattern();
    build_hessian_pattern();
    lambda_.setZero(m_);
    slack_bound_multipliers_.setZero(n_ - trajectory_variables_);
  }

  int num_variables() const { return n_; }
  int num_constraints() const { return m_; }
  int slack_variables() const { return n_ - trajectory_variables_; }
  int jacobian_nonzeros() const { return static_cast<int>(jac_row_.size()); }
  int hessian_nonzeros() const { return static_cast<int>(hess_row_.size()); }

  // Set by the solver before each solve.
  Trajectory start;
  bool warm = false;
  // The time budget, as a wall-clock deadline checked at every iteration (IPOPT 3.11's own
  // max_cpu_time counts from the application's first solve, not from each one's start).
  bool has_deadline = false, out_of_time = false;
  std::chrono::steady_clock::time_point deadline;

  bool intermediate_callback(Ipopt::AlgorithmMode, Index, Number, Number, Number, Number, Number,
                             Number, Number, Number, Index, const Ipopt::IpoptData*,
                             Ipopt::IpoptCalculatedQuantities*) override {
    if (has_deadline && std::chrono::steady_clock::now() > deadline) {
      out_of_time = true;
      return false;  // IPOPT stops with User_Requested_Stop
    }
    return true;
  }
  // Filled by finalize_solution.
  Trajectory result;
  Ipopt::SolverReturn final_status = Ipopt::UNASSIGNED;
  double final_cost = 0.0;

  void shift_multipliers() {
    // Dynamics rows of stage k take those of k+1; each term's rows (and slacks) likewise.
    for (int k = 0; k + 1 < T_; ++k)
      lambda_.segment(static_cast<Index>(k) * nx_, nx_) = lambda_.segment(static_cast<Index>(k + 1) * nx_, nx_);
    for (size_t r = 0; r < rows_.size(); ++r) {
      const Row& row = rows_[r];
      const int next = next_row_[r];
      if (next < 0) continue;
      const Row& later = rows_[static_cast<size_t>(next)];
      lambda_.segment(row.offset, row.dim) = lambda_.segment(later.offset, row.dim);
      if (row.slack >= 0)
        slack_bound_multipliers_.segment(row.slack - trajectory_variables_, slacks_of(row)) =
            slack_bound_multipliers_.segment(later.slack - trajectory_variables_, slacks_of(row));
    }
  }
  void reset_multipliers() {
    lambda_.setZero();
    slack_bound_multipliers_.setZero();
    have_multipliers_ = false;
  }
  // The soft terms must be those the transcription was built with (its variables depend on them).
  bool soft_terms_unchanged() const {
    for (size_t t = 0; t < ocp_.constraints().size(); ++t)
      if ((ocp_.soft_price(t) > 0) != soft_[t]) return false;
    return true;
  }
  bool have_multipliers() const { return have_multipliers_; }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac, Index& nnz_h,
                    IndexStyleEnum& style) override {
    n = n_;
    m = m_;
    nnz_jac = jacobian_nonzeros();
    nnz_h = hessian_nonzeros();
    style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    std::fill(x_l, x_l + n, -2e19);  // IPOPT's nlp_lower_bound_inf: unbounded
    std::fill(x_u, x_u + n, 2e19);
    std::fill(x_l + trajectory_variables_, x_l + n, 0.0);  // slacks >= 0
    std::fill(g_l, g_l + m, 0.0);
    std::fill(g_u, g_u + m, 0.0);
    for (const Row& r : rows_)
      if (ocp_.constraints()[static_cast<size_t>(r.term)]->kind() == ConstraintKind::Inequality)
        std::fill(g_l + r.offset, g_l + r.offset + r.dim, -2e19);
    return true;
  }

  bool get_starting_point(Index, bool init_x, Number* x, bool init_z, Number* z_L, Number* z_U,
                          Index, bool init_lambda, Number* lambda) override {
    if (init_x) {
      for (int k = 0; k < T_; ++k) {
        std::copy_n(start.U.col(k).data(), nu_, x + u_offset(k));
        std::copy_n(start.X.col(k + 1).data(), nx_, x + x_offset(k + 1));
      }
      // Each slack at the violation of its row at the start: the least that makes it feasible.
      for (const Row& r : rows_) {
        if (r.slack < 0) continue;
        Eigen::Map<Vec> c(row_value_.data(), r.dim);
        ocp_.constraints()[static_cast<size_t>(r.term)]->evaluate(
            start.X.col(r.k), r.k < T_ ? CVecRef(start.U.col(r.k)) : CVecRef(ocp_.no_control()), c);
        for (int d = 0; d < r.dim; ++d) {
          x[r.slack + d] = std::max(0.0, c(d));
          if (r.equality) x[r.slack + r.dim + d] = std::max(0.0, -c(d));
        }
      }
    }
    if (init_z) {  // only the slacks have bounds (below)
      std::fill(z_L, z_L + n_, 0.0);
      std::fill(z_U, z_U + n_, 0.0);
      std::copy_n(slack_bound_multipliers_.data(), slack_variables(), z_L + trajectory_variables_);
    }
    if (init_lambda) std::copy_n(lambda_.data(), m_, lambda);
    return true;
  }

  bool eval_f(Index, const Number* z, bool, Number& obj) override {
    unpack(z);
    obj = ocp_.total_cost(traj_);
    for (const Row& r : rows_)
      if (r.slack >= 0) {
        const double price = ocp_.soft_price(static_cast<size_t>(r.term));
        for (int j = 0; j < slacks_of(r); ++j) obj += price * z[r.slack + j];
      }
    return std::isfinite(obj);
  }

  bool eval_grad_f(Index, const Number* z, bool, Number* grad) override {
    unpack(z);
    for (int k = 0; k <= T_; ++k) {
      const bool terminal = k == T_;
      ocp_.cost_derivatives(k, traj_.X.col(k), control_at(k), HessianMode::GaussNewton, deriv_);
      if (!terminal) std::copy_n(deriv_.lu.data(), nu_, grad + u_offset(k));
      if (k > 0) std::copy_n(deriv_.lx.data(), nx_, grad + x_offset(k));
    }
    for (const Row& r : rows_)
      if (r.slack >= 0) std::fill_n(grad + r.slack, slacks_of(r), ocp_.soft_price(static_cast<size_t>(r.term)));
    return true;
  }

  bool eval_g(Index, const Number* z, bool, Index, Number* g) override {
    unpack(z);
    for (int k = 0; k < T_; ++k) {
      ocp_.step(k, traj_.X.col(k), traj_.U.col(k), next_);
      for (int r = 0; r < nx_; ++r) g[k * nx_ + r] = traj_.X(r, k + 1) - next_(r);
    }
    for (const Row& r : rows_) {
      const auto& con = *ocp_.constraints()[static_cast<size_t>(r.term)];
      Eigen::Map<Vec> out(g + r.offset, r.dim);
      con.evaluate(traj_.X.col(r.k), control_at(r.k), out);
      if (r.slack >= 0) {
        out -= Eigen::Map<const Vec>(z + r.slack, r.dim);
        if (r.equality) out += Eigen::Map<const Vec>(z + r.slack + r.dim, r.dim);
      }
    }
    return true;
  }

  bool eval_jac_g(Index, const Number* z, bool, Index, Index, Index* i_row, Index* j_col,
                  Number* values) override {
    if (!values) {
      std::copy(jac_row_.begin(), jac_row_.end(), i_row);
      std::copy(jac_col_.begin(), jac_col_.end(), j_col);
      return true;
    }
    unpack(z);
    Index e = 0;
    for (int k = 0; k < T_; ++k) {
      ocp_.linearize(k, traj_.X.col(k), traj_.U.col(k), A_, B_);
      for (const auto& b : ocp_.blocks()) {
        const int so = b.state_offset, n = b.dynamics->state_dim(), co = b.control_offset;
        const int m = co >= 0 ? b.dynamics->control_dim() : 0;
        for (int r = 0; r < n; ++r) {
          values[e++] = 1.0;
          if (k > 0)
            for (int c = 0; c < n; ++c) values[e++] = -A_(so + r, so + c);
          for (int c = 0; c < m; ++c) values[e++] = -B_(so + r, co + c);
        }
      }
    }
    for (const Row& r : rows_) {
      const auto& con = *ocp_.constraints()[static_cast<size_t>(r.term)];
      Mat& cx = cx_[static_cast<size_t>(r.term)];
      Mat& cu = cu_[static_cast<size_t>(r.term)];
      con.jacobian(traj_.X.col(r.k), control_at(r.k), cx, cu);
      const detail::TermSupport& s = support_[static_cast<size_t>(r.term)];
      for (int d = 0; d < r.dim; ++d) {
        if (r.k > 0)
          for (int c : s.states) values[e++] = cx(d, c);
        if (r.k < T_)
          for (int c : s.controls) values[e++] = cu(d, c);
        if (r.slack >= 0) values[e++] = -1.0;
        if (r.equality && r.slack >= 0) values[e++] = 1.0;
      }
    }
    return true;
  }

  bool eval_h(Index, const Number* z, bool, Number obj_factor, Index, const Number* lambda, bool,
              Index, Index* i_row, Index* j_col, Number* values) override {
    if (!values) {
      std::copy(hess_row_.begin(), hess_row_.end(), i_row);
      std::copy(hess_col_.begin(), hess_col_.end(), j_col);
      return true;
    }
    unpack(z);
    Index e = 0;
    for (int k = 0; k <= T_; ++k) {
      const bool terminal = k == T_;
      Mat& H = stage_h_;
      H.setZero();
      const CVecRef u = control_at(k);
      ocp_.cost_derivatives(k, traj_.X.col(k), u, HessianMode::Exact, deriv_);
      H.topLeftCorner(nx_, nx_) = obj_factor * deriv_.lxx;
      if (!terminal) {
        H.bottomRightCorner(nu_, nu_) = obj_factor * deriv_.luu;
        H.bottomLeftCorner(nu_, nx_) = obj_factor * deriv_.lux;
      }
      // The dynamics rows x_{k+1} - f(x_k, u_k) = 0 contribute -sum_r lambda_r d^2 f_r.
      if (!terminal)
        for (const auto& b : ocp_.blocks()) {
          const int so = b.state_offset, n = b.dynamics->state_dim(), co = b.control_offset;
          const int m = b.dynamics->control_dim();
          Mat& Hb = block_h_[static_cast<size_t>(&b - ocp_.blocks().data())];
          const Eigen::Map<const Vec> lam(lambda + k * nx_ + so, n);
          if (co >= 0)
            b.dynamics->second_order(traj_.X.col(k).segment(so, n), u.segment(co, m), lam, Hb);
          else
            b.dynamics->second_order(traj_.X.col(k).segment(so, n), b.fixed_controls.col(k), lam, Hb);
          H.block(so, so, n, n) -= Hb.topLeftCorner(n, n);
          if (co >= 0) {
            H.block(nx_ + co, nx_ + co, m, m) -= Hb.bottomRightCorner(m, m);
            H.block(nx_ + co, so, m, n) -= Hb.bottomLeftCorner(m, n);
          }
        }
      for (size_t r = stage_rows_begin_[static_cast<size_t>(k)]; r < stage_rows_begin_[static_cast<size_t>(k) + 1]; ++r) {
        const Row& row = rows_[r];
        const auto& con = *ocp_.constraints()[static_cast<size_t>(row.term)];
        const Eigen::Map<const Vec> w(lambda + row.offset, row.dim);
        con.add_curvature(traj_.X.col(k), w, H.topLeftCorner(nx_, nx_));
        if (!terminal) con.add_control_curvature(u, w, H.bottomRightCorner(nu_, nu_));
      }
      for (const auto& [r, c] : stage_hess_[static_cast<size_t>(k)]) values[e++] = H(r, c);
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn status, Index, const Number* z, const Number* z_L,
                         const Number*, Index, const Number*, const Number* lambda,
                         Number obj_value, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    final_status = status;
    final_cost = obj_value;
    unpack(z);
    result = traj_;
    std::copy_n(lambda, m_, lambda_.data());
    std::copy_n(z_L + trajectory_variables_, slack_variables(), slack_bound_multipliers_.data());
    have_multipliers_ = std::isfinite(lambda_.squaredNorm()) && slack_bound_multipliers_.allFinite();
    if (!have_multipliers_) reset_multipliers();
  }

 private:
  struct Row {
    int term, k, dim, offset;
    bool equality;
    int slack;  // the first of its slack variables (dim, or 2 dim for an equality); -1: hard
  };
  static int slacks_of(const Row& r) { return r.equality ? 2 * r.dim : r.dim; }

  Index u_offset(int k) const { return static_cast<Index>(k) * stride_; }
  Index x_offset(int k) const { return static_cast<Index>(k - 1) * stride_ + nu_; }  // k >= 1

  // u_k, or the ignored zero control at the terminal step (no copy either way).
  CVecRef control_at(int k) const {
    return k < T_ ? CVecRef(traj_.U.col(k)) : CVecRef(ocp_.no_control());
  }

  void unpack(const Number* z) {
    traj_.X.col(0) = ocp_.initial_state();
    for (int k = 0; k < T_; ++k) {
      traj_.U.col(k) = Eigen::Map<const Vec>(z + u_offset(k), nu_);
      traj_.X.col(k + 1) = Eigen::Map<const Vec>(z + x_offset(k + 1), nx_);
    }
  }

  void build_rows() {
    const auto& cons = ocp_.constraints();
    support_.resize(cons.size());
    cx_.resize(cons.size());
    cu_.resize(cons.size());
    soft_.assign(cons.size(), false);
    int widest = 0;
    for (size_t t = 0; t < cons.size(); ++t) {
      support_[t] = detail::support_or_all(*cons[t], nx_, nu_);
      cx_[t] = Mat::Zero(cons[t]->dim(), nx_);
      cu_[t] = Mat::Zero(cons[t]->dim(), nu_);
      soft_[t] = ocp_.soft_price(t) > 0;
      widest = std::max(widest, cons[t]->dim());
    }
    row_value_ = Vec::Zero(widest);
    int slack = trajectory_variables_;
    // Rows ordered by step, so that the Hessian visits each stage's terms together.
    int offset = T_ * nx_;
    stage_rows_begin_.assign(static_cast<size_t>(T_) + 2, 0);
    std::vector<std::vector<int>> at(cons.size(), std::vector<int>(static_cast<size_t>(T_) + 1, -1));
    for (int k = 0; k <= T_; ++k) {
      stage_rows_begin_[static_cast<size_t>(k)] = rows_.size();
      for (size_t t = 0; t < cons.size(); ++t) {
        if (!cons[t]->active_at(k, T_) || cons[t]->dim() == 0) continue;
        at[t][static_cast<size_t>(k)] = static_cast<int>(rows_.size());
        Row row{static_cast<int>(t), k, cons[t]->dim(), offset,
                cons[t]->kind() == ConstraintKind::Equality, soft_[t] ? slack : -1};
        rows_.push_back(row);
        offset += row.dim;
        if (soft_[t]) slack += slacks_of(row);
      }
    }
    stage_rows_begin_[static_cast<size_t>(T_) + 1] = rows_.size();
    m_ = offset;
    n_ = slack;
    next_row_.assign(rows_.size(), -1);
    for (size_t r = 0; r < rows_.size(); ++r)
      if (rows_[r].k < T_) next_row_[r] = at[static_cast<size_t>(rows_[r].term)][static_cast<size_t>(rows_[r].k) + 1];
  }

  void build_jacobian_pattern() {
    for (int k = 0; k < T_; ++k)
      for (const auto& b : ocp_.blocks()) {
        const int so = b.state_offset, n = b.dynamics->state_dim(), co = b.control_offset;
        const int m = co >= 0 ? b.dynamics->control_dim() : 0;
        for (int r = 0; r < n; ++r) {
          const Index row = static_cast<Index>(k) * nx_ + so + r;
          push_jac(row, x_offset(k + 1) + so + r);
          if (k > 0)
            for (int c = 0; c < n; ++c) push_jac(row, x_offset(k) + so + c);
          for (int c = 0; c < m; ++c) push_jac(row, u_offset(k) + co + c);
        }
      }
    for (const Row& r : rows_) {
      const detail::TermSupport& s = support_[static_cast<size_t>(r.term)];
      for (int d = 0; d < r.dim; ++d) {
        if (r.k > 0)
          for (int c : s.states) push_jac(r.offset + d, x_offset(r.k) + c);
        if (r.k < T_)
          for (int c : s.controls) push_jac(r.offset + d, u_offset(r.k) + c);
        if (r.slack >= 0) push_jac(r.offset + d, r.slack + d);
        if (r.equality && r.slack >= 0) push_jac(r.offset + d, r.slack + r.dim + d);
      }
    }
  }
  void push_jac(Index r, Index c) {
    jac_row_.push_back(r);
    jac_col_.push_back(c);
  }

  // Per stage, the (x_k, u_k) entries any term can make non-zero: cost terms on the product of
  // their supports, each dynamics block on its own states and controls, constraints on their
  // curvature indices. Only the lower triangle (in variable order) is passed to IPOPT.
  void build_hessian_pattern() {
    const int s = nx_ + nu_;
    stage_h_ = Mat::Zero(s, s);
    for (const auto& b : ocp_.blocks()) {
      const int dim = b.dynamics->state_dim() + b.dynamics->control_dim();
      block_h_.push_back(Mat::Zero(dim, dim));
    }
    std::vector<std::vector<int>> cost_support;  // per term, local (x then nx + u) indices
    for (const auto& c : ocp_.costs()) {
      const detail::TermSupport ts = detail::support_or_all(*c, nx_, nu_);
      std::vector<int> local = ts.states;
      for (int u : ts.controls) local.push_back(nx_ + u);
      cost_support.push_back(std::move(local));
    }
    stage_hess_.resize(static_cast<size_t>(T_) + 1);
    for (int k = 0; k <= T_; ++k) {
      Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic> P = Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic>::Constant(s, s, false);
      auto dense_on = [&](const std::vector<int>& idx) {
        for (int a : idx)
          for (int b : idx) P(a, b) = true;
      };
      for (const auto& local : cost_support) dense_on(local);
      if (k < T_)
        for (const auto& b : ocp_.blocks()) {
          std::vector<int> local(static_cast<size_t>(b.dynamics->state_dim()));
          std::iota(local.begin(), local.end(), b.state_offset);
          if (b.control_offset >= 0)
            for (int c = 0; c < b.dynamics->control_dim(); ++c) local.push_back(nx_ + b.control_offset + c);
          dense_on(local);
        }
      for (size_t r = stage_rows_begin_[static_cast<size_t>(k)]; r < stage_rows_begin_[static_cast<size_t>(k) + 1]; ++r) {
        const auto& con = *ocp_.constraints()[static_cast<size_t>(rows_[r].term)];
        dense_on(con.curvature_indices());
        std::vector<int> cu = con.control_curvature_indices();
        for (int& c : cu) c += nx_;
        dense_on(cu);
      }
      auto global = [&](int local) {
        return local < nx_ ? x_offset(k) + local : u_offset(k) + (local - nx_);
      };
      for (int a = 0; a < s; ++a) {
        if ((a < nx_ && k == 0) || (a >= nx_ && k == T_)) continue;  // x_0 is given; no u_T
        for (int b = 0; b < s; ++b) {
          if ((b < nx_ && k == 0) || (b >= nx_ && k == T_)) continue;
          if (!P(a, b) || global(a) < global(b)) continue;
          stage_hess_[static_cast<size_t>(k)].push_back({a, b});
          hess_row_.push_back(global(a));
          hess_col_.push_back(global(b));
        }
      }
    }
  }

  const Ocp& ocp_;
  int nx_, nu_, T_, stride_, trajectory_variables_, n_ = 0, m_ = 0;
  std::vector<Row> rows_;
  std::vector<int> next_row_;           // the same term's row at the next step (-1: none)
  std::vector<size_t> stage_rows_begin_;
  std::vector<detail::TermSupport> support_;
  std::vector<bool> soft_;               // per constraint term: has slack variables
  std::vector<Index> jac_row_, jac_col_, hess_row_, hess_col_;
  std::vector<std::vector<std::pair<int, int>>> stage_hess_;
  Vec lambda_, slack_bound_multipliers_;
  bool have_multipliers_ = false;
  // scratch
  Trajectory traj_;
  Mat A_, B_, stage_h_;
  Vec next_, row_value_;
  std::vector<Mat> cx_, cu_, block_h_;
  StageDerivatives deriv_;
};

}  // namespace gameplan::detail
