#pragma once
// The potential game solved group by group (game/decompose.hpp): the interaction groups side by
// side on threads, each by its own solver, then the check that no two groups met; those that did
// are merged and solved again from where they are, until none meet, or all are one group (then
// the whole game by one joint solver). The answer is the whole game's.
#include <memory>
#include <vector>

#include "gameplan/game/game.hpp"
#include "gameplan/ocp/ocp.hpp"
#include "gameplan/process_group.hpp"
#include "gameplan/solvers/altro.hpp"

namespace gameplan::detail {

/// Throws std::invalid_argument, with what to change, when the potential solver's dense
/// workspace for the agents of `g` solved together would pass its bound (about 4 GB).
void check_workspace(const Game& g);

/// What one solve of the groups did (times: the wall clock the user waited, the groups running
/// side by side).
struct GroupedSolveResult {
  SolveStatus status = SolveStatus::MaxIterations;
  int outer_iterations = 0;
  int inner_iterations = 0;
  int merges = 0;               // contacts between groups that made the solver merge them
  double solve_time_ms = 0.0;
  LinearSolveStats linear_solve;  // the largest group's last inner solve
  StepStats steps;                // every group's
  double stationarity = 0.0;      // the largest of the groups' last relative stationarity
  bool roundoff_limited = false;  // some group's last inner solve ended at the cost's round-off
};

class GroupedPotentialSolver {
 public:
  /// `whole` is the potential problem of the whole game (the contact check, the joint solve when
  /// the groups become one). Throws like check_workspace for a group too large. With
  /// `processes` (not null) every process of the group runs this solve and each solves its share
  /// of the groups (see ProcessGroup); the answer is the one process's.
  GroupedPotentialSolver(const Game& game, const Ocp& whole, const std::vector<std::vector<int>>& groups,
                         const AltroOptions& options, const ProcessGroup* processes = nullptr);
  ~GroupedPotentialSolver();
  /// Whether every group's game is a WCPDG by itself (else nothing can be solved apart).
  bool usable() const { return !groups_.empty(); }
  /// Solves from t.U (the joint controls); t holds the joint answer on return.
  GroupedSolveResult solve(Trajectory& t);
  /// The groups as they are now (merged ones included; one group: the whole game).
  const std::vector<std::vector<int>>& groups() const { return members_; }
  /// The whole game's joint solver once the groups have become one (null before).
  AltroSolver* joint() const { return joint_.get(); }

 private:
  struct Group;
  /// Solves the groups not yet solved in this round (on threads) and writes them into t;
  /// r.linear_solve is the largest group's so far (`largest` members).
  void solve_pending(Trajectory& t, GroupedSolveResult& r, size_t& largest);
  /// Merges the groups that met in t; false when nothing met.
  bool merge_met(const Trajectory& t, GroupedSolveResult& r);
  void solve_whole(Trajectory& t, GroupedSolveResult& r);

  const Game& game_;
  const Ocp& whole_;
  AltroOptions options_;
  const ProcessGroup* processes_;
  int next_id_ = 0;  // each group built gets the next: which process solves it, for its life
  std::vector<Group> groups_;
  std::vector<std::vector<int>> members_;
  std::unique_ptr<AltroSolver> joint_;  // once the groups are one
};

}  // namespace gameplan::detail
