#include "gameplan/equilibrium.hpp"

#include "gameplan/game/decompose.hpp"
#include "grouped_potential.hpp"
#include "distributed.hpp"
#include "restart.hpp"
#include "gameplan/search.hpp"
#include "search/starts.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <numeric>
#include <optional>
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

// The optima alone of the agents `who` (every agent when empty) into their rows of U, on
// threads (independent problems); the user waits for them, so their time and inner iterations
// count as the solve's. Returns how the start reads.
std::string solo_start(const Game& game, const AltroOptions& options, const std::vector<int>& who, Mat& U,
                       EquilibriumResult& res, const ProcessGroup* processes) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<int> agents = who;
  if (agents.empty()) {
    agents.resize(static_cast<size_t>(game.num_agents()));
    std::iota(agents.begin(), agents.end(), 0);
  }
  const auto uoff = game.control_offsets();
  const AltroOptions alone = detail::without_progress(options);  // the display follows the game's solve
  std::vector<AltroResult> solo(agents.size());
  std::vector<Mat> controls(agents.size());
  detail::run_distributed(
      processes, static_cast<int>(agents.size()),
      [&](int n) {
        controls[static_cast<size_t>(n)] = solo_optimum(game, agents[static_cast<size_t>(n)], alone, &solo[static_cast<size_t>(n)]);
      },
      [&](int n, detail::ByteWriter& w) {
        detail::put_result(w, solo[static_cast<size_t>(n)]);
        w.put(controls[static_cast<size_t>(n)]);
      },
      [&](int n, detail::ByteReader& r) {
        solo[static_cast<size_t>(n)] = detail::get_result(r);
        controls[static_cast<size_t>(n)] = r.matrix();
      });
  int converged = 0;
  for (size_t n = 0; n < agents.size(); ++n) {
    U.middleRows(uoff[static_cast<size_t>(agents[n])], controls[n].rows()) = controls[n];
    res.inner_iterations += solo[n].inner_iterations;
    res.start_inner_iterations += solo[n].inner_iterations;
    converged += solo[n].status == SolveStatus::Converged;
  }
  res.solve_time_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!U.allFinite()) {  // a solo solve that blew up: start from zero instead
    U.setZero();
    return "zero controls (a solo optimum was not finite)";
  }
  const std::string solved = std::to_string(converged) + " of " + std::to_string(agents.size()) + " converged";
  if (static_cast<int>(agents.size()) == game.num_agents()) return "every agent's solo optimum (" + solved + ")";
  return "the solo optima of the " + std::to_string(agents.size()) + " agents in interaction groups of " +
         std::to_string(kSoloStartGroup) + " or more (" + solved + "), zero controls for the other " +
         std::to_string(game.num_agents() - static_cast<int>(agents.size()));
}

// InitialGuess::Auto: the agents of the interaction groups (from zero controls and the straight
// paths to the goals) of kSoloStartGroup or more agents. The groups are the game's whether or not
// it is solved group by group: the same game starts the same way either way.
std::vector<int> crowded_agents(const Game& game, const Ocp& potential, const EquilibriumOptions& opt) {
  Trajectory zero;
  zero.U = Mat::Zero(potential.control_dim(), potential.horizon());
  zero.X = Mat::Zero(potential.state_dim(), potential.horizon() + 1);
  potential.rollout(zero.U, zero.X);
  const auto groups = interaction_groups(game, zero, opt.decomposition_margin);
  std::vector<int> crowded;
  for (const auto& g : groups)
    if (static_cast<int>(g.size()) >= kSoloStartGroup) crowded.insert(crowded.end(), g.begin(), g.end());
  std::sort(crowded.begin(), crowded.end());
  return crowded;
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

std::string to_string(InitialGuess g) {
  return g == InitialGuess::Solo ? "solo" : g == InitialGuess::Zero ? "zero" : "auto";
}
InitialGuess initial_guess_named(const std::string& name) {
  return name == "solo" ? InitialGuess::Solo : name == "zero" ? InitialGuess::Zero : InitialGuess::Auto;
}

namespace {

// Which solver runs and why (res.method_reason). False when the potential was asked for and
// the game is not a WCPDG: nothing is solved.
bool choose_method(const EquilibriumOptions& opt, EquilibriumResult& res, bool& direct, bool& complementarity) {
  direct = opt.method == EquilibriumMethod::Algames || opt.method == EquilibriumMethod::Mcp;
  complementarity = opt.method == EquilibriumMethod::Mcp;
  if (opt.method == EquilibriumMethod::Potential) {
    res.method_reason = "potential (asked for)";
    return res.analysis.is_potential;
  }
  if (direct) {
    res.method_reason = to_string(opt.method) + " (asked for)";
    return true;
  }
  direct = !res.analysis.is_potential;
  res.method_reason = direct ? "auto: the game is not a WCPDG, so the direct solver (algames)"
                             : "auto: the game is a WCPDG, so the potential (" + to_string(res.analysis.structure) + ")";
  return true;
}

// The start's controls into t.U (the given warm start, or the cold start with its seeded
// perturbation) and how it reads into res.initial_guess.
// `potential`: the potential problem, null when the direct solvers run (auto then starts from
// zero controls: the solo start was measured for the potential only).
void initial_controls(const Game& game, const EquilibriumOptions& opt, const Ocp* potential, Trajectory& t,
                      EquilibriumResult& res) {
  t.U = Mat::Zero(game.joint_control_dim(), game.horizon);
  if (opt.initial_controls.size() > 0) {
    if (opt.initial_controls.rows() != t.U.rows() || opt.initial_controls.cols() != t.U.cols() ||
        !opt.initial_controls.allFinite())
      throw std::invalid_argument("initial controls must be finite and " + std::to_string(t.U.rows()) +
                                  " x " + std::to_string(t.U.cols()) + " (joint controls x horizon)");
    t.U = opt.initial_controls;
    res.initial_guess = "the given initial controls (warm start)";
    return;
  }
  std::string start = "zero controls";
  if (opt.initial_guess == InitialGuess::Solo) {
    start = solo_start(game, opt.solver, {}, t.U, res, opt.processes);
  } else if (opt.initial_guess == InitialGuess::Auto && potential) {
    const std::vector<int> crowded = crowded_agents(game, *potential, opt);
    if (!crowded.empty()) start = solo_start(game, opt.solver, crowded, t.U, res, opt.processes);
  }
  if (opt.perturbation > 0) {
    detail::add_tie_breaking(opt, t.U);
    std::ostringstream os;
    os << start << " plus a seeded perturbation (std " << opt.perturbation << ", seed " << opt.seed
       << ") to break symmetric ties";
    res.initial_guess = os.str();
  } else {
    res.initial_guess = start;
  }
}

// One attempt's figures into the result (iterations and times add up over the restarts).
void record(EquilibriumResult& res, SolveStatus status, int iterations, int inner, double ms, double value,
            double violation) {
  res.status = status;
  res.iterations += iterations;
  res.inner_iterations += inner;
  res.solve_time_ms += ms;
  res.potential_value = value;
  res.max_violation = violation;
}

// The solvers of one solve_equilibrium call, built once: every attempt (the restarts) reuses
// their workspace.
struct Solvers {
  std::optional<Ocp> ocp;  // the potential problem (the potential methods)
  std::unique_ptr<AltroSolver> potential;
  std::unique_ptr<detail::GroupedPotentialSolver> grouped;
  std::unique_ptr<IpoptSolver> ipopt;
  std::unique_ptr<AlgamesSolver> algames;
  std::unique_ptr<McpSolver> mcp;
  /// The whole game's joint solver: its own, or the grouped one's once its groups became one.
  AltroSolver* joint() const { return potential ? potential.get() : grouped ? grouped->joint() : nullptr; }
};

// The solvers into s, whose potential problem (s.ocp) the caller built when the potential runs.
void build_solvers(Solvers& s, const Game& game, const EquilibriumOptions& opt, bool direct, bool complementarity,
                   Trajectory& t, EquilibriumResult& res) {
  if (complementarity) {
    s.mcp = std::make_unique<McpSolver>(game, opt.mcp);
    res.solver = "mcp";
    return;
  }
  if (direct) {
    s.algames = std::make_unique<AlgamesSolver>(game, opt.algames);
    res.solver = "algames";
    return;
  }
  if (opt.backend == OcpBackend::Ipopt) {
    s.ipopt = std::make_unique<IpoptSolver>(*s.ocp, opt.ipopt);
    res.solver = "ipopt";
    return;
  }
  // Without constraints the ALTRO-style solver is plain iLQR (one outer iteration, no projection).
  res.solver = s.ocp->has_constraints() ? "altro" : "ilqr";
  // Interaction groups, guessed from the initial guess's rollout and the goals.
  if (opt.decompose && game.num_agents() > 1) {
    t.X = Mat::Zero(s.ocp->state_dim(), game.horizon + 1);
    s.ocp->rollout(t.U, t.X);
    const auto groups = interaction_groups(game, t, opt.decomposition_margin);
    if (groups.size() > 1) {
      s.grouped = std::make_unique<detail::GroupedPotentialSolver>(game, *s.ocp, groups, opt.solver, opt.processes);
      if (!s.grouped->usable()) s.grouped.reset();
      else res.groups = groups;
    }
  }
  // The joint solver only when the game is solved whole (its workspace is dense in the joint state).
  if (!s.grouped) {
    detail::check_workspace(game);
    s.potential = std::make_unique<AltroSolver>(*s.ocp, opt.solver);
  }
}

// One solve from t with the solver chosen, its figures recorded.
void solve_once(Solvers& s, const EquilibriumOptions& opt, Trajectory& t, EquilibriumResult& res) {
  constexpr double kNoPotential = std::numeric_limits<double>::quiet_NaN();
  if (s.mcp) {
    const McpResult r = s.mcp->solve(t);
    record(res, r.status, r.iterations, r.iterations, r.solve_time_ms, kNoPotential, r.max_violation);
  } else if (s.algames) {
    const AlgamesResult r = s.algames->solve(t);
    record(res, r.status, r.outer_iterations, r.inner_iterations, r.solve_time_ms, kNoPotential, r.max_violation);
  } else if (s.ipopt) {
    const IpoptResult r = s.ipopt->solve(t);
    record(res, r.status, r.iterations, r.iterations, r.solve_time_ms, r.cost, r.max_violation);
  } else if (AltroSolver* joint = s.joint()) {
    const AltroResult r = joint->solve(t);
    res.linear_solve = r.linear_solve;
    res.steps.add(r.steps);
    res.stationarity = r.gradient_norm;
    res.roundoff_limited = r.roundoff_limited;
    record(res, r.status, s.ocp->has_constraints() ? r.outer_iterations : r.inner_iterations,
           r.inner_iterations, r.solve_time_ms, r.cost, r.max_violation);
  } else {
    const detail::GroupedSolveResult r = s.grouped->solve(t);
    res.groups = s.grouped->groups();
    res.group_merges += r.merges;
    res.linear_solve = r.linear_solve;
    res.steps.add(r.steps);
    res.stationarity = r.stationarity;
    res.roundoff_limited = r.roundoff_limited;
    // The whole game's constraints, those between groups included (no contact: satisfied).
    const double violation = s.ocp->max_violation(t);
    SolveStatus status = r.status;
    if (status == SolveStatus::Converged && !(violation <= opt.solver.constraint_tolerance))
      status = SolveStatus::ConstraintsNotSatisfied;
    record(res, status, r.outer_iterations, r.inner_iterations, r.solve_time_ms, s.ocp->total_cost(t), violation);
  }
}

// The answer's figures: every agent's cost, the closest pair, the distances from the goals.
void summarize(const Game& game, EquilibriumResult& res) {
  const Trajectory& t = res.trajectory;
  res.agent_costs = agent_costs(game, t);
  res.min_distance = min_pairwise_distance(game, t);
  for (int i = 0; i < game.num_agents(); ++i) {
    const Agent& a = game.agents[static_cast<size_t>(i)];
    double d = std::nan("");
    if (has_goal_position(a)) {
      const Trajectory own = agent_trajectory(game, t, i);
      const Vec goal = a.cost.reference.col(a.cost.reference.cols() - 1);
      double s = 0.0;
      for (int p : a.dynamics->position_indices()) s += std::pow(own.X(p, own.X.cols() - 1) - goal(p), 2);
      d = std::sqrt(s);
    }
    res.goal_distances.push_back(d);
  }
}

}  // namespace

namespace {

// EquilibriumOptions::progress fed from the solvers' and the certificate's callbacks (threads:
// the groups, the certificate's agents), one call at a time.
class ProgressRelay {
 public:
  explicit ProgressRelay(std::function<void(const SolveProgress&)> report) : report_(std::move(report)) {}
  void start() { send([](SolveProgress& p) { p.phase = SolveProgress::Phase::Start; }); }
  void solver(const AltroProgress& a) {
    send([&](SolveProgress& p) {
      p.phase = SolveProgress::Phase::Solve;
      p.solver = a;
    });
  }
  void agent(int judged, int agents) {
    send([&](SolveProgress& p) {
      p.phase = SolveProgress::Phase::Certificate;
      p.judged = judged;
      p.agents = agents;
    });
  }
  void restarted(int restarts) {
    const std::lock_guard<std::mutex> lock(mutex_);
    state_.restarts = restarts;
  }

 private:
  template <class Update>
  void send(const Update& update) {
    const std::lock_guard<std::mutex> lock(mutex_);
    update(state_);
    report_(state_);
  }
  std::function<void(const SolveProgress&)> report_;
  std::mutex mutex_;
  SolveProgress state_;
};

}  // namespace

namespace detail {

// The solve from the options' start, with its best-response restarts (see starts.hpp).
EquilibriumResult solve_start(const Game& game, const EquilibriumOptions& given, CertificateGate* gate, bool* merged) {
  if (merged) *merged = false;
  // With a progress display, the solvers and the certificate report to it through a relay.
  std::optional<ProgressRelay> relay;
  EquilibriumOptions with_progress;
  if (given.progress) {
    relay.emplace(given.progress);
    with_progress = given;
    with_progress.solver.on_outer_iteration = [&relay](const AltroProgress& a) { relay->solver(a); };
    with_progress.certificate.on_agent = [&relay](int judged, int agents) { relay->agent(judged, agents); };
    relay->start();
  }
  const EquilibriumOptions& opt = relay ? with_progress : given;
  EquilibriumResult res;
  res.analysis = analyze_potential(game);
  bool direct = false, complementarity = false;
  if (!choose_method(opt, res, direct, complementarity)) return res;
  const std::string bad_start = initial_state_violations(game);
  if (!bad_start.empty()) throw std::invalid_argument("infeasible start: " + bad_start);
  Trajectory& t = res.trajectory;
  // Built in place: the solvers keep references to solvers.ocp.
  Solvers solvers;
  if (!direct) solvers.ocp.emplace(make_potential_ocp(game, res.analysis));
  initial_controls(game, opt, solvers.ocp ? &*solvers.ocp : nullptr, t, res);
  build_solvers(solvers, game, opt, direct, complementarity, t, res);
  if (res.groups.empty()) {
    std::vector<int> all(static_cast<size_t>(game.num_agents()));
    std::iota(all.begin(), all.end(), 0);
    res.groups = {all};
  }
  CertificateOptions certificate = opt.certificate;
  if (!certificate.processes) certificate.processes = opt.processes;
  int reseeded_agents = 0;
  for (int attempt = 0;; ++attempt) {
    solve_once(solvers, opt, t, res);
    if (!opt.certify) break;
    // The search keeps converged answers only: it judges no other (on the intersection a sample
    // that ended infeasible took 2.5 s of best responses after a 27 ms solve).
    if (gate && res.status != SolveStatus::Converged) break;
    if (gate && gate->certified_already(t)) {
      if (merged) *merged = true;
      break;
    }
    res.certificate = certify_groups(game, res.groups, t, certificate);
    if (gate) gate->judged(res.certificate->certified);
    if (res.status != SolveStatus::Converged && res.certificate->certified) {
      // Best responses can fail to improve on a trajectory the solver never finished; a
      // non-converged answer is never passed off as an equilibrium.
      res.certificate->certified = false;
      res.certificate->reason = "the solver did not converge (" + to_string(res.status) + ")";
    }
    if (res.certificate->certified || res.status != SolveStatus::Converged || attempt >= opt.max_restarts) break;
    // Restart from the best responses of the agents that gain (in a potential game each lowers
    // the potential; for the direct solver it is a new start nearer an equilibrium).
    const int reseeded = detail::reseed_gainers(game, solvers.ocp ? &*solvers.ocp : nullptr, *res.certificate, t);
    if (reseeded == 0) break;
    reseeded_agents += reseeded;
    ++res.restarts;
    if (relay) relay->restarted(res.restarts);
  }
  if (res.restarts > 0)
    res.initial_guess += "; restarted " + std::to_string(res.restarts) + " time(s) from the best responses of " +
                         std::to_string(reseeded_agents) + " agent(s) after the certificate found a gain";
  summarize(game, res);
  return res;
}

}  // namespace detail

namespace {

// The equilibrium search's further starts after the first answer: the first certified one
// (fallback), or the lowest potential among all (asked for), the first answer included.
EquilibriumResult continue_search(const Game& game, const EquilibriumOptions& given, EquilibriumResult first,
                                  int starts) {
  const bool fallback = given.search_starts <= 0;
  SearchOptions so;
  so.solve = given;
  so.solve.fallback_starts = so.solve.search_starts = 0;
  so.solve.progress = nullptr;
  so.starts = starts;
  so.stop_at_first = fallback;
  so.seed = given.seed;
  // The zero start is the one just solved when the cold start was zero controls.
  so.skip_zero = given.initial_controls.size() == 0 && first.initial_guess.rfind("zero controls", 0) == 0;
  so.jobs = given.processes ? 1 : 0;  // ranks must meet in one order: one solve at a time
  if (given.progress)
    so.progress = [&given](const SearchProgress& p) {
      SolveProgress sp;
      sp.phase = SolveProgress::Phase::Search;
      sp.searched = p.solved;
      sp.search_starts = p.starts;
      given.progress(sp);
    };
  SearchResult r = search_equilibria(game, so);
  const bool take = !r.empty() && (!first.ok() || ranking_value(r.equilibria[0].result) < ranking_value(first));
  const std::string before = first.initial_guess;
  const std::string why = first.status != SolveStatus::Converged ? "did not converge (" + to_string(first.status) + ")"
                          : !first.certificate               ? "converged (not certified: --no-certify)"
                          : first.certificate->certified     ? "was certified"
                                                             : "was not certified (" + first.certificate->reason + ")";
  // The work of every solve counts: the first answer's and the further starts'.
  double solve_ms = first.solve_time_ms;
  int inner = first.inner_iterations;
  for (const SearchStart& s : r.starts) {
    solve_ms += s.solve_time_ms;
    inner += s.inner_iterations;
  }
  EquilibriumResult res = take ? std::move(r.equilibria[0].result) : std::move(first);
  res.solve_time_ms = solve_ms;
  res.inner_iterations = inner;
  res.search_starts = r.solved;
  res.search_found = static_cast<int>(r.equilibria.size());
  if (take) {
    const SearchStart& s = r.starts[static_cast<size_t>(r.equilibria[0].start)];
    res.initial_guess = "the search's " + s.kind + " start (" + s.description + "), after the answer from " + before +
                        " " + why + "; " + std::to_string(r.solved) + " further start(s) solved, " +
                        std::to_string(r.equilibria.size()) + " certified equilibria found";
  } else {
    res.initial_guess += "; " + std::to_string(r.solved) + " further start(s) of the search " +
                         (r.empty() ? "found no certified equilibrium" : "found none of lower potential");
  }
  return res;
}

}  // namespace

EquilibriumResult solve_equilibrium(const Game& game, const EquilibriumOptions& options) {
  if (options.fallback_starts < 0 || options.search_starts < 0)
    throw std::invalid_argument("fallback_starts and search_starts must be >= 0");
  EquilibriumResult first = detail::solve_start(game, options);
  if (first.solver.empty()) return first;  // nothing was solved (not a WCPDG, potential asked for)
  if (options.search_starts > 0) return continue_search(game, options, std::move(first), options.search_starts);
  if (options.certify && !first.ok() && options.fallback_starts > 0)
    return continue_search(game, options, std::move(first), options.fallback_starts);
  return first;
}

}  // namespace gameplan
