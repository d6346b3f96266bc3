#include "gameplan/verify/certificate.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>

#include "../game/game_terms.hpp"
#include "../distributed.hpp"
#include "gameplan/game/decompose.hpp"
#include "gameplan/verify/stationarity.hpp"

namespace gameplan {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kMaxHalvings = 20;  // of a perturbed start: 1e-6 of the drawn size at most

std::string percent(double v) {
  std::ostringstream os;
  os.precision(3);
  os << v * 100.0 << "%";
  return os.str();
}

std::string sci(double v) {
  std::ostringstream os;
  os.precision(2);
  os << std::scientific << v;
  return os.str();
}

// One agent's half of the certificate. Agents are independent (each holds the others fixed),
// so certify() runs them on threads; each has its own seeded random stream, so the numbers do
// not depend on the number of threads. (Start by start instead of agent by agent was
// measured slower on the crossing, 12.3 vs 11.0 ms: a solver per agent and thread, and its
// workspace out of cache.)
struct AgentOutcome {
  AgentCertificate certificate;
  double violation = 0.0;
  std::string failure;  // empty when the agent passes
};

// An agent's verdict as bytes, for the processes that did not judge it (ProcessGroup).
void put_outcome(detail::ByteWriter& w, const AgentOutcome& o) {
  const AgentCertificate& a = o.certificate;
  w.put(a.agent);
  for (double v : {a.cost, a.best_response_cost, a.improvement, a.relative_improvement, a.kkt_residual,
                   a.stationarity, a.time_ms, o.violation})
    w.put(v);
  w.put(a.second_order_sufficient);
  w.put(a.starts);
  w.put(a.feasible_starts);
  w.put(a.inner_iterations);
  w.put(a.best_start);
  w.put(a.best_response_controls);
  w.put(o.failure);
}

AgentOutcome get_outcome(detail::ByteReader& r) {
  AgentOutcome o;
  AgentCertificate& a = o.certificate;
  a.agent = r.text();
  for (double* v : {&a.cost, &a.best_response_cost, &a.improvement, &a.relative_improvement, &a.kkt_residual,
                    &a.stationarity, &a.time_ms, &o.violation})
    *v = r.real();
  a.second_order_sufficient = r.flag();
  a.starts = r.integer();
  a.feasible_starts = r.integer();
  a.inner_iterations = r.integer();
  a.best_start = r.text();
  a.best_response_controls = r.matrix();
  o.failure = r.text();
  return o;
}

// A perturbed start: the candidate plus a draw of std perturbation x (1 + |u|), halved until
// the start stays in the neighbourhood (see perturbation_cost_growth).
void perturbed_start(const Ocp& br, const Trajectory& own, double allowed, const CertificateOptions& opt,
                     std::mt19937& rng, std::normal_distribution<double>& n01, Mat& draw, Trajectory& start) {
  for (int r = 0; r < draw.rows(); ++r)
    for (int k = 0; k < draw.cols(); ++k) draw(r, k) = opt.perturbation * (1.0 + std::abs(own.U(r, k))) * n01(rng);
  for (int halvings = 0;; ++halvings) {
    start.U = own.U + draw;
    br.rollout(start.U, start.X);
    const double J = br.total_cost(start);
    if ((std::isfinite(J) && J <= allowed) || halvings == kMaxHalvings) break;
    draw *= 0.5;
  }
}

// The agent's best responses from its starts (the candidate when its first-order test failed,
// the perturbed copies, its solo optimum), each taking the candidate's least-squares
// multipliers `st` (near the candidate, 80 -> 52 inner iterations per agent on the crossing; from
// the solo optimum too, which most often ends at the candidate: crossing 21 -> 12 per agent; the
// intersection 359 -> 404 in all, the circle N = 16 3206 -> 3189; the verdicts on 200 random
// crossings unchanged). The multipliers only start the augmented Lagrangian's updates: they do
// not fix which side of another agent it ends on. The lowest feasible cost into ac.
void best_responses(const Game& game, const Ocp& br, const Trajectory& own, int i, const Stationarity& st,
                    double cost_unit, const CertificateOptions& opt, AgentCertificate& ac) {
  std::mt19937 rng(opt.seed + 7919u * static_cast<unsigned>(i));
  std::normal_distribution<double> n01(0.0, 1.0);
  AltroSolver solver(br, opt.solver);
  const int solo = opt.solo_start ? 1 : 0;
  // The cheap test first: at a candidate that passes it, the local solve started there only
  // re-converges the augmented Lagrangian to the same point (measured, from zero multipliers:
  // 6 outer / 15 inner iterations per agent on the crossing, a fifth of the certificate,
  // for no gain); the perturbed starts probe its neighbourhood. It runs when the first-order
  // test fails, where it measures the gain, or when it is the only start.
  const bool first_order_passed = ac.stationarity <= opt.stationarity_tolerance;
  const int first = first_order_passed && opt.perturbed_starts + solo > 0 ? 1 : 0;
  // Second order: at a KKT point whose Lagrangian Hessian is positive definite on the priced
  // constraints' tangent space the candidate is a strict local minimiser of the agent's
  // problem, which is what the perturbed starts probe for; they run only where that is not
  // shown (a saddle, a flat direction, a penalty too small to tell).
  ac.second_order_sufficient = first_order_passed && opt.second_order_test &&
                               solver.second_order_sufficient(own, st.multipliers, opt.second_order_penalty);
  const int perturbed = ac.second_order_sufficient ? std::min(opt.perturbed_starts, opt.perturbed_starts_at_minimum)
                                                   : opt.perturbed_starts;
  Mat draw(own.U.rows(), own.U.cols());
  for (int s = first; s <= perturbed + solo; ++s) {
    Trajectory start = own;
    std::string name = "candidate";
    if (s > 0 && s <= perturbed) {
      name = "perturbed start " + std::to_string(s);
      perturbed_start(br, own, ac.cost + opt.perturbation_cost_growth * cost_unit, opt, rng, n01, draw, start);
    } else if (s > perturbed) {
      name = "solo optimum";
      start.U = opt.solo_optima ? (*opt.solo_optima)[static_cast<size_t>(i)] : solo_optimum(game, i, opt.solver);
    }
    const AltroResult res = solver.solve(start, st.multipliers);
    ++ac.starts;
    ac.inner_iterations += res.inner_iterations;
    if (res.status == SolveStatus::NonFinite || !std::isfinite(res.cost)) continue;
    if (!(res.max_violation <= opt.solver.constraint_tolerance)) continue;
    ++ac.feasible_starts;
    if (res.cost < ac.best_response_cost) {
      ac.best_response_cost = res.cost;
      ac.best_response_controls = start.U;
      ac.best_start = name;
    }
  }
}

// Why the agent is not certified ("" when it is).
std::string failure_of(const AgentCertificate& ac, const CertificateOptions& opt) {
  const std::string who = "agent '" + ac.agent + "'";
  if (!std::isfinite(ac.cost)) return who + ": its cost J^i is not finite (" + sci(ac.cost) + ")";
  if (!std::isfinite(ac.stationarity)) return who + ": its KKT residual is not finite";
  if (ac.feasible_starts == 0 && !ac.second_order_sufficient)  // (a proven minimum is one)
    return who + ": none of its " + std::to_string(ac.starts) + " best-response solves ended feasible, so its gain is not bounded";
  if (!(ac.relative_improvement <= opt.relative_tolerance))
    return who + " can lower its cost by " + percent(ac.relative_improvement) + " alone (best response from the " +
           ac.best_start + ")";
  if (!(ac.stationarity <= opt.stationarity_tolerance))
    return who + ": its first-order (KKT) residual is " + sci(ac.stationarity) + " of its gradient terms, above " +
           sci(opt.stationarity_tolerance) + ": the trajectory is not stationary for it";
  return "";
}

AgentOutcome certify_agent(const Game& game, const Trajectory& candidate, int i,
                           const CertificateOptions& opt, double largest_control) {
  AgentOutcome out;
  AgentCertificate& ac = out.certificate;
  const auto uoff = game.control_offsets();
  const auto ta = std::chrono::steady_clock::now();
  ac.agent = game.agents[static_cast<size_t>(i)].name;
  const Ocp br = make_best_response_ocp(game, i, candidate);
  const int m = game.agents[static_cast<size_t>(i)].dynamics->control_dim();
  Trajectory own;
  own.U = candidate.U.middleRows(uoff[static_cast<size_t>(i)], m);
  br.rollout(own.U, own.X);
  ac.cost = br.total_cost(own);
  // A typical control of this agent (in the units of its controls, not of its cost): its own
  // largest, so that another agent's large controls cannot dilute its tests, but at least a
  // thousandth of the trajectory's largest, so that an agent resting at its optimum (controls
  // ~0) is not judged on round-off.
  const double own_largest = own.U.size() ? own.U.cwiseAbs().maxCoeff() : 0.0;
  const double typical = std::max(own_largest, 1e-3 * largest_control);
  const double control_size = typical > 0 ? typical : 1.0;
  out.violation = br.max_violation(own);

  // First order: the agent's own KKT conditions at the candidate, relative to its gradient
  // scale: the size of the terms that cancel in them, or of the gradient a control of the
  // trajectory's typical size makes, whichever is larger. The second keeps an agent that
  // rests at a zero-cost optimum (every term ~0) from reading round-off as a 100 % residual;
  // both scale with the agent's own cost, so the verdict does not depend on its units.
  const Stationarity st = stationarity(br, own, opt.active_tolerance);
  const double gradient_scale = std::max(st.scale, st.curvature * control_size);
  ac.kkt_residual = st.residual;
  ac.stationarity = !std::isfinite(st.residual) ? kNaN
                    : st.residual == 0.0         ? 0.0
                                                 : st.residual / gradient_scale;

  // Best responses from several starts; a start counts only when it ends feasible.
  // The unit of J^i for relative figures: |J^i|, or the cost of one step of a typical control
  // when J^i ~ 0. No absolute floor, so the same game with every cost times 1e-12 gets the
  // same verdict.
  const double cost_unit = std::max(std::abs(ac.cost), 0.5 * st.curvature * control_size * control_size);
  ac.best_response_cost = ac.cost;
  ac.best_start = "candidate";
  if (std::isfinite(ac.cost)) best_responses(game, br, own, i, st, cost_unit, opt, ac);
  ac.improvement = ac.cost - ac.best_response_cost;
  ac.relative_improvement = !std::isfinite(ac.improvement) ? kNaN
                            : ac.improvement == 0.0       ? 0.0
                            : cost_unit > 0               ? ac.improvement / cost_unit
                                                          : std::numeric_limits<double>::infinity();
  out.failure = failure_of(ac, opt);
  ac.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - ta).count();
  return out;
}

}  // namespace

// The agent's solo optimum: its own cost L^ii alone, its dynamics, and the constraints that
// involve only itself (bounds); the other agents do not exist for it.
Mat solo_optimum(const Game& g, int agent, const AltroOptions& options, AltroResult* result) {
  const Agent& a = g.agents[static_cast<size_t>(agent)];
  Ocp ocp(g.horizon, g.dt);
  ocp.add_free_block(a.dynamics);
  ocp.set_initial_state(a.initial_state);
  // Laid out alone: its state at 0, its controls at 0, nobody else's variables exist.
  AgentLayout layout{std::vector<int>(g.agents.size(), 0), std::vector<int>(g.agents.size(), -1)};
  layout.control_offset[static_cast<size_t>(agent)] = 0;
  detail::add_own_cost(g, layout, agent, {}, ocp);
  Game own_bounds = g;
  own_bounds.constraints.clear();
  for (const auto& sc : g.constraints)
    if (sc.agents.size() == 1 && sc.agents[0] == agent) own_bounds.constraints.push_back(sc);
  add_shared_constraints(own_bounds, layout, agent, ocp);
  Trajectory t;
  t.U = Mat::Zero(a.dynamics->control_dim(), g.horizon);
  AltroSolver solver(ocp, options);
  const AltroResult r = solver.solve(t);
  if (result) *result = r;
  return t.U;
}

void CertificateOptions::validate() const {
  if (!(relative_tolerance > 0)) throw std::invalid_argument("certificate: tolerance must be > 0");
  if (!(stationarity_tolerance > 0))
    throw std::invalid_argument("certificate: stationarity_tolerance must be > 0");
  if (perturbed_starts < 0) throw std::invalid_argument("certificate: perturbed_starts must be >= 0");
  if (!(perturbation >= 0)) throw std::invalid_argument("certificate: perturbation must be >= 0");
  if (!(perturbation_cost_growth > 0))
    throw std::invalid_argument("certificate: perturbation_cost_growth must be > 0");
  if (perturbed_starts_at_minimum < 0)
    throw std::invalid_argument("certificate: perturbed_starts_at_minimum must be >= 0");
  if (!(second_order_penalty > 0))
    throw std::invalid_argument("certificate: second_order_penalty must be > 0");
  if (!(active_tolerance >= 0)) throw std::invalid_argument("certificate: active_tolerance must be >= 0");
  solver.validate();
}

std::string certificate_starts(const CertificateOptions& o) {
  std::ostringstream os;
  os << "the candidate (when its first-order test fails)";
  if (o.perturbed_starts > 0)
    os << ", " << o.perturbed_starts << " perturbed copies of it (std " << o.perturbation
       << " x (1 + |u|), seed " << o.seed << ", halved while J^i rises by more than "
       << o.perturbation_cost_growth << " x |J^i|)";
  if (o.perturbed_starts > 0 && o.second_order_test)
    os << " (" << std::min(o.perturbed_starts, o.perturbed_starts_at_minimum)
       << " where the second-order test proves a strict local minimum)";
  if (o.solo_start) os << " and the agent's solo optimum (its own cost alone)";
  return os.str();
}

namespace {

// `largest_control` sets the typical control of the relative measures: the whole candidate's,
// also when one interaction group is judged alone (the verdicts then match the whole game's).
Certificate certify_with(const Game& game, const Trajectory& candidate, const CertificateOptions& opt,
                         std::optional<double> largest_control_of_whole) {
  opt.validate();
  const auto t0 = std::chrono::steady_clock::now();
  Certificate cert;
  auto finish = [&]() {
    cert.time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return cert;
  };
  if (candidate.X.rows() != game.joint_state_dim() || candidate.X.cols() != game.horizon + 1 ||
      candidate.U.rows() != game.joint_control_dim() || candidate.U.cols() != game.horizon)
    throw std::invalid_argument("certificate: the trajectory does not match the game's dimensions");
  if (!candidate.X.allFinite() || !candidate.U.allFinite()) {
    cert.reason = "the trajectory has non-finite entries";
    cert.max_relative_improvement = cert.max_stationarity = cert.max_kkt_residual = kNaN;
    return finish();
  }
  if (opt.solo_optima && opt.solo_optima->size() != static_cast<size_t>(game.num_agents()))
    throw std::invalid_argument("certificate: solo_optima must hold one matrix per agent");
  const double largest_control = largest_control_of_whole.value_or(
      candidate.U.size() ? candidate.U.cwiseAbs().maxCoeff() : 0.0);
  const int N = game.num_agents();
  std::vector<AgentOutcome> outcomes(static_cast<size_t>(N));
  std::mutex progress_mutex;
  int judged = 0;
  detail::run_distributed(
      opt.processes, N,
      [&](int i) {
        outcomes[static_cast<size_t>(i)] = certify_agent(game, candidate, i, opt, largest_control);
        if (!opt.on_agent) return;
        const std::lock_guard<std::mutex> lock(progress_mutex);
        opt.on_agent(++judged, N);
      },
      [&](int i, detail::ByteWriter& w) { put_outcome(w, outcomes[static_cast<size_t>(i)]); },
      [&](int i, detail::ByteReader& r) { outcomes[static_cast<size_t>(i)] = get_outcome(r); });

  std::vector<std::string> failures;
  for (const AgentOutcome& o : outcomes) {
    const AgentCertificate& ac = o.certificate;
    cert.max_violation = max_keep_nan(cert.max_violation, std::isfinite(o.violation) ? o.violation : kNaN);
    cert.max_relative_improvement = max_keep_nan(cert.max_relative_improvement, ac.relative_improvement);
    cert.max_stationarity = max_keep_nan(cert.max_stationarity, ac.stationarity);
    cert.max_kkt_residual = max_keep_nan(cert.max_kkt_residual, ac.kkt_residual);
    if (!o.failure.empty()) failures.push_back(o.failure);
    cert.agents.push_back(ac);
  }
  if (!(cert.max_violation <= opt.solver.constraint_tolerance))
    failures.insert(failures.begin(), "the trajectory violates the shared constraints by " +
                                          sci(cert.max_violation));
  cert.certified = failures.empty();
  for (size_t f = 0; f < failures.size(); ++f) cert.reason += (f ? "; " : "") + failures[f];
  return finish();
}

}  // namespace

Certificate certify(const Game& game, const Trajectory& candidate, const CertificateOptions& opt) {
  return certify_with(game, candidate, opt, std::nullopt);
}

Certificate certify_groups(const Game& game, const std::vector<std::vector<int>>& groups,
                           const Trajectory& candidate, const CertificateOptions& opt) {
  if (groups.size() <= 1 || candidate.X.rows() != game.joint_state_dim() ||
      candidate.X.cols() != game.horizon + 1 || candidate.U.rows() != game.joint_control_dim() ||
      candidate.U.cols() != game.horizon || !cross_group_contacts(game, groups, candidate).empty())
    return certify(game, candidate, opt);  // (which refuses a trajectory of the wrong size)
  const double largest_control = candidate.U.size() ? candidate.U.cwiseAbs().maxCoeff() : 0.0;
  const auto t0 = std::chrono::steady_clock::now();
  Certificate cert;
  std::vector<AgentCertificate> agents(static_cast<size_t>(game.num_agents()));
  std::vector<std::string> failures;
  Trajectory part;
  int judged = 0;  // agents of the groups before this one
  CertificateOptions in_group = opt;
  for (const auto& members : groups) {
    extract_group(game, members, candidate, part);
    if (opt.solo_optima) {  // the group's agents' own, in the subgame's order
      auto own = std::make_shared<std::vector<Mat>>();
      for (int m : members) own->push_back((*opt.solo_optima)[static_cast<size_t>(m)]);
      in_group.solo_optima = std::move(own);
    }
    if (opt.on_agent)  // counted over the whole game
      in_group.on_agent = [&](int done, int) { opt.on_agent(judged + done, game.num_agents()); };
    const Certificate c = certify_with(subgame(game, members), part, in_group, largest_control);
    judged += static_cast<int>(members.size());
    cert.max_violation = max_keep_nan(cert.max_violation, c.max_violation);
    cert.max_relative_improvement = max_keep_nan(cert.max_relative_improvement, c.max_relative_improvement);
    cert.max_stationarity = max_keep_nan(cert.max_stationarity, c.max_stationarity);
    cert.max_kkt_residual = max_keep_nan(cert.max_kkt_residual, c.max_kkt_residual);
    if (!c.certified) failures.push_back(c.reason);
    for (size_t n = 0; n < members.size(); ++n) agents[static_cast<size_t>(members[n])] = c.agents.at(n);
  }
  cert.agents = std::move(agents);
  cert.certified = failures.empty();
  for (size_t f = 0; f < failures.size(); ++f) cert.reason += (f ? "; " : "") + failures[f];
  cert.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return cert;
}

}  // namespace gameplan
