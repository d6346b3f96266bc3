#include "gameplan/solvers/mcp.hpp"

#include <Eigen/SparseLU>
#include <chrono>
#include <cmath>
#include <algorithm>
#include <vector>
#include <stdexcept>
#include <string>

#include "game_kkt.hpp"
#include "mcp_stagewise.hpp"

namespace gameplan {

std::string to_string(McpMethod m) {
  switch (m) {
    case McpMethod::Auto: return "auto";
    case McpMethod::Smoothing: return "smoothing";
    case McpMethod::InteriorPoint: return "interior-point";
    case McpMethod::Semismooth: return "semismooth";
    case McpMethod::SemismoothSparse: return "semismooth-sparse";
  }
  return "?";
}

void McpOptions::validate() const {
  auto bad = [](const std::string& w) { throw std::invalid_argument("mcp options: " + w); };
  if (!(tolerance > 0)) bad("tolerance must be > 0");
  if (max_iterations < 1 || max_line_search < 1 || nonmonotone_memory < 1)
    bad("iteration limits and the line-search memory must be >= 1");
  if (!(armijo > 0 && armijo < 0.5)) bad("armijo must be in (0, 0.5)");
  if (!(regularization >= 0)) bad("regularization must be >= 0");
  if (!(proximal_initial > 0) || !(proximal_max >= proximal_initial))
    bad("need 0 < proximal_initial <= proximal_max");
  if (!(barrier_initial > 0)) bad("barrier_initial must be > 0");
  if (!(barrier_decrease > 0 && barrier_decrease < 1)) bad("barrier_decrease must be in (0, 1)");
  if (!(fraction_to_boundary > 0 && fraction_to_boundary < 1)) bad("fraction_to_boundary must be in (0, 1)");
}

namespace {

// Fischer-Burmeister phi(a, b) = a + b - |(a, b)|, zero iff a >= 0, b >= 0, a b = 0, and an
// element of its generalized gradient (at the kink (0, 0) the one along (1, 1)).
struct FischerBurmeister {
  double value, da, db;
};
FischerBurmeister fischer_burmeister(double a, double b) {
  const double r = std::hypot(a, b);
  if (r < 1e-300) return {0.0, 1.0 - M_SQRT1_2, 1.0 - M_SQRT1_2};
  return {a + b - r, 1.0 - a / r, 1.0 - b / r};
}

}  // namespace

struct McpSolver::Workspace {
  explicit Workspace(const Game& g) : kkt(g) {}
  detail::GameKkt kkt;
  // One complementarity row per (constraint term, step, row) of the shared constraints.
  struct Row {
    int term, k, r;
    bool inequality;
    std::vector<int> players;  // the agents the constraint involves (their conditions carry it)
    std::vector<int> curved;   // state entries its curvature touches
  };
  std::vector<Row> rows;
  int n_stage = 0, n = 0;
  Vec c, weight;
  Mat cx, cu, H;
  detail::FixedPatternMatrix J;
  Eigen::SparseLU<Eigen::SparseMatrix<double>, Eigen::COLAMDOrdering<int>> lu;
  Vec z, dz, z_trial, F, F_trial;
  Trajectory traj;
  double primal_regularization = 0.0;

  // Evaluates row `i`'s constraint value and Jacobian at z into c(r), cx.row(r), cu.row(r).
  void evaluate(const Vec& zz, const Row& row, bool jacobian) {
    const auto& con = kkt.joint.constraints()[static_cast<size_t>(row.term)];
    const int d = con->dim();
    const auto xk = kkt.state(zz, row.k);
    const auto uk = kkt.control(zz, row.k);
    auto cc = c.head(d);
    con->evaluate(xk, uk, cc);
    if (jacobian) con->jacobian(xk, uk, cx.topRows(d), cu.topRows(d));
  }

  template <class Emit>
  void visit(const Vec& zz, double proximal, Emit&& emit) {
    kkt.visit_jacobian(zz, primal_regularization, emit);
    for (size_t i = 0; i < rows.size(); ++i) {
      const Row& row = rows[i];
      evaluate(zz, row, true);
      const int lam = n_stage + static_cast<int>(i), r = row.r, k = row.k;
      const double l = zz(lam);
      // stationarity rows of the players in the constraint: + grad c' lambda
      for (int p : row.players) {
        const int uo = kkt.uoff[static_cast<size_t>(p)], mp = kkt.m[static_cast<size_t>(p)];
        if (k < kkt.T)
          for (int j = 0; j < mp; ++j) emit(kkt.row_u(k) + uo + j, lam, cu(r, uo + j));
        if (k >= 1)
          for (int j = 0; j < kkt.nx; ++j) emit(kkt.row_x(p, k) + j, lam, cx(r, j));
      }
      // ... and lambda times the constraint's curvature (state constraints)
      if (k >= 1 && !row.curved.empty()) {
        weight.setZero();
        weight(r) = l;
        for (int a : row.curved)
          for (int b : row.curved) H(a, b) = 0.0;
        kkt.joint.constraints()[static_cast<size_t>(row.term)]->add_curvature(
            kkt.state(zz, k), weight.head(kkt.joint.constraints()[static_cast<size_t>(row.term)]->dim()), H);
        for (int p : row.players)
          for (int a : row.curved)
            for (int b : row.curved) emit(kkt.row_x(p, k) + a, kkt.x(k) + b, H(a, b));
      }
      // the complementarity (or equality) row
      double da = 1.0, db = 0.0;
      if (row.inequality) {
        const auto fb = fischer_burmeister(-c(r), l);
        da = -fb.da;  // d phi / d c = -d phi / d a
        db = fb.db;
      }
      if (k >= 1)
        for (int j = 0; j < kkt.nx; ++j) emit(lam, kkt.x(k) + j, da * cx(r, j));
      if (k < kkt.T)
        for (int j = 0; j < kkt.nu; ++j) emit(lam, kkt.u(k) + j, da * cu(r, j));
      emit(lam, lam, db);
    }
    for (int i = 0; i < n; ++i) emit(i, i, proximal);
  }
};

struct McpSolver::Interior {
  Interior(const Game& g, const McpOptions& o, McpMethod m) : solver(g, o, m) {}
  detail::StagewiseMcp solver;
};

McpSolver::McpSolver(const Game& g, McpOptions options) : options_(options) {
  options_.validate();
  if (options_.method != McpMethod::SemismoothSparse) {
    ip_ = std::make_unique<Interior>(g, options_, options_.method == McpMethod::Auto ? McpMethod::Semismooth : options_.method);
    return;
  }
  w_ = std::make_unique<Workspace>(g);
  Workspace& w = *w_;
  w.primal_regularization = options_.regularization;
  detail::GameKkt& q = w.kkt;
  for (int p = 0; p < q.N; ++p)
    q.objective.push_back(std::make_unique<OcpCostObjective>(*q.player[static_cast<size_t>(p)],
                                                             HessianMode::Exact));
  const auto& cons = q.joint.constraints();
  int max_dim = 1;
  for (size_t t = 0; t < cons.size(); ++t) {
    max_dim = std::max(max_dim, cons[t]->dim());
    const auto& agents = g.constraints[static_cast<size_t>(q.joint_sources[t])].agents;
    for (int k = 0; k <= q.T; ++k) {
      if (!cons[t]->active_at(k, q.T)) continue;
      for (int r = 0; r < cons[t]->dim(); ++r)
        w.rows.push_back({static_cast<int>(t), k, r, cons[t]->kind() == ConstraintKind::Inequality,
                          agents, cons[t]->curvature_indices()});
    }
  }
  w.c = w.weight = Vec::Zero(max_dim);
  w.H = Mat::Zero(q.nx, q.nx);
  w.cx = Mat::Zero(max_dim, q.nx);
  w.cu = Mat::Zero(max_dim, q.nu);
  w.n_stage = q.stage_unknowns();
  w.n = w.n_stage + static_cast<int>(w.rows.size());
  w.z = w.dz = w.z_trial = w.F = w.F_trial = Vec::Zero(w.n);
  std::vector<Eigen::Triplet<double>> pattern;
  q.from_controls(Mat::Zero(q.nu, q.T), w.z);  // a finite point to visit (values unused)
  w.visit(w.z, 0.0, [&](int r, int c, double) { pattern.emplace_back(r, c, 0.0); });
  w.J.build(w.n, pattern);
  w.lu.analyzePattern(w.J.matrix());
}

McpSolver::~McpSolver() = default;

void McpSolver::residual(const Vec& z, Vec& F) {
  Workspace& w = *w_;
  detail::GameKkt& q = w.kkt;
  q.residual(z, F);
  for (size_t i = 0; i < w.rows.size(); ++i) {
    const auto& row = w.rows[i];
    w.evaluate(z, row, true);
    const int lam = w.n_stage + static_cast<int>(i), r = row.r, k = row.k;
    const double l = z(lam);
    for (int p : row.players) {
      const int uo = q.uoff[static_cast<size_t>(p)], mp = q.m[static_cast<size_t>(p)];
      if (k < q.T) F.segment(q.row_u(k) + uo, mp) += l * w.cu.row(r).segment(uo, mp).transpose();
      if (k >= 1) F.segment(q.row_x(p, k), q.nx) += l * w.cx.row(r).transpose();
    }
    F(lam) = row.inequality ? fischer_burmeister(-w.c(r), l).value : w.c(r);
  }
}

void McpSolver::assemble_jacobian(const Vec& z, double proximal) {
  Workspace& w = *w_;
  w.J.zero();
  size_t t = 0;
  w.visit(z, proximal, [&](int, int, double v) { w.J.add(t++, v); });
}

McpResult McpSolver::solve(Trajectory& joint) {
  McpResult r = ip_ ? ip_->solver.solve(joint) : solve_semismooth(joint);
  r.method = to_string(options_.method == McpMethod::Auto ? McpMethod::Semismooth : options_.method);
  return r;
}

McpResult McpSolver::solve_semismooth(Trajectory& joint) {
  const auto t0 = std::chrono::steady_clock::now();
  Workspace& w = *w_;
  detail::GameKkt& q = w.kkt;
  McpResult res;
  if (joint.U.rows() != q.nu || joint.U.cols() != q.T)
    throw std::invalid_argument("mcp: initial controls must be " + std::to_string(q.nu) + " x " +
                                std::to_string(q.T));
  q.from_controls(joint.U, w.z);
  w.z.tail(w.n - w.n_stage).setZero();
  residual(w.z, w.F);
  // the non-monotone reference: the largest of the last few merit values (a ring)
  std::vector<double> merits(static_cast<size_t>(options_.nonmonotone_memory), 0.0);
  SolveStatus status = SolveStatus::MaxIterations;
  double proximal = 0.0;
  for (int it = 0; it < options_.max_iterations; ++it) {
    res.residual = w.F.cwiseAbs().maxCoeff();
    if (!std::isfinite(res.residual)) {
      status = SolveStatus::NonFinite;
      break;
    }
    if (res.residual <= options_.tolerance) {
      status = SolveStatus::Converged;
      break;
    }
    const double merit = 0.5 * w.F.squaredNorm();
    const size_t slot = static_cast<size_t>(it % options_.nonmonotone_memory);
    if (it == 0) std::fill(merits.begin(), merits.end(), merit);
    merits[slot] = merit;
    const double reference = *std::max_element(merits.begin(), merits.end());
    bool accepted = false;
    // Newton on the semismooth system; when the Jacobian is singular or its step gives no
    // decrease, perturb its diagonal (a proximal point step) and try again.
    for (;;) {
      assemble_jacobian(w.z, proximal);
      w.lu.factorize(w.J.matrix());
      if (w.lu.info() == Eigen::Success) {
        w.dz = w.lu.solve(-w.F);
        double alpha = 1.0;
        for (int ls = 0; ls < options_.max_line_search && w.dz.allFinite(); ++ls, alpha *= 0.5) {
          w.z_trial = w.z + alpha * w.dz;
          residual(w.z_trial, w.F_trial);
          const double trial = 0.5 * w.F_trial.squaredNorm();
          if (std::isfinite(trial) && trial <= reference - 2.0 * options_.armijo * alpha * merit) {
            accepted = true;
            break;
          }
        }
      }
      if (accepted) break;
      proximal = std::max(proximal * 10.0, options_.proximal_initial);
      if (proximal > options_.proximal_max) break;
    }
    if (!accepted) {
      status = SolveStatus::Stalled;
      break;
    }
    ++res.iterations;
    res.proximal_steps += proximal > 0;
    proximal = proximal > options_.proximal_initial ? proximal / 10.0 : 0.0;
    w.z.swap(w.z_trial);
    w.F.swap(w.F_trial);
  }
  if (status == SolveStatus::MaxIterations) res.residual = w.F.cwiseAbs().maxCoeff();
  for (int k = 0; k < q.T; ++k) joint.U.col(k) = w.z.segment(q.u(k), q.nu);
  q.joint.rollout(joint.U, joint.X);
  res.max_violation = q.joint.max_violation(joint, q.scratch);
  if (!joint.X.allFinite() || !joint.U.allFinite()) status = SolveStatus::NonFinite;
  res.status = status;
  res.solve_time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace gameplan
