#include "gameplan/equilibrium.hpp"

#include "gameplan/game/decompose.hpp"
#include "parallel.hpp"
#include "restart.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>

namespace gameplan {

bool EquilibriumResult::ok() const {
  return !solver.empty() && status == SolveStatus::Converged &&
         (!certificate || certificate->certified);
}

std::string initial_state_violations(const Game& g) {
  using K = SharedConstraint::Kind;
  std::ostringstream os;
  auto position = [&](int a) {
    const auto& ag = g.agents[static_cast<size_t>(a)];
    Vec p(static_cast<int>(ag.dynamics->position_indices().size()));
    for (int r = 0; r < p.size(); ++r) p(r) = ag.initial_state(ag.dynamics->position_indices()[static_cast<size_t>(r)]);
    return p;
  };
  for (const auto& c : g.constraints) {
    if (c.kind == K::MinDistance || c.kind == K::DistanceEquality) {
      const double d = (position(c.agents[0]) - position(c.agents[1])).norm();
      const bool bad = c.kind == K::MinDistance ? d < c.distance - 1e-9
                                                 : std::abs(d - c.distance) > 1e-6 * c.distance;
      if (bad)
        os << (os.tellp() > 0 ? "; " : "") << c.describe(g.agents) << ": the agents start "
           << d << " m apart, the constraint needs " << (c.kind == K::MinDistance ? ">= " : "= ")
           << c.distance << " m";
    } else if (c.kind == K::CylinderClearance) {
      const Vec a = position(c.agents[0]), b = position(c.agents[1]);
      const double dxy = (a.head(2) - b.head(2)).norm(), dz = std::abs(a(2) - b(2));
      if (dxy < c.distance - 1e-9 && dz < 0.5 * c.height - 1e-9)
        os << (os.tellp() > 0 ? "; " : "") << c.describe(g.agents) << ": " << g.agents[static_cast<size_t>(c.agents[0])].name
           << " starts inside the cylinder (" << dxy << " m from its axis, radius " << c.distance << " m)";
    } else if (c.kind == K::StateBounds) {
      const Vec& x = g.agents[static_cast<size_t>(c.agents[0])].initial_state;
      for (int r = 0; r < x.size(); ++r)
        if (x(r) < c.lower(r) || x(r) > c.upper(r))
          os << (os.tellp() > 0 ? "; " : "") << c.describe(g.agents) << ": initial state entry "
             << r << " = " << x(r) << " is outside [" << c.lower(r) << ", " << c.upper(r) << "]";
    }
  }
  return os.str();
}

namespace {

// The dense per-step blocks a joint potential solver keeps (A, B, K, cost Hessians): about
// (nx^2 + 3 nx nu + 2 nu^2) doubles per step, a few copies of each, for the agents it solves
// together (one interaction group, or the whole game).
constexpr double kMaxWorkspaceBytes = 4e9;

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

// One interaction group's own game and potential solver (see game/decompose.hpp).
struct GroupSolve {
  std::vector<int> members;
  Game game;
  std::unique_ptr<Ocp> ocp;
  std::unique_ptr<AltroSolver> solver;
  Trajectory traj;
  SolveStatus status = SolveStatus::MaxIterations;  // of its last solve
  bool solved = false;                              // in this round of solve_groups
};

// The groups' games and solvers; empty when a group's game is not a WCPDG by itself (then the
// game is solved whole).
std::vector<GroupSolve> group_solvers(const Game& game, const std::vector<std::vector<int>>& groups,
                                      const AltroOptions& options) {
  std::vector<GroupSolve> out;
  for (const auto& members : groups) {
    GroupSolve g;
    g.members = members;
    g.game = subgame(game, members);
    const PotentialAnalysis a = analyze_potential(g.game);
    if (!a.is_potential) return {};
    g.ocp = std::make_unique<Ocp>(make_potential_ocp(g.game, a));
    check_workspace(g.game);
    g.solver = std::make_unique<AltroSolver>(*g.ocp, options);
    out.push_back(std::move(g));
  }
  return out;
}

// Every agent's optimum alone into U, on threads (independent problems); the user waits for
// them, so their time and inner iterations count as the solve's. Returns how the start reads.
std::string solo_start(const Game& game, const AltroOptions& options, Mat& U, EquilibriumResult& res) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto uoff = game.control_offsets();
  std::vector<AltroResult> solo(game.agents.size());
  std::vector<Mat> controls(game.agents.size());
  detail::run_parallel(game.num_agents(), [&](int i) {
    controls[static_cast<size_t>(i)] = solo_optimum(game, i, options, &solo[static_cast<size_t>(i)]);
  });
  int converged = 0;
  for (size_t i = 0; i < game.agents.size(); ++i) {
    U.middleRows(uoff[i], controls[i].rows()) = controls[i];
    res.inner_iterations += solo[i].inner_iterations;
    converged += solo[i].status == SolveStatus::Converged;
  }
  res.solve_time_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!U.allFinite()) {  // a solo solve that blew up: start from zero instead
    U.setZero();
    return "zero controls (a solo optimum was not finite)";
  }
  return "every agent's solo optimum (" + std::to_string(converged) + " of " +
         std::to_string(game.num_agents()) + " converged)";
}

}  // namespace

std::string to_string(OcpBackend b) { return b == OcpBackend::Ipopt ? "ipopt" : "altro"; }

std::string to_string(EquilibriumMethod m) {
  switch (m) {
    case EquilibriumMethod::Auto: return "auto";
    case EquilibriumMethod::Potential: return "potential";
    case EquilibriumMethod::Algames: return "algames";
    case EquilibriumMethod::Mcp: return "mcp";
  }
  return "?";
}

std::string to_string(InitialGuess g) { return g == InitialGuess::Solo ? "solo" : "zero"; }
InitialGuess initial_guess_named(const std::string& name) {
  return name == "solo" ? InitialGuess::Solo : InitialGuess::Zero;
}

EquilibriumResult solve_equilibrium(const Game& game, const EquilibriumOptions& opt) {
  EquilibriumResult res;
  res.analysis = analyze_potential(game);
  bool direct = opt.method == EquilibriumMethod::Algames || opt.method == EquilibriumMethod::Mcp;
  const bool complementarity = opt.method == EquilibriumMethod::Mcp;
  if (opt.method == EquilibriumMethod::Potential) {
    res.method_reason = "potential (asked for)";
    if (!res.analysis.is_potential) return res;
  } else if (direct) {
    res.method_reason = to_string(opt.method) + " (asked for)";
  } else {
    direct = !res.analysis.is_potential;
    res.method_reason = direct ? "auto: the game is not a WCPDG, so the direct solver (algames)"
                               : "auto: the game is a WCPDG, so the potential (" +
                                     to_string(res.analysis.structure) + ")";
  }
  const std::string bad_start = initial_state_violations(game);
  if (!bad_start.empty()) throw std::invalid_argument("infeasible start: " + bad_start);

  Trajectory& t = res.trajectory;
  t.U = Mat::Zero(game.joint_control_dim(), game.horizon);
  if (opt.initial_controls.size() > 0) {
    if (opt.initial_controls.rows() != t.U.rows() || opt.initial_controls.cols() != t.U.cols() ||
        !opt.initial_controls.allFinite())
      throw std::invalid_argument("initial controls must be finite and " + std::to_string(t.U.rows()) +
                                  " x " + std::to_string(t.U.cols()) + " (joint controls x horizon)");
    t.U = opt.initial_controls;
    res.initial_guess = "the given initial controls (warm start)";
  } else {
    std::string start = "zero controls";
    if (opt.initial_guess == InitialGuess::Solo) start = solo_start(game, opt.solver, t.U, res);
    if (opt.perturbation > 0) {
      std::mt19937 rng(opt.seed);
      std::normal_distribution<double> n01(0.0, 1.0);
      for (int k = 0; k < t.U.cols(); ++k)
        for (int r = 0; r < t.U.rows(); ++r) t.U(r, k) += opt.perturbation * n01(rng);
      std::ostringstream os;
      os << start << " plus a seeded perturbation (std " << opt.perturbation << ", seed " << opt.seed
         << ") to break symmetric ties";
      res.initial_guess = os.str();
    } else {
      res.initial_guess = start;
    }
  }
  // One solver object for every attempt: the workspace is sized once. Without constraints the
  // ALTRO-style solver is plain iLQR (one outer iteration, no projection).
  std::optional<Ocp> ocp;
  std::unique_ptr<AltroSolver> potential;
  std::unique_ptr<IpoptSolver> ipopt;
  std::unique_ptr<AlgamesSolver> algames;
  std::unique_ptr<McpSolver> mcp;
  std::vector<GroupSolve> group_solves;
  if (complementarity) {
    mcp = std::make_unique<McpSolver>(game, opt.mcp);
    res.solver = "mcp";
  } else if (direct) {
    algames = std::make_unique<AlgamesSolver>(game, opt.algames);
    res.solver = "algames";
  } else {
    ocp.emplace(make_potential_ocp(game, res.analysis));
    if (opt.backend == OcpBackend::Ipopt) {
      ipopt = std::make_unique<IpoptSolver>(*ocp, opt.ipopt);
      res.solver = "ipopt";
    } else {
      res.solver = ocp->has_constraints() ? "altro" : "ilqr";
      // Interaction groups, guessed from the initial guess's rollout and the goals.
      if (opt.decompose && game.num_agents() > 1) {
        t.X = Mat::Zero(ocp->state_dim(), game.horizon + 1);
        ocp->rollout(t.U, t.X);
        const auto groups = interaction_groups(game, t, opt.decomposition_margin);
        if (groups.size() > 1) group_solves = group_solvers(game, groups, opt.solver);
        if (!group_solves.empty()) res.groups = groups;
      }
      // The joint solver only when the game is solved whole (its workspace is dense in the
      // joint state).
      if (group_solves.empty()) {
        check_workspace(game);
        potential = std::make_unique<AltroSolver>(*ocp, opt.solver);
      }
    }
  }
  std::vector<int> all_agents(static_cast<size_t>(game.num_agents()));
  std::iota(all_agents.begin(), all_agents.end(), 0);
  if (res.groups.empty()) res.groups = {all_agents};
  auto record = [&](SolveStatus status, int iterations, int inner, double ms, double value,
                    double violation) {
    res.status = status;
    res.iterations += iterations;
    res.inner_iterations += inner;
    res.solve_time_ms += ms;
    res.potential_value = value;
    res.max_violation = violation;
  };
  // The groups side by side, then the check that no two met; those that did are merged and
  // solved again from where they are (until none meet, or all are one group: the whole game).
  auto solve_groups = [&]() {
    int outer = 0, inner = 0;
    auto add = [&](const AltroResult& r) {
      outer += r.outer_iterations;
      inner += r.inner_iterations;
    };
    const auto t0 = std::chrono::steady_clock::now();
    size_t largest_group = 0;
    // After a best-response restart only the group whose agent moved has a new start; the
    // others are still at their converged solutions and keep them.
    for (GroupSolve& gs : group_solves) {
      const bool had = gs.status == SolveStatus::Converged && gs.traj.U.size() > 0;
      const Mat previous = had ? gs.traj.U : Mat();
      extract_group(game, gs.members, t, gs.traj);
      gs.solved = had && gs.traj.U == previous;
    }
    SolveStatus status = SolveStatus::Converged;
    while (true) {
      // The groups are independent problems: solved on threads, each by its own solver.
      std::vector<GroupSolve*> todo;  // their starts are in gs.traj
      for (GroupSolve& gs : group_solves)
        if (!gs.solved) todo.push_back(&gs);
      std::vector<AltroResult> results(todo.size());
      detail::run_parallel(static_cast<int>(todo.size()), [&](int n) {
        results[static_cast<size_t>(n)] = todo[static_cast<size_t>(n)]->solver->solve(todo[static_cast<size_t>(n)]->traj);
      });
      for (size_t n = 0; n < todo.size(); ++n) {
        insert_group(game, todo[n]->members, todo[n]->traj, t);
        add(results[n]);
        if (todo[n]->members.size() >= largest_group) {
          largest_group = todo[n]->members.size();
          res.linear_solve = results[n].linear_solve;
        }
        todo[n]->status = results[n].status;
        todo[n]->solved = true;
      }
      const auto contacts = cross_group_contacts(game, res.groups, t);
      if (contacts.empty()) {
        for (const GroupSolve& gs : group_solves)
          if (gs.status != SolveStatus::Converged) {
            status = gs.status;
            break;
          }
        break;
      }
      res.group_merges += static_cast<int>(contacts.size());
      res.groups = merge_groups(res.groups, contacts);
      // Keep the groups that did not change (solved); build the merged ones.
      std::vector<GroupSolve> next;
      for (const auto& members : res.groups) {
        auto same = std::find_if(group_solves.begin(), group_solves.end(),
                                 [&](const GroupSolve& gs) { return gs.members == members; });
        if (same != group_solves.end()) {
          next.push_back(std::move(*same));
          continue;
        }
        auto built = group_solvers(game, {members}, opt.solver);
        if (built.empty()) break;  // not a WCPDG alone (cannot happen: a subgame of one is one)
        extract_group(game, members, t, built.front().traj);
        next.push_back(std::move(built.front()));
      }
      if (next.size() != res.groups.size() || next.size() <= 1) {
        // One group: the whole game, by the joint solver.
        group_solves.clear();
        res.groups = {all_agents};
        check_workspace(game);
        potential = std::make_unique<AltroSolver>(*ocp, opt.solver);
        const AltroResult r = potential->solve(t);
        add(r);
        res.linear_solve = r.linear_solve;
        status = r.status;
        break;
      }
      group_solves = std::move(next);
    }
    // The whole game's constraints, those between groups included (no contact: satisfied).
    const double violation = ocp->max_violation(t);
    if (status == SolveStatus::Converged && !(violation <= opt.solver.constraint_tolerance))
      status = SolveStatus::ConstraintsNotSatisfied;
    // The time the user waited (the groups ran side by side), not the sum of their times.
    record(status, outer, inner,
           std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count(),
           ocp->total_cost(t), violation);
  };
  constexpr double kNoPotential = std::numeric_limits<double>::quiet_NaN();
  int reseeded_agents = 0;
  for (int attempt = 0;; ++attempt) {
    if (complementarity) {
      const McpResult r = mcp->solve(t);
      record(r.status, r.iterations, r.iterations, r.solve_time_ms, kNoPotential, r.max_violation);
    } else if (direct) {
      const AlgamesResult r = algames->solve(t);
      record(r.status, r.outer_iterations, r.inner_iterations, r.solve_time_ms, kNoPotential,
             r.max_violation);
    } else if (ipopt) {
      const IpoptResult r = ipopt->solve(t);
      record(r.status, r.iterations, r.iterations, r.solve_time_ms, r.cost, r.max_violation);
    } else if (!group_solves.empty()) {
      solve_groups();
    } else {
      const AltroResult r = potential->solve(t);
      res.linear_solve = r.linear_solve;
      record(r.status, ocp->has_constraints() ? r.outer_iterations : r.inner_iterations,
             r.inner_iterations, r.solve_time_ms, r.cost, r.max_violation);
    }
    if (!opt.certify) break;
    res.certificate = certify_groups(game, res.groups, t, opt.certificate);
    if (res.status != SolveStatus::Converged && res.certificate->certified) {
      // Best responses can fail to improve on a trajectory the solver never finished; a
      // non-converged answer is never passed off as an equilibrium.
      res.certificate->certified = false;
      res.certificate->reason = "the solver did not converge (" + to_string(res.status) + ")";
    }
    if (res.certificate->certified || res.status != SolveStatus::Converged ||
        attempt >= opt.max_restarts)
      break;
    // Restart from the best responses of the agents that gain (in a potential game each lowers
    // the potential; for the direct solver it is a new start nearer an equilibrium).
    const int reseeded = detail::reseed_gainers(game, ocp ? &*ocp : nullptr, *res.certificate, t);
    if (reseeded == 0) break;
    reseeded_agents += reseeded;
    ++res.restarts;
  }
  if (res.restarts > 0)
    res.initial_guess += "; restarted " + std::to_string(res.restarts) + " time(s) from the best responses of " +
                         std::to_string(reseeded_agents) + " agent(s) after the certificate found a gain";
  res.agent_costs = agent_costs(game, t);
  res.min_distance = min_pairwise_distance(game, t);
  for (int i = 0; i < game.num_agents(); ++i) {
    const Agent& a = game.agents[static_cast<size_t>(i)];
    const auto& pos = a.dynamics->position_indices();
    double d = std::nan("");
    if (has_goal_position(a)) {
      const Trajectory own = agent_trajectory(game, t, i);
      const Vec goal = a.cost.reference.col(a.cost.reference.cols() - 1);
      double s = 0.0;
      for (int p : pos) s += std::pow(own.X(p, own.X.cols() - 1) - goal(p), 2);
      d = std::sqrt(s);
    }
    res.goal_distances.push_back(d);
  }
  return res;
}

}  // namespace gameplan
