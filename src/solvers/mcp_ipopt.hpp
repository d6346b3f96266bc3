#pragma once
// Internal: the game's mixed complementarity problem (mcp.hpp) handed to IPOPT as an NLP, the
// way a user of do-mpc/CasADi would pose every player's KKT conditions for it:
//   variables  w = (z, lambda): every stage's controls, states and players' dynamics
//              multipliers (game_kkt.hpp), and one shared multiplier per constraint row;
//   equalities every player's stationarity (with lambda' grad c for the rows it is in) and the
//              dynamics, G(z, lambda) = 0;
//   bounds     c(z) <= 0 and lambda >= 0 on the inequality rows (c = 0 on the equalities);
//   objective  sum_i lambda_i (-c_i(z)) >= 0: the complementarity as a penalty (the MPCC's
//              penalty form, Leyffer, Lopez-Calva & Nocedal 2006), zero exactly at a solution.
// The constraints' Jacobian is exact (the stage blocks of game_kkt.hpp, the rows' curvature
// weighted by lambda); their Hessian would need the models' third derivatives, so IPOPT runs
// with its limited-memory (L-BFGS) Hessian. Converged means the MCP's own residual (as
// mcp_stagewise.hpp measures it) is within the tolerance at IPOPT's last iterate.
#include <memory>
#include <vector>

#include "gameplan/solvers/mcp.hpp"

namespace gameplan::detail {

class IpoptMcp {
 public:
  IpoptMcp(const Game& g, const McpOptions& options);
  ~IpoptMcp();
  IpoptMcp(const IpoptMcp&) = delete;
  IpoptMcp& operator=(const IpoptMcp&) = delete;
  McpResult solve(Trajectory& joint);
  /// The next solve starts its multipliers from a crash start's per-player estimates (as
  /// StagewiseMcp::seed_multipliers), not from zero.
  void seed_multipliers(const std::vector<std::vector<Mat>>& per_player);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gameplan::detail
