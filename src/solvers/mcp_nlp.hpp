#pragma once
// Internal: the NLP of mcp_ipopt.hpp (its own header so that the derivative tests can check it
// against finite differences).
#include <IpTNLP.hpp>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "game_kkt.hpp"
#include "mcp_rows.hpp"

namespace gameplan::detail {

using Ipopt::Index;
using Ipopt::Number;
constexpr Number kMcpNlpInfinity = 1e19;  // IPOPT's default nlp_lower/upper_bound_inf is 1e19

class McpNlp final : public Ipopt::TNLP {
 public:
  explicit McpNlp(const Game& g) : q_(g), rows_(g, q_) {
    for (int p = 0; p < q_.N; ++p)
      q_.objective.push_back(std::make_unique<OcpCostObjective>(*q_.player[static_cast<size_t>(p)], HessianMode::Exact));
    nz_ = q_.stage_unknowns();
    z_ = Fz_ = Vec::Zero(nz_);
    lambda_ = Vec::Zero(rows_.count);
    start_z = Vec::Zero(nz_);
    start_lambda = Vec::Zero(rows_.count);
    // The pattern: the stage blocks' (fixed by their sizes), then the rows' columns in the
    // players' conditions, then the rows' own Jacobian.
    q_.linearize(z_, 0.0);
    q_.emit_jacobian([&](int r, int c, double) { pattern_.emplace_back(r, c); });
    for_row_entries([&](int r, int c, double) { pattern_.emplace_back(r, c); });
  }

  Vec start_z, start_lambda;     // the next solve's start
  Vec result_z, result_lambda;   // IPOPT's last iterate
  bool finished = false;

  GameKkt& kkt() { return q_; }
  McpRows& rows() { return rows_; }
  /// The MCP's own residual at (z, lambda) (McpRows::natural_residual).
  double natural_residual(const Vec& z, const Vec& lambda) {
    load(z.data(), lambda.data());
    return rows_.natural_residual(Fz_, lambda);
  }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac, Index& nnz_h, IndexStyleEnum& style) override {
    n = m = nz_ + rows_.count;
    nnz_jac = static_cast<Index>(pattern_.size());
    nnz_h = 0;  // limited-memory Hessian
    style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index, Number* x_l, Number* x_u, Index, Number* g_l, Number* g_u) override {
    for (int i = 0; i < nz_; ++i) x_l[i] = -kMcpNlpInfinity, x_u[i] = kMcpNlpInfinity, g_l[i] = g_u[i] = 0.0;
    for (int i = 0; i < rows_.count; ++i) {
      const bool eq = rows_.equality[static_cast<size_t>(i)];
      x_l[nz_ + i] = eq ? -kMcpNlpInfinity : 0.0;  // lambda >= 0 on an inequality
      x_u[nz_ + i] = kMcpNlpInfinity;
      g_l[nz_ + i] = eq ? 0.0 : -kMcpNlpInfinity;  // c <= 0 (c = 0)
      g_u[nz_ + i] = 0.0;
    }
    return true;
  }

  bool get_starting_point(Index, bool init_x, Number* x, bool init_z, Number*, Number*, Index, bool init_lambda,
                          Number*) override {
    if (init_z || init_lambda) return false;
    if (init_x) {
      Eigen::Map<Vec>(x, nz_) = start_z;
      Eigen::Map<Vec>(x + nz_, rows_.count) = start_lambda;
    }
    return true;
  }

  bool eval_f(Index, const Number* x, bool new_x, Number& f) override {
    if (new_x) load(x, x + nz_);
    f = 0.0;
    for (int i = 0; i < rows_.count; ++i)
      if (!rows_.equality[static_cast<size_t>(i)]) f -= lambda_(i) * rows_.c(i);
    return std::isfinite(f);
  }

  bool eval_grad_f(Index n, const Number* x, bool new_x, Number* grad) override {
    if (new_x) load(x, x + nz_);
    Eigen::Map<Vec> g(grad, n);
    g.setZero();
    for (const McpRows::Block& b : rows_.blocks)
      for (int r = 0; r < b.dim; ++r) {
        const int i = b.offset + r;
        if (rows_.equality[static_cast<size_t>(i)]) continue;
        g(nz_ + i) = -rows_.c(i);
        if (b.k >= 1) g.segment(q_.x(b.k), q_.nx) -= lambda_(i) * rows_.Cx.row(i).transpose();
        if (b.k < q_.T) g.segment(q_.u(b.k), q_.nu) -= lambda_(i) * rows_.Cu.row(i).transpose();
      }
    return g.allFinite();
  }

  bool eval_g(Index, const Number* x, bool new_x, Index m, Number* g) override {
    if (new_x) load(x, x + nz_);
    Eigen::Map<Vec> out(g, m);
    out.head(nz_) = Fz_;
    out.tail(rows_.count) = rows_.c;
    return out.allFinite();
  }

  bool eval_jac_g(Index, const Number* x, bool new_x, Index, Index nele, Index* iRow, Index* jCol,
                  Number* values) override {
    if (!values) {
      for (Index e = 0; e < nele; ++e) iRow[e] = pattern_[static_cast<size_t>(e)].first, jCol[e] = pattern_[static_cast<size_t>(e)].second;
      return true;
    }
    if (new_x) load(x, x + nz_);
    q_.linearize(z_, 0.0);
    for (const McpRows::Block& b : rows_.blocks) rows_.add_curvature(q_, z_, lambda_, b);
    size_t e = 0;
    q_.emit_jacobian([&](int, int, double v) { values[e++] = v; });
    for_row_entries([&](int, int, double v) { values[e++] = v; });
    for (size_t i = 0; i < e; ++i)
      if (!std::isfinite(values[i])) return false;
    return e == pattern_.size();
  }

  void finalize_solution(Ipopt::SolverReturn, Index, const Number* x, const Number*, const Number*, Index,
                         const Number*, const Number*, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    result_z = Eigen::Map<const Vec>(x, nz_);
    result_lambda = Eigen::Map<const Vec>(x + nz_, rows_.count);
    finished = true;
  }

 private:
  // (z, lambda) from IPOPT's variables; the rows and the stationarity residual there.
  void load(const Number* z, const Number* lambda) {
    z_ = Eigen::Map<const Vec>(z, nz_);
    lambda_ = Eigen::Map<const Vec>(lambda, rows_.count);
    rows_.evaluate(q_, z_);
    q_.residual(z_, Fz_);
    rows_.add_multiplier_terms(q_, lambda_, Fz_);
  }

  // The Jacobian's entries that involve the rows (after load): d(players' conditions)/dlambda
  // (each player's copy of grad c), then dc/dz.
  template <class Emit>
  void for_row_entries(Emit&& emit) const {
    for (const McpRows::Block& b : rows_.blocks)
      for (int r = 0; r < b.dim; ++r) {
        const int i = b.offset + r, col = nz_ + i;
        for (int p : b.players) {
          const int uo = q_.uoff[static_cast<size_t>(p)], mp = q_.m[static_cast<size_t>(p)];
          if (b.k < q_.T)
            for (int j = 0; j < mp; ++j) emit(q_.row_u(b.k) + uo + j, col, rows_.Cu(i, uo + j));
          if (b.k >= 1)
            for (int j = 0; j < q_.nx; ++j) emit(q_.row_x(p, b.k) + j, col, rows_.Cx(i, j));
        }
        if (b.k >= 1)
          for (int j = 0; j < q_.nx; ++j) emit(nz_ + i, q_.x(b.k) + j, rows_.Cx(i, j));
        if (b.k < q_.T)
          for (int j = 0; j < q_.nu; ++j) emit(nz_ + i, q_.u(b.k) + j, rows_.Cu(i, j));
      }
  }

  GameKkt q_;
  McpRows rows_;
  int nz_ = 0;
  Vec z_, lambda_, Fz_;
  std::vector<std::pair<int, int>> pattern_;
};

}  // namespace gameplan::detail
