#pragma once
// Small games built in code for the tests.
#include <cmath>
#include <random>

#include "gameplan/game/game.hpp"

namespace gameplan::test {

/// N planar single integrators on a circle, heading across, with proximity coefficients C
/// (C(i,j) = c^ij; pairs with C(i,j) == 0 and C(j,i) == 0 do not interact).
inline Game integrator_game(const Mat& C, int horizon = 20, double d_m = 1.5) {
  const int N = static_cast<int>(C.rows());
  Game g;
  g.name = "integrators";
  g.horizon = horizon;
  g.dt = 0.1;
  for (int i = 0; i < N; ++i) {
    const double a = 2 * M_PI * i / N;
    Agent ag;
    ag.name = "a";
    ag.name += std::to_string(i);  // (operator+ here trips a GCC 12 -Wrestrict false positive)
    ag.dynamics = std::make_shared<SingleIntegratorDynamics>(2, g.dt, 2);
    ag.initial_state = Vec(2);
    ag.initial_state << 2 * std::cos(a), 2 * std::sin(a);
    ag.cost.Q = 0.1 * Mat::Identity(2, 2);
    ag.cost.R = Mat::Identity(2, 2);
    ag.cost.Q_terminal = 20 * Mat::Identity(2, 2);
    ag.cost.reference = -ag.initial_state;
    g.agents.push_back(ag);
  }
  for (int i = 0; i < N; ++i)
    for (int j = i + 1; j < N; ++j) {
      if (C(i, j) == 0 && C(j, i) == 0) continue;
      Interaction in;
      in.i = i;
      in.j = j;
      in.d_m = d_m;
      in.c_ij.assign(static_cast<size_t>(horizon + 1), C(i, j));
      in.c_ji.assign(static_cast<size_t>(horizon + 1), C(j, i));
      g.interactions.push_back(in);
    }
  return g;
}

/// A random N-player LQ game with separable dynamics that is a weighted potential game with
/// the given weights: agent i's block-rows of Q^i are w^i times the potential's.
inline Game random_potential_lq_game(int N, const Vec& w, unsigned seed, int horizon = 15) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_int_distribution<int> dims(1, 3);
  Game g;
  g.name = "random LQ";
  g.horizon = horizon;
  g.dt = 0.1;
  std::vector<int> nx;
  for (int i = 0; i < N; ++i) {
    const int n = dims(rng) + 1, m = dims(rng);
    Mat A(n, n), B(n, m);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) A(r, c) = 0.5 * n01(rng) + (r == c ? 0.5 : 0.0);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < m; ++c) B(r, c) = n01(rng);
    Agent ag;
    ag.name = "p";
    ag.name += std::to_string(i);  // (operator+ here trips a GCC 12 -Wrestrict false positive)
    ag.dynamics = std::make_shared<LinearDynamics>(A, B);
    ag.initial_state = Vec(n);
    for (int r = 0; r < n; ++r) ag.initial_state(r) = n01(rng);
    Mat R(m, m);
    for (int r = 0; r < m; ++r)
      for (int c = 0; c < m; ++c) R(r, c) = 0.3 * n01(rng);
    ag.cost.R = R * R.transpose() + Mat::Identity(m, m);
    g.agents.push_back(ag);
    nx.push_back(n);
  }
  const int n = g.joint_state_dim();
  auto random_psd = [&](int size) {
    Mat M(size, size);
    for (int r = 0; r < size; ++r)
      for (int c = 0; c < size; ++c) M(r, c) = n01(rng);
    return Mat(M * M.transpose() / size + 0.1 * Mat::Identity(size, size));
  };
  const Mat P = random_psd(n), Pf = random_psd(n);
  const auto off = g.state_offsets();
  for (int i = 0; i < N; ++i) {
    // Q^i: its own block-rows are w^i P; the rest is an arbitrary symmetric matrix.
    auto build = [&](const Mat& Pot) {
      Mat Q = random_psd(n) * 0.5;
      const int o = off[static_cast<size_t>(i)], ni = nx[static_cast<size_t>(i)];
      Q.middleRows(o, ni) = w(i) * Pot.middleRows(o, ni);
      Q.middleCols(o, ni) = w(i) * Pot.middleCols(o, ni);
      return Q;
    };
    g.joint_costs.push_back({i, build(P), build(Pf)});
  }
  return g;
}

}  // namespace gameplan::test
