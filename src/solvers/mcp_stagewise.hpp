#pragma once
// Internal: the game's mixed complementarity problem (mcp.hpp: every player's stationarity with
// its own dynamics multipliers, one shared multiplier per row of every shared constraint) solved
// along a homotopy in tau -> 0, with every Newton step taken stage by stage.
//
// Each row's complementarity is relaxed by tau, two ways (McpMethod):
//   smoothing (a path-following method, Chen-Harker-Kanzow-Smale): the smoothed
//     Fischer-Burmeister phi_tau(-c, lambda) = -c + lambda - sqrt(c^2 + lambda^2 + 2 tau) = 0,
//     whose zeros have -c > 0, lambda > 0, -c lambda = tau; iterates may be infeasible;
//   interior point (MixedComplementarityProblems.jl's way): a slack s, c + s = 0 and
//     s lambda = tau, with s, lambda > 0 kept by a fraction-to-the-boundary rule;
// an equality row is c - tau nu = 0 (a penalty that vanishes with tau). tau falls
// (Fiacco-McCormick: max(tol/10, min(0.2 tau, tau^1.5))) once the relaxed system is solved to
// 10 tau. In either form the Newton step of a row gives its multiplier as
// dlambda = sigma + rho dc with dc = c_x dx_k + c_u du_k and rho >= 0, so every row is
// eliminated at its own stage: rho grad c' grad c joins the Hessian of each player in the row,
// the players' conditions keep their stage structure, and game_newton.hpp's recursion (each
// player's curvature checked) gives the step. A backtracking line search on |F_tau|^2, and a
// shift of every player's Hessian when it fails.
#include <memory>
#include <vector>

#include "gameplan/solvers/mcp.hpp"
#include "game_kkt.hpp"
#include "game_newton.hpp"
#include "mcp_rows.hpp"

namespace gameplan::detail {

class StagewiseMcp {
 public:
  /// method: Smoothing, InteriorPoint, or Semismooth (tau = 0 throughout: plain
  /// Fischer-Burmeister, the primal regularisation of McpOptions and its local phase, a
  /// non-monotone line search).
  StagewiseMcp(const Game& g, const McpOptions& options, McpMethod method);
  McpResult solve(Trajectory& joint);
  /// The next solve starts its multipliers from these, the per-player estimates of a crash
  /// start (AlgamesSolver::multiplier_estimates(), built from the same game: [p][i] for player
  /// p's i-th constraint term), not from zero.
  void seed_multipliers(const std::vector<std::vector<Mat>>& per_player);

 private:
  void evaluate(const Vec& z);  // c, Cx, Cu of every block at z
  /// F_tau at (z, lambda, s) (after evaluate(z)): Fz, the rows' F1 (interior: c + s) and F2;
  /// returns |F_tau|^2.
  double residual(const Vec& z, const Vec& lambda, const Vec& s, double tau);
  /// The rows' rho and sigma, the condensed stage blocks, the step (dz, dl, ds).
  bool newton_step(double tau, double regularization, double proximal, GameNewtonStats& stats);
  void condense_block(const McpRows::Block& b);
  double max_step_to_boundary(double fraction) const;
  /// Backtracks along (dz, ds, dl) into the trial point: true at sufficient decrease of |F_tau|^2
  /// (`trial`) against `reference` (the non-monotone one); the evaluation is then the trial's.
  bool line_search(double tau, double reference, double merit, double& trial);
  void start(const Mat& U, double tau);  // z from the controls; slacks and multipliers
  double relaxed_residual() const;    // |F_tau|_inf

  McpOptions options_;
  bool interior_;  // the interior-point form
  bool homotopy_;  // tau -> 0 (else semismooth: tau = 0)
  GameKkt kkt_;
  GameNewton newton_;
  McpRows rows_;
  Vec rho_, sigma_, ds_, dl_;
  Mat CxR_, CuR_;  // rho-weighted rows of one block
  Vec z_, lambda_, s_, dz_, z_trial_, lambda_trial_, s_trial_;
  Vec Fz_, F1_, F2_, G_;
  std::vector<double> merits_;  // the line search's last merits (a ring)
  Vec seed_;                    // seed_multipliers()
  bool seeded_ = false;
};

}  // namespace gameplan::detail
