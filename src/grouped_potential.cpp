#include "grouped_potential.hpp"

#include <algorithm>
#include <chrono>
#include <numeric>
#include <stdexcept>
#include <string>

#include "gameplan/game/decompose.hpp"
#include "gameplan/game/potential.hpp"
#include "distributed.hpp"

namespace gameplan::detail {

namespace {

// The dense per-step blocks a joint potential solver keeps (A, B, K, cost Hessians): about
// (nx^2 + 3 nx nu + 2 nu^2) doubles per step, a few copies of each, for the agents it solves
// together (one interaction group, or the whole game).
constexpr double kMaxWorkspaceBytes = 4e9;

}  // namespace

void check_workspace(const Game& g) {
  const double nx = g.joint_state_dim(), nu = g.joint_control_dim();
  const double bytes = 8.0 * 4.0 * (g.horizon + 1.0) * (nx * nx + 3.0 * nx * nu + 2.0 * nu * nu);
  if (bytes > kMaxWorkspaceBytes)
    throw std::invalid_argument(
        "the potential solver would need about " + std::to_string(static_cast<long long>(bytes / 1e9)) +
        " GB for " + std::to_string(g.num_agents()) + " agents solved together (" +
        std::to_string(g.joint_state_dim()) + " joint states over " + std::to_string(g.horizon) +
        " steps); shorten the horizon, or split the scene into groups that do not meet");
}

// One interaction group's own game and potential solver.
struct GroupedPotentialSolver::Group {
  int id = 0;  // solved by process id mod size (the same one every round: its solver's state)
  std::vector<int> members;
  Game game;
  std::unique_ptr<Ocp> ocp;
  std::unique_ptr<AltroSolver> solver;
  Trajectory traj;
  SolveStatus status = SolveStatus::MaxIterations;  // of its last solve
  double stationarity = 0.0;                         // its relative stationarity then
  bool roundoff_limited = false;
  bool solved = false;                              // in this round
};

namespace {

// The group's game and solver; false when its game is not a WCPDG by itself.
template <class Group>
bool build_group(const Game& game, const std::vector<int>& members, const AltroOptions& options, Group& g) {
  g.members = members;
  g.game = subgame(game, members);
  const PotentialAnalysis a = analyze_potential(g.game);
  if (!a.is_potential) return false;
  g.ocp = std::make_unique<Ocp>(make_potential_ocp(g.game, a));
  check_workspace(g.game);
  g.solver = std::make_unique<AltroSolver>(*g.ocp, options);
  return true;
}

}  // namespace

GroupedPotentialSolver::GroupedPotentialSolver(const Game& game, const Ocp& whole,
                                               const std::vector<std::vector<int>>& groups,
                                               const AltroOptions& options, const ProcessGroup* processes)
    : game_(game), whole_(whole), options_(options), processes_(processes), members_(groups) {
  for (const auto& m : groups) {
    Group g;
    g.id = next_id_++;
    if (!build_group(game, m, options, g)) {
      groups_.clear();
      return;
    }
    groups_.push_back(std::move(g));
  }
}

GroupedPotentialSolver::~GroupedPotentialSolver() = default;

GroupedSolveResult GroupedPotentialSolver::solve(Trajectory& t) {
  GroupedSolveResult r;
  const auto t0 = std::chrono::steady_clock::now();
  size_t largest = 0;  // members of the largest group solved: whose linear algebra is reported
  // After a best-response restart only the group whose agent moved has a new start; the
  // others are still at their converged solutions and keep them.
  for (Group& g : groups_) {
    const bool had = g.status == SolveStatus::Converged && g.traj.U.size() > 0;
    const Mat previous = had ? g.traj.U : Mat();
    extract_group(game_, g.members, t, g.traj);
    g.solved = had && g.traj.U == previous;
  }
  r.status = SolveStatus::Converged;
  while (true) {
    solve_pending(t, r, largest);
    if (!merge_met(t, r)) {
      for (const Group& g : groups_) {  // the first group that did not converge names the status
        r.stationarity = std::max(r.stationarity, g.stationarity);
        r.roundoff_limited = r.roundoff_limited || g.roundoff_limited;
        if (r.status == SolveStatus::Converged) r.status = g.status;
      }
      break;
    }
    if (joint_) {
      solve_whole(t, r);
      break;
    }
  }
  // The time the user waited (the groups ran side by side), not the sum of their times.
  r.solve_time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

void GroupedPotentialSolver::solve_pending(Trajectory& t, GroupedSolveResult& r, size_t& largest) {
  // The groups are independent problems: solved on threads, each by its own solver.
  std::vector<Group*> todo;  // their starts are in g.traj
  for (Group& g : groups_)
    if (!g.solved) todo.push_back(&g);
  std::vector<AltroResult> results(todo.size());
  run_distributed(
      processes_, static_cast<int>(todo.size()), [&](int n) { return todo[static_cast<size_t>(n)]->id; },
      [&](int n) { results[static_cast<size_t>(n)] = todo[static_cast<size_t>(n)]->solver->solve(todo[static_cast<size_t>(n)]->traj); },
      [&](int n, ByteWriter& w) {
        put_result(w, results[static_cast<size_t>(n)]);
        w.put(todo[static_cast<size_t>(n)]->traj.X);
        w.put(todo[static_cast<size_t>(n)]->traj.U);
      },
      [&](int n, ByteReader& r) {
        results[static_cast<size_t>(n)] = get_result(r);
        todo[static_cast<size_t>(n)]->traj.X = r.matrix();
        todo[static_cast<size_t>(n)]->traj.U = r.matrix();
      });
  for (size_t n = 0; n < todo.size(); ++n) {
    insert_group(game_, todo[n]->members, todo[n]->traj, t);
    r.outer_iterations += results[n].outer_iterations;
    r.inner_iterations += results[n].inner_iterations;
    r.steps.add(results[n].steps);
    if (todo[n]->members.size() >= largest) {
      largest = todo[n]->members.size();
      r.linear_solve = results[n].linear_solve;
    }
    todo[n]->status = results[n].status;
    todo[n]->stationarity = results[n].gradient_norm;
    todo[n]->roundoff_limited = results[n].roundoff_limited;
    todo[n]->solved = true;
  }
}

bool GroupedPotentialSolver::merge_met(const Trajectory& t, GroupedSolveResult& r) {
  const auto contacts = cross_group_contacts(game_, members_, t);
  if (contacts.empty()) return false;
  r.merges += static_cast<int>(contacts.size());
  members_ = merge_groups(members_, contacts);
  // Keep the groups that did not change (solved); build the merged ones.
  std::vector<Group> next;
  for (const auto& members : members_) {
    auto same = std::find_if(groups_.begin(), groups_.end(), [&](const Group& g) { return g.members == members; });
    if (same != groups_.end()) {
      next.push_back(std::move(*same));
      continue;
    }
    Group built;
    built.id = next_id_++;
    if (!build_group(game_, members, options_, built)) break;  // cannot happen: a subgame of a WCPDG is one
    extract_group(game_, members, t, built.traj);
    next.push_back(std::move(built));
  }
  if (next.size() != members_.size() || next.size() <= 1) {
    // One group: the whole game, by the joint solver.
    groups_.clear();
    std::vector<int> all(static_cast<size_t>(game_.num_agents()));
    std::iota(all.begin(), all.end(), 0);
    members_ = {all};
    check_workspace(game_);
    joint_ = std::make_unique<AltroSolver>(whole_, options_);
    return true;
  }
  groups_ = std::move(next);
  return true;
}

void GroupedPotentialSolver::solve_whole(Trajectory& t, GroupedSolveResult& r) {
  const AltroResult a = joint_->solve(t);
  r.outer_iterations += a.outer_iterations;
  r.inner_iterations += a.inner_iterations;
  r.steps.add(a.steps);
  r.linear_solve = a.linear_solve;
  r.stationarity = a.gradient_norm;
  r.roundoff_limited = a.roundoff_limited;
  r.status = a.status;
}

}  // namespace gameplan::detail
