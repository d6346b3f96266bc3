#pragma once
// Internal: the rows of the game's mixed complementarity problem (mcp.hpp): every shared
// constraint term at every step where it acts, with one multiplier per row that all the
// players in the term share. Both of the MCP's forms read them: the stage-wise Newton methods
// (mcp_stagewise.hpp) and the NLP handed to IPOPT (mcp_ipopt.hpp).
#include <vector>

#include "game_kkt.hpp"

namespace gameplan::detail {

class McpRows {
 public:
  // One shared constraint term at one step: rows offset .. offset + dim of c and lambda.
  struct Block {
    int term, k, offset, dim;
    std::vector<int> players;         // the agents in the constraint (their conditions carry it)
    std::vector<int> curved;          // state entries of its curvature
    std::vector<int> control_curved;  // control entries of its curvature
    int player = -1, player_term = -1;  // the same term in one of its players' own problems
  };
  McpRows(const Game& g, const GameKkt& q);
  /// c, Cx, Cu of every block at z.
  void evaluate(const GameKkt& q, const Vec& z);
  /// Fz += every player's lambda' grad c over the rows it is in (Cx, Cu from evaluate).
  void add_multiplier_terms(const GameKkt& q, const Vec& lambda, Vec& Fz) const;
  /// d(lambda' grad c)/d(x, u) of block b at z into the stage blocks of each player in it: the
  /// row's state curvature into Qxx^p, its control curvature into p's rows of Quu.
  void add_curvature(GameKkt& q, const Vec& z, const Vec& lambda, const Block& b);
  /// The MCP's own residual (the natural map) at the evaluated point: max of |Fz| (every
  /// player's stationarity and the dynamics), |min(-c, lambda)| on the inequalities and |c| on
  /// the equalities; NaN when any is.
  double natural_residual(const Vec& Fz, const Vec& lambda) const;
  /// The rows' multipliers from per-player estimates ([p][i] for player p's i-th constraint
  /// term, as AlgamesSolver::multiplier_estimates() gives them); rows no player owns get 0.
  void gather(const std::vector<std::vector<Mat>>& per_player, Vec& lambda) const;

  std::vector<Block> blocks;
  std::vector<char> equality;  // per row
  int count = 0;               // rows
  int max_dim = 1;             // the largest block
  Vec c;
  Mat Cx, Cu;  // count x nx, count x nu

 private:
  Mat H_, Hu_;  // one block's curvature (add_curvature)
};

}  // namespace gameplan::detail
