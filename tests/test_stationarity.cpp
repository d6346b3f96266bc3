// The O(T) KKT stationarity against a dense reference (rollout sensitivities and a QR
// least-squares fit of the multipliers), and its scale-free behaviour.
#include <gtest/gtest.h>

#include <Eigen/QR>
#include <random>

#include "gameplan/game/potential.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/solvers/altro.hpp"
#include "gameplan/verify/stationarity.hpp"

using namespace gameplan;

namespace {

// min_nu |g + J' nu|_inf with J the reduced gradients of the active rows, nu >= 0 for
// inequalities (drop negative ones and refit): the T^2-memory formulation.
double dense_residual(const Ocp& ocp, const Trajectory& t, double active_tolerance) {
  const int T = ocp.horizon(), nx = ocp.state_dim(), nu = ocp.control_dim();
  Mat S, A, B;
  rollout_sensitivities(ocp, t, S, A, B);
  StageDerivatives d;
  d.resize(nx, nu);
  Vec g = Vec::Zero(nu * T);
  for (int k = 0; k <= T; ++k) {
    const CVecRef u = k < T ? CVecRef(t.U.col(k)) : CVecRef(ocp.no_control());
    ocp.cost_derivatives(k, t.X.col(k), u, HessianMode::Exact, d);
    g += S.middleRows(nx * k, nx).transpose() * d.lx;
    if (k < T) g.segment(nu * k, nu) += d.lu;
  }
  std::vector<Vec> rows;
  std::vector<char> ineq;
  for (const auto& con : ocp.constraints()) {
    Vec c(con->dim());
    Mat cx(con->dim(), nx), cu(con->dim(), nu);
    for (int k = 0; k <= T; ++k) {
      if (!con->active_at(k, T)) continue;
      const CVecRef u = k < T ? CVecRef(t.U.col(k)) : CVecRef(ocp.no_control());
      con->evaluate(t.X.col(k), u, c);
      con->jacobian(t.X.col(k), u, cx, cu);
      for (int r = 0; r < c.size(); ++r) {
        const bool in = con->kind() == ConstraintKind::Inequality;
        if (in && c(r) < -active_tolerance) continue;
        Vec row = S.middleRows(nx * k, nx).transpose() * cx.row(r).transpose();
        if (k < T) row.segment(nu * k, nu) += cu.row(r).transpose();
        rows.push_back(row);
        ineq.push_back(in);
      }
    }
  }
  std::vector<char> keep(rows.size(), 1);
  Vec residual = g;
  for (int pass = 0; pass < 12; ++pass) {
    std::vector<int> idx;
    for (size_t r = 0; r < rows.size(); ++r)
      if (keep[r]) idx.push_back(static_cast<int>(r));
    if (idx.empty()) break;
    Mat J(static_cast<int>(idx.size()), nu * T);
    for (size_t r = 0; r < idx.size(); ++r) J.row(static_cast<int>(r)) = rows[static_cast<size_t>(idx[r])].transpose();
    const Vec lambda = J.transpose().colPivHouseholderQr().solve(-g);
    residual = g + J.transpose() * lambda;
    bool changed = false;
    for (size_t r = 0; r < idx.size(); ++r)
      if (ineq[static_cast<size_t>(idx[r])] && lambda(static_cast<int>(r)) < 0) {
        keep[static_cast<size_t>(idx[r])] = 0;
        changed = true;
      }
    if (!changed) break;
  }
  return residual.cwiseAbs().maxCoeff();
}

Ocp example_potential(const std::string& file) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + file);
  return make_potential_ocp(sc.game, analyze_potential(sc.game));
}

}  // namespace

TEST(Stationarity, MatchesTheDenseReferenceAwayFromAndAtASolution) {
  const Ocp ocp = example_potential("four_unicycles.yaml");
  AltroSolver solver(ocp);
  Trajectory t;
  std::mt19937 rng(3);
  std::normal_distribution<double> n01(0.0, 1.0);
  t.U = Mat::Zero(ocp.control_dim(), ocp.horizon());
  for (int k = 0; k < t.U.cols(); ++k)
    for (int r = 0; r < t.U.rows(); ++r) t.U(r, k) = 1e-3 * n01(rng);
  ASSERT_EQ(solver.solve(t).status, SolveStatus::Converged);
  const Stationarity at = stationarity(ocp, t);
  EXPECT_GT(at.active_rows, 0);  // the collision and input constraints are active here
  EXPECT_LT(at.relative, 1e-6);
  EXPECT_NEAR(at.residual, dense_residual(ocp, t, 1e-5), 1e-7 * at.scale);
  // Moved off the solution: both see the same first-order error.
  Trajectory off = t;
  for (int k = 0; k < off.U.cols(); ++k)
    for (int r = 0; r < off.U.rows(); ++r) off.U(r, k) += 1e-3 * n01(rng);
  ocp.rollout(off.U, off.X);
  const Stationarity away = stationarity(ocp, off);
  const double reference = dense_residual(ocp, off, 1e-5);
  EXPECT_GT(away.relative, 1e-4);
  EXPECT_NEAR(away.residual, reference, 1e-6 * reference);
}

TEST(Stationarity, RodAndStateConstraintsMatchTheDenseReference) {
  const Ocp ocp = example_potential("rod_transport.yaml");
  Trajectory t;
  t.U = Mat::Constant(ocp.control_dim(), ocp.horizon(), 0.01);
  AltroOptions o;
  o.max_outer_iterations = 3;  // part way: equality rows active, not yet stationary
  AltroSolver solver(ocp, o);
  solver.solve(t);
  const Stationarity s = stationarity(ocp, t);
  const double reference = dense_residual(ocp, t, 1e-5);
  EXPECT_NEAR(s.residual, reference, 1e-6 * std::max(reference, s.scale));
}

TEST(Stationarity, IsTheSameForACostScaledBy1e12) {
  const Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/three_unicycles.yaml");
  Game scaled = sc.game;
  for (auto& a : scaled.agents) {
    a.cost.Q *= 1e-12;
    a.cost.R *= 1e-12;
    a.cost.Q_terminal *= 1e-12;
  }
  for (auto& in : scaled.interactions)
    for (auto* c : {&in.c_ij, &in.c_ji})
      for (double& v : *c) v *= 1e-12;
  const Ocp a = make_agent_cost_ocp(sc.game, 0), b = make_agent_cost_ocp(scaled, 0);
  Trajectory t;
  t.U = Mat::Constant(a.control_dim(), a.horizon(), 0.2);
  a.rollout(t.U, t.X);
  const Stationarity sa = stationarity(a, t), sb = stationarity(b, t);
  EXPECT_NEAR(sb.residual, 1e-12 * sa.residual, 1e-9 * 1e-12 * sa.residual);
  EXPECT_NEAR(sb.relative, sa.relative, 1e-9 * sa.relative);
}

TEST(Stationarity, LongHorizonsNeedLinearMemory) {
  // T = 4000 made the dense form allocate ~4 GB; the recursion needs a few MB.
  Ocp ocp(4000, 0.01);
  ocp.add_free_block(std::make_shared<SingleIntegratorDynamics>(2, 0.01, 2));
  QuadraticCostSpec s;
  s.state_indices = {0, 1};
  s.Q = Mat::Identity(2, 2);
  s.Q_terminal = Mat::Identity(2, 2);
  s.reference = (Vec(2) << 1, 1).finished();
  s.control_indices = {0, 1};
  s.R = Mat::Identity(2, 2);
  ocp.add_cost(std::make_shared<QuadraticCost>(s));
  ocp.add_constraint(std::make_shared<BoxConstraint>(true, std::vector<int>{0, 1}, Vec::Constant(2, -0.1),
                                                     Vec::Constant(2, 0.1), "bound"));
  Trajectory t;
  t.U = Mat::Constant(2, 4000, 0.1);  // every upper bound active
  ocp.rollout(t.U, t.X);
  const Stationarity st = stationarity(ocp, t);
  EXPECT_EQ(st.active_rows, 8000);
  EXPECT_TRUE(std::isfinite(st.relative));
}

namespace {

// c = N u <= 0 on a 2-D control: three rows, so they are dependent.
class ThreeLinearRows final : public ConstraintTerm {
 public:
  explicit ThreeLinearRows(Mat N) : N_(std::move(N)) {}
  int dim() const override { return 3; }
  ConstraintKind kind() const override { return ConstraintKind::Inequality; }
  bool on_controls() const override { return true; }
  void evaluate(const CVecRef&, const CVecRef& u, VecRef c) const override { c = N_ * u; }
  void jacobian(const CVecRef&, const CVecRef&, MatRef cx, MatRef cu) const override {
    cx.setZero();
    cu = N_;
  }
  std::string describe() const override { return "three linear rows"; }

 private:
  Mat N_;
};

}  // namespace

// A KKT point whose active rows are dependent (three rows on a 2-D control, as when several
// neighbours press on an agent at the same step): the multipliers (11, 0, 6) >= 0 balance the
// gradient exactly, but the least-squares fit's minimum-norm multipliers are (0.18, -0.35,
// -0.28), and dropping the negative rows leaves row 1 alone, 0.95 of the gradient unexplained
// (a case found with SciPy's nnls; the circle swap at N = 64 had four agents so, at relative
// residuals up to 0.24). The non-negative fit finds multipliers that explain it.
TEST(Stationarity, DependentActiveRowsGetNonNegativeMultipliersThatFit) {
  Ocp ocp(1, 0.1);
  ocp.add_free_block(std::make_shared<SingleIntegratorDynamics>(2, 0.1, 2));
  ocp.set_initial_state(Vec::Zero(2));
  QuadraticCostSpec cost;
  cost.state_indices = {0, 1};
  cost.Q_terminal = 10.0 * Mat::Identity(2, 2);
  cost.reference = (Mat(2, 1) << 1.5, -0.5).finished();  // dJ/du at u = 0: (-1.5, 0.5)
  ocp.add_cost(std::make_shared<QuadraticCost>(cost));
  Mat N(3, 2);
  N << 1.5, 0.5, -1.5, 2.5, -2.5, -1.0;
  ocp.add_constraint(std::make_shared<ThreeLinearRows>(N));
  Trajectory t;
  t.U = Mat::Zero(2, 1);
  ocp.rollout(t.U, t.X);
  const Stationarity s = stationarity(ocp, t);
  EXPECT_EQ(s.active_rows, 3);
  EXPECT_LT(s.relative, 1e-9);
  const Mat& nu = s.multipliers.at(0);
  EXPECT_GE(nu.minCoeff(), 0.0);
  // The multipliers are what balances the gradient: N' nu = (1.5, -0.5).
  EXPECT_LT((N.transpose() * nu.col(0) - Eigen::Vector2d(1.5, -0.5)).cwiseAbs().maxCoeff(), 1e-9);
  // Off the optimum (u = (-0.01, 0): rows 2 and 3 violated, row 1 slack) no non-negative
  // multipliers balance the gradient.
  Trajectory off = t;
  off.U(0, 0) = -1e-2;
  ocp.rollout(off.U, off.X);
  EXPECT_GT(stationarity(ocp, off).relative, 1e-4);
}
