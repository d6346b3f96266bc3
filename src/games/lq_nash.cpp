#include "gameplan/games/lq_nash.hpp"

#include <Eigen/SparseCore>
#include <Eigen/SparseLU>
#include <stdexcept>

#include "gameplan/model/dynamics.hpp"

namespace gameplan {

LqGame lq_game_from(const Game& g) {
  g.validate();
  if (!g.interactions.empty())
    throw std::invalid_argument("lq game: proximity interactions are not quadratic; remove them");
  if (!g.constraints.empty())
    throw std::invalid_argument("lq game: the exact LQ reference handles no constraints");
  const int N = g.num_agents(), n = g.joint_state_dim(), T = g.horizon;
  const auto xo = g.state_offsets();
  LqGame lq;
  lq.horizon = T;
  lq.A = Mat::Zero(n, n);
  for (int i = 0; i < N; ++i) {
    const Agent& a = g.agents[static_cast<size_t>(i)];
    const auto* lin = dynamic_cast<const LinearDynamics*>(a.dynamics.get());
    if (!lin)
      throw std::invalid_argument("lq game: agent '" + a.name + "' has " + a.dynamics->type_name() +
                                  " dynamics; the exact LQ reference needs linear dynamics");
    const int ni = lin->state_dim(), oi = xo[static_cast<size_t>(i)];
    lq.A.block(oi, oi, ni, ni) = lin->A();
    Mat Bi = Mat::Zero(n, lin->control_dim());
    Bi.middleRows(oi, ni) = lin->B();
    lq.B.push_back(Bi);
    // Own cost embedded in the joint state; the reference becomes the linear term -Q r.
    Mat Q = Mat::Zero(n, n), Qf = Mat::Zero(n, n);
    Mat q = Mat::Zero(n, T);
    Vec qf = Vec::Zero(n);
    if (a.cost.Q.size()) Q.block(oi, oi, ni, ni) = a.cost.Q;
    if (a.cost.Q_terminal.size()) Qf.block(oi, oi, ni, ni) = a.cost.Q_terminal;
    if (a.cost.reference.size()) {
      const Mat& r = a.cost.reference;
      for (int k = 0; k < T; ++k) {
        const Vec rk = r.cols() == 1 ? Vec(r.col(0)) : Vec(r.col(k));
        if (a.cost.Q.size()) q.col(k).segment(oi, ni) = -a.cost.Q * rk;
      }
      const Vec rT = r.cols() == 1 ? Vec(r.col(0)) : Vec(r.col(T));
      if (a.cost.Q_terminal.size()) qf.segment(oi, ni) = -a.cost.Q_terminal * rT;
    }
    for (const auto& jc : g.joint_costs)
      if (jc.agent == i) {
        Q += jc.Q;
        Qf += jc.Q_terminal;
      }
    lq.Q.push_back(Q);
    lq.Q_terminal.push_back(Qf);
    lq.q.push_back(q);
    lq.q_terminal.push_back(qf);
    lq.R.push_back(a.cost.R);
  }
  return lq;
}

struct LqNashSolver::Impl {
  int n = 0, m = 0, N = 0, T = 0;
  std::vector<int> uoff;
  Mat A;
  std::vector<Mat> B;
  Vec rhs_const;  // terms of the right-hand side that do not depend on x0
  Eigen::SparseMatrix<double> K;
  double K_norm = 0.0;  // Frobenius norm, for the backward error
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  // Unknown layout: x_1..x_T, then u_0..u_{T-1} (all players), then lambda^i_1..lambda^i_T.
  int xi(int k) const { return (k - 1) * n; }
  int ui(int k) const { return T * n + k * m; }
  int li(int i, int k) const { return T * (n + m) + (i * T + (k - 1)) * n; }
};

LqNashSolver::LqNashSolver(const LqGame& g) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.N = g.num_players();
  s.n = static_cast<int>(g.A.rows());
  s.T = g.horizon;
  s.A = g.A;
  s.B = g.B;
  for (const auto& B : g.B) {
    s.uoff.push_back(s.m);
    s.m += static_cast<int>(B.cols());
  }
  const int n = s.n, T = s.T, N = s.N;
  const int dim = T * (n + s.m + N * n);
  std::vector<Eigen::Triplet<double>> t;
  auto add_block = [&](int r0, int c0, const Mat& M, double sign) {
    for (int r = 0; r < M.rows(); ++r)
      for (int c = 0; c < M.cols(); ++c)
        if (M(r, c) != 0.0) t.emplace_back(r0 + r, c0 + c, sign * M(r, c));
  };
  auto add_identity = [&](int r0, int c0, int size, double sign) {
    for (int r = 0; r < size; ++r) t.emplace_back(r0 + r, c0 + r, sign);
  };
  s.rhs_const = Vec::Zero(dim);
  int row = 0;
  // Dynamics: x_{k+1} - A x_k - sum_i B_i u^i_k = 0 (x_0 moves to the right-hand side).
  for (int k = 0; k < T; ++k, row += n) {
    add_identity(row, s.xi(k + 1), n, 1.0);
    if (k > 0) add_block(row, s.xi(k), g.A, -1.0);
    for (int i = 0; i < N; ++i) add_block(row, s.ui(k) + s.uoff[static_cast<size_t>(i)], g.B[static_cast<size_t>(i)], -1.0);
  }
  // Stationarity of player i in u^i_k: R^i u^i_k + B_i' lambda^i_{k+1} = 0.
  for (int k = 0; k < T; ++k)
    for (int i = 0; i < N; ++i) {
      const int mi = static_cast<int>(g.B[static_cast<size_t>(i)].cols());
      add_block(row, s.ui(k) + s.uoff[static_cast<size_t>(i)], g.R[static_cast<size_t>(i)], 1.0);
      add_block(row, s.li(i, k + 1), g.B[static_cast<size_t>(i)].transpose(), 1.0);
      row += mi;
    }
  // Costates: lambda^i_k - Q^i x_k - A' lambda^i_{k+1} = q^i_k (k = 1..T-1);
  //           lambda^i_T - Qf^i x_T = qf^i.
  for (int i = 0; i < N; ++i)
    for (int k = 1; k <= T; ++k, row += n) {
      add_identity(row, s.li(i, k), n, 1.0);
      if (k < T) {
        add_block(row, s.xi(k), g.Q[static_cast<size_t>(i)], -1.0);
        add_block(row, s.li(i, k + 1), g.A.transpose(), -1.0);
        if (g.q[static_cast<size_t>(i)].size()) s.rhs_const.segment(row, n) = g.q[static_cast<size_t>(i)].col(k);
      } else {
        add_block(row, s.xi(T), g.Q_terminal[static_cast<size_t>(i)], -1.0);
        if (g.q_terminal[static_cast<size_t>(i)].size()) s.rhs_const.segment(row, n) = g.q_terminal[static_cast<size_t>(i)];
      }
    }
  s.K.resize(dim, dim);
  s.K.setFromTriplets(t.begin(), t.end());
  s.K.makeCompressed();
  s.K_norm = s.K.norm();
  s.lu.analyzePattern(s.K);
  s.lu.factorize(s.K);
  if (s.lu.info() != Eigen::Success)
    throw std::invalid_argument(
        "lq nash: the players' first-order conditions are singular (no unique open-loop Nash "
        "equilibrium for this game and horizon)");
}

LqNashSolver::~LqNashSolver() = default;
LqNashSolver::LqNashSolver(LqNashSolver&&) noexcept = default;
LqNashSolver& LqNashSolver::operator=(LqNashSolver&&) noexcept = default;

Trajectory LqNashSolver::solve(const Vec& x0) const {
  const Impl& s = *impl_;
  if (x0.size() != s.n) throw std::invalid_argument("lq nash: x0 has the wrong size");
  Vec rhs = s.rhs_const;
  rhs.segment(0, s.n) += s.A * x0;  // first dynamics row: x_1 - B u_0 = A x_0
  // Partial pivoting in the sparse LU can lose digits when A is unstable; a few steps of
  // iterative refinement recover full precision at the cost of extra triangular solves.
  Vec z = s.lu.solve(rhs);
  Vec r = rhs - s.K * z;
  auto backward_error = [&] { return r.norm() / (s.K_norm * z.norm() + rhs.norm() + 1e-300); };
  for (int it = 0; it < 3 && backward_error() > 1e-15; ++it) {
    z += s.lu.solve(r);
    r = rhs - s.K * z;
  }
  residual_ = backward_error();
  Trajectory t;
  t.X.resize(s.n, s.T + 1);
  t.U.resize(s.m, s.T);
  t.X.col(0) = x0;
  for (int k = 1; k <= s.T; ++k) t.X.col(k) = z.segment(s.xi(k), s.n);
  for (int k = 0; k < s.T; ++k) t.U.col(k) = z.segment(s.ui(k), s.m);
  return t;
}

}  // namespace gameplan
