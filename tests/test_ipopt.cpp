// The IPOPT backend: its transcription's derivatives against finite differences, and its
// answers against the ALTRO-style solver and the Nash certificate on every example; the
// complementarity problem's NLP (mcp_nlp.hpp) against finite differences.
#include <gtest/gtest.h>

#include <cstdio>

#include <random>

#include "gameplan/equilibrium.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/model/constraints.hpp"
#include "gameplan/model/costs.hpp"
#include "gameplan/model/dynamics.hpp"
#include "gameplan/solvers/ipopt.hpp"
#include "solvers/ipopt_transcription.hpp"
#include "solvers/mcp_nlp.hpp"

using namespace gameplan;

namespace {

std::string example(const std::string& name) { return std::string(GAMEPLAN_EXAMPLES_DIR) + "/" + name; }

// Gradient, constraint Jacobian and Lagrangian Hessian of the transcription at a random point,
// against central differences of the values (and of the analytic first derivatives). soft: every
// constraint term soft (slack variables, the rod's equality with two a row).
void check_transcription(const std::string& file, unsigned seed, bool soft = false) {
  const Scenario sc = load_scenario(example(file));
  Ocp ocp = make_potential_ocp(sc.game, analyze_potential(sc.game));
  if (soft)
    for (size_t t = 0; t < ocp.constraints().size(); ++t) ocp.set_soft(t, 3.0 + static_cast<double>(t));
  Ipopt::SmartPtr<detail::Transcription> nlp = new detail::Transcription(ocp);
  Ipopt::Index n, m, nj, nh;
  Ipopt::TNLP::IndexStyleEnum style;
  ASSERT_TRUE(nlp->get_nlp_info(n, m, nj, nh, style));
  const int trajectory_variables = ocp.horizon() * (ocp.state_dim() + ocp.control_dim());
  EXPECT_EQ(n - trajectory_variables, nlp->slack_variables());
  EXPECT_EQ(nlp->slack_variables() > 0, soft && ocp.has_constraints()) << file;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  // Near a rollout of small controls, so that the points are meaningful (distances not ~0).
  Trajectory t;
  t.U = Mat::Zero(ocp.control_dim(), ocp.horizon());
  for (int k = 0; k < t.U.cols(); ++k)
    for (int r = 0; r < t.U.rows(); ++r) t.U(r, k) = 0.3 * n01(rng);
  ocp.rollout(t.U, t.X);
  std::vector<double> z(static_cast<size_t>(n)), lambda(static_cast<size_t>(m));
  const int stride = ocp.state_dim() + ocp.control_dim();
  for (int k = 0; k < ocp.horizon(); ++k) {
    for (int r = 0; r < ocp.control_dim(); ++r) z[static_cast<size_t>(k * stride + r)] = t.U(r, k);
    for (int r = 0; r < ocp.state_dim(); ++r)
      z[static_cast<size_t>(k * stride + ocp.control_dim() + r)] = t.X(r, k + 1) + 0.01 * n01(rng);
  }
  for (int v = trajectory_variables; v < n; ++v) z[static_cast<size_t>(v)] = 0.1 + std::abs(n01(rng));
  for (auto& l : lambda) l = n01(rng);
  const double sigma = 0.7;

  std::vector<double> grad(static_cast<size_t>(n)), g(static_cast<size_t>(m)), gp(static_cast<size_t>(m)),
      gm(static_cast<size_t>(m));
  std::vector<Ipopt::Index> jr(static_cast<size_t>(nj)), jc(static_cast<size_t>(nj)), hr(static_cast<size_t>(nh)),
      hc(static_cast<size_t>(nh));
  std::vector<double> jv(static_cast<size_t>(nj)), hv(static_cast<size_t>(nh));
  ASSERT_TRUE(nlp->eval_jac_g(n, z.data(), true, m, nj, jr.data(), jc.data(), nullptr));
  ASSERT_TRUE(nlp->eval_h(n, z.data(), true, sigma, m, lambda.data(), true, nh, hr.data(), hc.data(), nullptr));
  ASSERT_TRUE(nlp->eval_grad_f(n, z.data(), true, grad.data()));
  ASSERT_TRUE(nlp->eval_jac_g(n, z.data(), true, m, nj, nullptr, nullptr, jv.data()));
  ASSERT_TRUE(nlp->eval_h(n, z.data(), true, sigma, m, lambda.data(), true, nh, nullptr, nullptr, hv.data()));
  Mat J = Mat::Zero(m, n), H = Mat::Zero(n, n);
  for (size_t e = 0; e < jv.size(); ++e) J(jr[e], jc[e]) += jv[e];
  for (size_t e = 0; e < hv.size(); ++e) {
    EXPECT_GE(hr[e], hc[e]) << "Hessian entries must be in the lower triangle";
    H(hr[e], hc[e]) += hv[e];
    if (hr[e] != hc[e]) H(hc[e], hr[e]) += hv[e];
  }
  // The gradient of the Lagrangian sigma f + lambda' g, analytic, as a function of z.
  auto lagrangian_gradient = [&](std::vector<double> zz) {
    std::vector<double> gf(static_cast<size_t>(n)), jvv(static_cast<size_t>(nj));
    nlp->eval_grad_f(n, zz.data(), true, gf.data());
    nlp->eval_jac_g(n, zz.data(), true, m, nj, nullptr, nullptr, jvv.data());
    Vec out = sigma * Eigen::Map<Vec>(gf.data(), n);
    for (size_t e = 0; e < jvv.size(); ++e) out(jc[e]) += lambda[static_cast<size_t>(jr[e])] * jvv[e];
    return out;
  };
  const double h = 1e-6;
  double worst_grad = 0, worst_jac = 0, worst_hess = 0, hess_size = 1e-12;
  for (int c = 0; c < n; ++c) {
    std::vector<double> zp = z, zm = z;
    zp[static_cast<size_t>(c)] += h;
    zm[static_cast<size_t>(c)] -= h;
    double fp, fm;
    nlp->eval_f(n, zp.data(), true, fp);
    nlp->eval_f(n, zm.data(), true, fm);
    worst_grad = std::max(worst_grad, std::abs((fp - fm) / (2 * h) - grad[static_cast<size_t>(c)]));
    nlp->eval_g(n, zp.data(), true, m, gp.data());
    nlp->eval_g(n, zm.data(), true, m, gm.data());
    for (int r = 0; r < m; ++r)
      worst_jac = std::max(worst_jac, std::abs((gp[static_cast<size_t>(r)] - gm[static_cast<size_t>(r)]) / (2 * h) - J(r, c)));
    const Vec col = (lagrangian_gradient(zp) - lagrangian_gradient(zm)) / (2 * h);
    worst_hess = std::max(worst_hess, (col - H.col(c)).cwiseAbs().maxCoeff());
    hess_size = std::max(hess_size, H.col(c).cwiseAbs().maxCoeff());
  }
  const double grad_size = std::max(1.0, Eigen::Map<Vec>(grad.data(), n).cwiseAbs().maxCoeff());
  EXPECT_LT(worst_grad / grad_size, 1e-6) << file << ": gradient error " << worst_grad << " of " << grad_size;
  EXPECT_LT(worst_jac, 1e-6) << file;
  EXPECT_LT(worst_hess / hess_size, 1e-5) << file << ": Hessian error " << worst_hess << " of " << hess_size;
}

}  // namespace

// Every model the examples use: unicycles, cars with lanes, single integrators, the people's
// kinematic unicycles, distances, rods, boxes, speed norms and cylinders.
TEST(Ipopt, TranscriptionDerivativesMatchFiniteDifferences) {
  check_transcription("four_unicycles.yaml", 1);
  check_transcription("three_unicycles.yaml", 2);
  check_transcription("quadrotors_rod_humans.yaml", 3);
  check_transcription("rod_transport.yaml", 4);
  check_transcription("intersection.yaml", 5);
  check_transcription("quadrotors_rod_humans.yaml", 6, true);
}

// x_1 = u, J = u^2/2 + 50 (x_1 - 2)^2 (as Altro.ASoftConstraintIsAnExactPenalty): the soft
// x_1 <= 1 priced above its hard multiplier (99) holds exactly; priced at 50 it pays instead,
// x_1 = (200 - 50) / 101; beside a hard x_1 >= 1.5 IPOPT converges at 1.5 instead of failing.
TEST(Ipopt, ASoftConstraintIsAnExactPenaltyWithSlackVariables) {
  auto problem = [](bool floor) {
    Ocp ocp(1, 1.0);
    ocp.add_free_block(std::make_shared<SingleIntegratorDynamics>(1, 1.0, 1));
    QuadraticCostSpec s;
    s.state_indices = {0};
    s.Q = Mat::Zero(1, 1);
    s.Q_terminal = Mat::Constant(1, 1, 100.0);
    s.reference = Mat::Constant(1, 1, 2.0);
    s.control_indices = {0};
    s.R = Mat::Constant(1, 1, 1.0);
    ocp.add_cost(std::make_shared<QuadraticCost>(s));
    ocp.add_constraint(std::make_shared<BoxConstraint>(false, std::vector<int>{0}, Vec::Constant(1, -INFINITY),
                                                       Vec::Constant(1, 1.0), "soft wall"));
    if (floor)
      ocp.add_constraint(std::make_shared<BoxConstraint>(false, std::vector<int>{0}, Vec::Constant(1, 1.5),
                                                         Vec::Constant(1, INFINITY), "hard floor"));
    return ocp;
  };
  for (double price : {1000.0, 50.0}) {
    Ocp ocp = problem(false);
    ocp.set_soft(0, price);
    IpoptSolver s(ocp);
    EXPECT_EQ(s.num_variables(), 3);  // u_0, x_1 and the wall's slack
    Trajectory t;
    t.U = Mat::Zero(1, 1);
    const IpoptResult r = s.solve(t);
    EXPECT_EQ(r.status, SolveStatus::Converged) << "price " << price << ": " << r.ipopt_status;
    EXPECT_NEAR(t.X(0, 1), price > 99.0 ? 1.0 : 150.0 / 101.0, 1e-6) << "price " << price;
    EXPECT_EQ(r.max_violation, 0.0) << "a soft term is not a constraint";
    // A new price is read at the next solve (the slack stays a variable).
    ocp.set_soft(0, price > 99.0 ? 50.0 : 1000.0);
    t.U = Mat::Zero(1, 1);
    s.reset_multipliers();
    s.solve(t);
    EXPECT_NEAR(t.X(0, 1), price > 99.0 ? 150.0 / 101.0 : 1.0, 1e-6) << "price changed from " << price;
    // Hard again after the solver was built: its variables no longer match the problem.
    ocp.set_soft(0, 0.0);
    EXPECT_THROW(s.solve(t), std::logic_error);
  }
  Ocp ocp = problem(true);
  ocp.set_soft(0, 1000.0);
  IpoptSolver s(ocp);
  Trajectory t;
  t.U = Mat::Zero(1, 1);
  const IpoptResult r = s.solve(t);
  EXPECT_EQ(r.status, SolveStatus::Converged) << r.ipopt_status;
  EXPECT_NEAR(t.X(0, 1), 1.5, 1e-6);
  EXPECT_LE(r.max_violation, 1e-6);
}

// On every potential example IPOPT's answer is certified without a restart, and IPOPT started
// at the ALTRO-style solver's equilibrium stays there. From the same cold start the two usually
// find the same equilibrium, but not always: the crossing is symmetric and its tie is broken by
// round-off along IPOPT's 70-94 iterations (built for x86-64-v3, FMA, IPOPT ended at another
// certified equilibrium, potential 97.30 against 95.11): both are local equilibria.
TEST(Ipopt, ReachesTheAltroSolutionAndIsCertifiedOnEveryExample) {
  for (const std::string file : {"lq_game.yaml", "four_unicycles.yaml", "three_unicycles.yaml", "rod_transport.yaml",
                                 "intersection.yaml", "quadrotors_rod_humans.yaml"}) {
    const Scenario sc = load_scenario(example(file));
    EquilibriumOptions altro;
    altro.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
    altro.certificate.solver.inner.second_order_dynamics = sc.solve.second_order_dynamics;
    EquilibriumOptions ipopt = altro;
    ipopt.backend = OcpBackend::Ipopt;
    const EquilibriumResult a = solve_equilibrium(sc.game, altro);
    const EquilibriumResult b = solve_equilibrium(sc.game, ipopt);
    ASSERT_TRUE(a.ok()) << file << ": " << to_string(a.status) << ", "
                        << (a.certificate ? a.certificate->reason : "no certificate");
    EXPECT_EQ(b.solver, "ipopt");
    EXPECT_TRUE(b.ok()) << file << ": " << to_string(b.status) << ", "
                        << (b.certificate ? b.certificate->reason : "no certificate");
    EXPECT_EQ(b.restarts, 0) << file;
    if (std::abs(b.potential_value - a.potential_value) > 1e-6 * std::abs(a.potential_value))
      std::printf("%s: IPOPT from the cold start found another equilibrium (potential %.10g, ALTRO %.10g)\n",
                  file.c_str(), b.potential_value, a.potential_value);
    EXPECT_LE(b.max_violation, 1e-6) << file;
    // The same point, not only the same value (the three-unicycle game has mirror-image
    // equilibria of equal potential, and each solver may land on either): IPOPT started at
    // the ALTRO-style solution stays there.
    EquilibriumOptions from_altro = ipopt;
    from_altro.initial_controls = a.trajectory.U;
    from_altro.certify = false;
    const EquilibriumResult c = solve_equilibrium(sc.game, from_altro);
    const double scale = std::max(1.0, a.trajectory.X.cwiseAbs().maxCoeff());
    EXPECT_EQ(c.status, SolveStatus::Converged) << file;
    EXPECT_LT((c.trajectory.X - a.trajectory.X).cwiseAbs().maxCoeff(), 1e-4 * scale) << file;
    EXPECT_NEAR(c.potential_value, a.potential_value, 1e-6 * std::abs(a.potential_value)) << file;
  }
}

TEST(Ipopt, WarmStartFromItsSolutionTakesNoIterationsAndBudgetStopsIsFlagged) {
  const Scenario sc = load_scenario(example("four_unicycles.yaml"));
  const Ocp ocp = make_potential_ocp(sc.game, analyze_potential(sc.game));
  IpoptSolver s(ocp);
  Trajectory t;
  t.U = Mat::Constant(ocp.control_dim(), ocp.horizon(), 1e-3);
  const IpoptResult cold = s.solve(t);
  ASSERT_EQ(cold.status, SolveStatus::Converged) << cold.ipopt_status;
  EXPECT_FALSE(cold.warm_started);
  const IpoptResult warm = s.solve(t);
  EXPECT_TRUE(warm.warm_started);
  EXPECT_EQ(warm.status, SolveStatus::Converged);
  EXPECT_LE(warm.iterations, 3);  // from its own solution and multipliers (cold: ~70)
  EXPECT_NEAR(warm.cost, cold.cost, 1e-8 * cold.cost);

  IpoptOptions tiny;
  tiny.time_budget_ms = 1e-3;
  IpoptSolver hurried(ocp, tiny);
  Trajectory u;
  u.U = Mat::Constant(ocp.control_dim(), ocp.horizon(), 1e-3);
  const IpoptResult r = hurried.solve(u);
  EXPECT_EQ(r.status, SolveStatus::TimeLimit);
  EXPECT_TRUE(u.U.allFinite());
  EXPECT_EQ(u.X.cols(), ocp.horizon() + 1);
}

TEST(Ipopt, ScenarioAndOptionsRejectBadValues) {
  EXPECT_THROW(IpoptOptions{.tolerance = 0}.validate(), std::invalid_argument);
  IpoptOptions o;
  o.time_budget_ms = -1;
  EXPECT_THROW(o.validate(), std::invalid_argument);
  const std::string base = "horizon: 3\ndt: 0.1\nagents:\n  - {name: a, dynamics: {type: single_integrator, dimension: 2}, "
                           "initial_state: [0, 0], cost: {goal: [1, 0], Q: 1, R: 1}}\n";
  EXPECT_NO_THROW(parse_scenario(base + "solve: {backend: ipopt}\n", "t.yaml"));
  try {
    parse_scenario(base + "solve: {backend: snopt}\n", "t.yaml");
    FAIL() << "an unknown backend was accepted";
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("solve.backend"), std::string::npos) << e.what();
  }
}

// The MCP's NLP (every player's KKT conditions, mcp_nlp.hpp): the objective's gradient and the
// constraints' Jacobian at a random point (random controls' rollout, random dynamics and row
// multipliers) against central differences of the values (every third row multiplier's column,
// every 11th of the others, a different sample per scene); unicycles with
// distances, a rod (an equality), cars.
TEST(Ipopt, McpNlpDerivativesMatchFiniteDifferences) {
  int phase = 0;
  for (const char* file : {"three_unicycles.yaml", "rod_transport.yaml", "intersection.yaml"}) {
    ++phase;
    const Scenario sc = load_scenario(example(file));
    Ipopt::SmartPtr<detail::McpNlp> nlp = new detail::McpNlp(sc.game);
    Ipopt::Index n, m, nj, nh;
    Ipopt::TNLP::IndexStyleEnum style;
    ASSERT_TRUE(nlp->get_nlp_info(n, m, nj, nh, style));
    detail::GameKkt& q = nlp->kkt();
    std::mt19937 rng(17);
    std::normal_distribution<double> n01(0.0, 1.0);
    Mat U(q.nu, q.T);
    for (int i = 0; i < U.size(); ++i) U.data()[i] = 0.3 * n01(rng);
    Vec w = Vec::Zero(n);
    Vec z = Vec::Zero(q.stage_unknowns());
    q.from_controls(U, z);
    w.head(z.size()) = z;
    for (int k = 0; k < q.T; ++k)
      for (int p = 0; p < q.N; ++p)
        for (int i = 0; i < q.nx; ++i) w(q.mu(p, k) + i) = n01(rng);
    for (int i = static_cast<int>(z.size()); i < n; ++i) w(i) = 0.1 + std::abs(n01(rng));
    std::vector<Ipopt::Index> jr(static_cast<size_t>(nj)), jc(static_cast<size_t>(nj));
    std::vector<double> jv(static_cast<size_t>(nj));
    ASSERT_TRUE(nlp->eval_jac_g(n, w.data(), true, m, nj, jr.data(), jc.data(), nullptr));
    ASSERT_TRUE(nlp->eval_jac_g(n, w.data(), true, m, nj, nullptr, nullptr, jv.data()));
    Eigen::SparseMatrix<double> J(m, n);  // (repeated entries summed, as IPOPT does)
    std::vector<Eigen::Triplet<double>> entries;
    for (size_t e = 0; e < jv.size(); ++e) entries.emplace_back(jr[e], jc[e], jv[e]);
    J.setFromTriplets(entries.begin(), entries.end());
    Vec grad(n), gp(m), gm(m);
    ASSERT_TRUE(nlp->eval_grad_f(n, w.data(), true, grad.data()));
    double worst_jac = 0.0, worst_grad = 0.0;
    for (int j = 0; j < n; ++j) {
      if (j % (j < q.stage_unknowns() ? 11 : 3) != phase) continue;  // a sample of the columns
      const double h = 1e-6 * (1.0 + std::abs(w(j)));
      Vec wp = w, wm = w;
      wp(j) += h;
      wm(j) -= h;
      double fp = 0.0, fm = 0.0;
      ASSERT_TRUE(nlp->eval_g(n, wp.data(), true, m, gp.data()));
      ASSERT_TRUE(nlp->eval_f(n, wp.data(), false, fp));
      ASSERT_TRUE(nlp->eval_g(n, wm.data(), true, m, gm.data()));
      ASSERT_TRUE(nlp->eval_f(n, wm.data(), false, fm));
      const Vec column = J.col(j);
      const Vec fd = (gp - gm) / (2 * h);
      worst_jac = std::max(worst_jac, (fd - column).cwiseAbs().maxCoeff() / (1.0 + column.cwiseAbs().maxCoeff()));
      worst_grad = std::max(worst_grad, std::abs((fp - fm) / (2 * h) - grad(j)) / (1.0 + std::abs(grad(j))));
    }
    EXPECT_LT(worst_jac, 1e-5) << file;
    EXPECT_LT(worst_grad, 1e-5) << file;
  }
}
