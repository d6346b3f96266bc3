#include "gameplan/equilibrium.hpp"

#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

namespace gameplan {

bool EquilibriumResult::ok() const {
  return analysis.is_potential && status == SolveStatus::Converged &&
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

EquilibriumResult solve_equilibrium(const Game& game, const EquilibriumOptions& opt) {
  EquilibriumResult res;
  res.analysis = analyze_potential(game);
  if (!res.analysis.is_potential) return res;
  const std::string bad_start = initial_state_violations(game);
  if (!bad_start.empty()) throw std::invalid_argument("infeasible start: " + bad_start);

  const Ocp ocp = make_potential_ocp(game, res.analysis);
  Trajectory& t = res.trajectory;
  t.U = Mat::Zero(ocp.control_dim(), ocp.horizon());
  if (opt.perturbation > 0) {
    std::mt19937 rng(opt.seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    for (int k = 0; k < t.U.cols(); ++k)
      for (int r = 0; r < t.U.rows(); ++r) t.U(r, k) = opt.perturbation * n01(rng);
    std::ostringstream os;
    os << "zero controls plus a seeded perturbation (std " << opt.perturbation << ", seed "
       << opt.seed << ") to break symmetric ties";
    res.initial_guess = os.str();
  } else {
    res.initial_guess = "zero controls";
  }
  // One solver object for every attempt: the workspace is sized once. Without constraints the
  // ALTRO-style solver is plain iLQR (one outer iteration, no projection).
  AltroSolver solver(ocp, opt.solver);
  const bool constrained = ocp.has_constraints();
  res.solver = constrained ? "altro" : "ilqr";
  for (int attempt = 0;; ++attempt) {
    const AltroResult r = solver.solve(t);
    res.status = r.status;
    res.iterations += constrained ? r.outer_iterations : r.inner_iterations;
    res.inner_iterations += r.inner_iterations;
    res.solve_time_ms += r.solve_time_ms;
    res.potential_value = r.cost;
    res.max_violation = r.max_violation;
    if (!opt.certify) break;
    res.certificate = certify(game, t, opt.certificate);
    if (res.status != SolveStatus::Converged && res.certificate->certified) {
      // Best responses can fail to improve on a trajectory the solver never finished; a
      // non-converged answer is never passed off as an equilibrium.
      res.certificate->certified = false;
      res.certificate->reason = "the solver did not converge (" + to_string(res.status) + ")";
    }
    if (res.certificate->certified || res.status != SolveStatus::Converged ||
        attempt >= opt.max_restarts)
      break;
    // Restart from the best response of the agent that gains most (it lowers the potential).
    const AgentCertificate* best = nullptr;
    for (const auto& ac : res.certificate->agents)
      if (ac.best_response_controls.size() && (!best || ac.relative_improvement > best->relative_improvement))
        best = &ac;
    if (!best) break;
    const auto uoff = game.control_offsets();
    for (int i = 0; i < game.num_agents(); ++i)
      if (game.agents[static_cast<size_t>(i)].name == best->agent)
        t.U.middleRows(uoff[static_cast<size_t>(i)], best->best_response_controls.rows()) =
            best->best_response_controls;
    ++res.restarts;
  }
  if (res.restarts > 0)
    res.initial_guess += "; restarted " + std::to_string(res.restarts) +
                         " time(s) from an agent's best response after the certificate found a gain";
  res.agent_costs = agent_costs(game, t);
  res.min_distance = min_pairwise_distance(game, t);
  for (int i = 0; i < game.num_agents(); ++i) {
    const Agent& a = game.agents[static_cast<size_t>(i)];
    const auto& pos = a.dynamics->position_indices();
    double d = std::nan("");
    // Only where the cost pulls the position to its reference: a lane-following car with a
    // speed reference has no goal position.
    bool weighted = false;
    for (int p : pos)
      for (const Mat* M : {&a.cost.Q, &a.cost.Q_terminal})
        weighted = weighted || (M->size() && M->row(p).cwiseAbs().maxCoeff() > 0);
    if (!pos.empty() && a.cost.reference.size() && weighted) {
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
