#include "gameplan/verify/lq_check.hpp"

#include <chrono>
#include <random>
#include <stdexcept>

#include "gameplan/games/lq_nash.hpp"

namespace gameplan {

Game paper_lq_game(int horizon) {
  Game g;
  g.name = "paper two-player LQ game";
  g.horizon = horizon;
  g.dt = 1.0;
  Mat A(2, 2), B(2, 1);
  A << 0, 1, -1, -1;
  B << 0, 1;
  Mat Q1(4, 4), Q2(4, 4);
  Q1 << 1, -1, 2, 0, -1, 5, -1, 1, 2, -1, 6, -2, 0, 1, -2, 4;
  Q2 << 1, -1, 2, 0, -1, 4, -1, 1, 2, -1, 6, 0, 0, 1, 0, 2;
  const double R[2] = {3.0, 2.0};
  const Vec x0[2] = {(Vec(2) << 3, 2).finished(), (Vec(2) << 4, 5).finished()};
  for (int i = 0; i < 2; ++i) {
    Agent a;
    a.name = "player" + std::to_string(i + 1);
    a.dynamics = std::make_shared<LinearDynamics>(A, B);
    a.initial_state = x0[i];
    a.cost.R = Mat::Constant(1, 1, R[i]);
    g.agents.push_back(a);
  }
  g.joint_costs.push_back({0, Q1, Q1});
  g.joint_costs.push_back({1, Q2, Q2});
  return g;
}

void LqCheckOptions::validate() const {
  if (samples < 1) throw std::invalid_argument("lq-check: samples must be >= 1");
  if (!(spread >= 0) || !std::isfinite(spread))
    throw std::invalid_argument("lq-check: spread must be a non-negative number");
}

LqCheckResult run_lq_check(const Game& game, const LqCheckOptions& opt) {
  opt.validate();
  const LqGame lq = lq_game_from(game);  // throws if not linear-quadratic
  LqCheckResult res;
  res.analysis = analyze_potential(game);
  if (!res.analysis.is_potential) return res;

  Game g = game;
  const Ocp potential_template = make_potential_ocp(g, res.analysis);
  const LqNashSolver nash(lq);
  const int n = g.joint_state_dim(), m = g.joint_control_dim(), T = g.horizon;
  Mat sumX_p = Mat::Zero(n, T + 1), sqX_p = sumX_p, sumX_n = sumX_p, sqX_n = sumX_p;
  Mat sumU_p = Mat::Zero(m, T), sqU_p = sumU_p, sumU_n = sumU_p, sqU_n = sumU_p;
  std::mt19937 rng(opt.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const Vec x0_nominal = g.joint_initial_state();
  Ocp ocp = potential_template;
  IlqrSolver ilqr(ocp);
  double t_pot = 0.0, t_nash = 0.0;
  for (int s = 0; s < opt.samples; ++s) {
    Vec x0 = x0_nominal;
    for (int r = 0; r < n; ++r) x0(r) += opt.spread * n01(rng);
    ocp.set_initial_state(x0);
    Trajectory pot;
    pot.U = Mat::Zero(m, T);
    const IlqrResult ir = ilqr.solve(pot);
    t_pot += ir.solve_time_ms;
    if (ir.status != SolveStatus::Converged) ++res.potential_not_converged;
    const auto t0 = std::chrono::steady_clock::now();
    const Trajectory ne = nash.solve(x0);
    t_nash += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    auto largest = [](const Mat& D) {
      return D.allFinite() ? D.cwiseAbs().maxCoeff() : std::numeric_limits<double>::quiet_NaN();
    };
    res.max_nash_residual = max_keep_nan(res.max_nash_residual, nash.last_relative_residual());
    res.max_state_difference = max_keep_nan(res.max_state_difference, largest(pot.X - ne.X));
    res.max_control_difference = max_keep_nan(res.max_control_difference, largest(pot.U - ne.U));
    sumX_p += pot.X;
    sqX_p += pot.X.cwiseAbs2();
    sumX_n += ne.X;
    sqX_n += ne.X.cwiseAbs2();
    sumU_p += pot.U;
    sqU_p += pot.U.cwiseAbs2();
    sumU_n += ne.U;
    sqU_n += ne.U.cwiseAbs2();
  }
  const double S = opt.samples;
  auto stats = [S](const Mat& sum, const Mat& sq, Mat& mean, Mat& sd) {
    mean = sum / S;
    sd = (sq / S - mean.cwiseAbs2()).cwiseMax(0.0).cwiseSqrt();
  };
  stats(sumX_p, sqX_p, res.potential_mean_X, res.potential_std_X);
  stats(sumX_n, sqX_n, res.nash_mean_X, res.nash_std_X);
  stats(sumU_p, sqU_p, res.potential_mean_U, res.potential_std_U);
  stats(sumU_n, sqU_n, res.nash_mean_U, res.nash_std_U);
  res.samples = opt.samples;
  res.mean_potential_solve_ms = t_pot / S;
  res.mean_nash_solve_ms = t_nash / S;
  return res;
}

}  // namespace gameplan
