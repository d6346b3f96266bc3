#include "gameplan/mpc/receding_horizon.hpp"

#include <algorithm>
#include <Eigen/Cholesky>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "gameplan/io/scenario.hpp"

namespace gameplan {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Agent `agent`'s position in the joint state; `offsets` are the game's state offsets.
Vec position_of(const Game& g, const std::vector<int>& offsets, const Vec& joint, int agent) {
  const auto& pos = g.agents[static_cast<size_t>(agent)].dynamics->position_indices();
  const int off = offsets[static_cast<size_t>(agent)];
  Vec p(static_cast<int>(pos.size()));
  for (int r = 0; r < p.size(); ++r) p(r) = joint(off + pos[static_cast<size_t>(r)]);
  return p;
}

// Positions of agent `agent` alone (its own state vector).
Vec own_position(const Agent& a, const Vec& x) {
  const auto& pos = a.dynamics->position_indices();
  Vec p(static_cast<int>(pos.size()));
  for (int r = 0; r < p.size(); ++r) p(r) = x(pos[static_cast<size_t>(r)]);
  return p;
}

// The constraint terms of `ocp` (laid out as `game`'s agents) that read only agents marked in
// `among`; a term whose entries are not known counts as reading every agent.
std::vector<size_t> terms_among(const Ocp& ocp, const Game& game, const std::vector<bool>& among) {
  const auto xoff = game.state_offsets(), uoff = game.control_offsets();
  auto owner = [](const std::vector<int>& offsets, int entry) {
    return static_cast<int>(std::upper_bound(offsets.begin(), offsets.end(), entry) - offsets.begin()) - 1;
  };
  std::vector<size_t> out;
  for (size_t t = 0; t < ocp.constraints().size(); ++t) {
    std::vector<int> xs, us;
    if (!ocp.constraints()[t]->support(xs, us) || (xs.empty() && us.empty())) continue;
    bool inside = true;
    for (int e : xs) inside = inside && among[static_cast<size_t>(owner(xoff, e))];
    for (int e : us) inside = inside && among[static_cast<size_t>(owner(uoff, e))];
    if (inside) out.push_back(t);
  }
  return out;
}

void shift_left(const Mat& U, Mat& out) {
  out.resize(U.rows(), U.cols());
  if (U.cols() > 1) out.leftCols(U.cols() - 1) = U.rightCols(U.cols() - 1);
  out.col(U.cols() - 1) = U.col(U.cols() - 1);
}

}  // namespace

void MpcOptions::validate() const {
  altro.validate();
  ipopt.validate();
  if (!(time_budget_ms >= 0) || !std::isfinite(time_budget_ms))
    throw std::invalid_argument("mpc: time_budget_ms must be a number >= 0");
  if (!std::isfinite(ipopt_time_budget_ms))
    throw std::invalid_argument("mpc: ipopt_time_budget_ms must be a number (< 0: time_budget_ms)");
  for (double v : reference_speed)
    if (!(v >= 0) || !std::isfinite(v)) throw std::invalid_argument("mpc: reference speeds must be >= 0");
  if (!(perturbation >= 0)) throw std::invalid_argument("mpc: perturbation must be >= 0");
  if (obstacle_slots < 0 || obstacle_slots > 1000) throw std::invalid_argument("mpc: obstacle_slots must be in 0..1000");
  if (!(obstacle_clearance > 0) || !std::isfinite(obstacle_clearance))
    throw std::invalid_argument("mpc: obstacle_clearance must be a positive number (m)");
  if (!(clearance_margin >= 0) || !std::isfinite(clearance_margin))
    throw std::invalid_argument("mpc: clearance_margin must be a number >= 0");
  if (!(prediction_price > 0) || !std::isfinite(prediction_price))
    throw std::invalid_argument("mpc: prediction_price must be a number > 0");
}

struct RecedingHorizonPlanner::EqualityProjection {
  std::vector<ConstraintPtr> equalities;  // the problem's state equality constraints
  Mat A, B, J, M, cu, normal;
  Vec c, y, x_next;
  Eigen::LDLT<Mat> ldlt;
  explicit EqualityProjection(const Ocp& ocp) {
    int rows = 0, widest = 1;
    for (const auto& con : ocp.constraints())
      if (con->kind() == ConstraintKind::Equality && !con->on_controls()) {
        equalities.push_back(con);
        rows += con->dim();
        widest = std::max(widest, con->dim());
      }
    const int nx = ocp.state_dim(), nu = ocp.control_dim();
    A.resize(nx, nx);
    B.resize(nx, nu);
    J.resize(rows, nx);
    M.resize(rows, nu);
    cu.resize(widest, nu);
    normal.resize(rows, rows);
    c.resize(rows);
    y.resize(rows);
    x_next.resize(nx);
    // Sized by a first factorisation (the size constructor leaves its status unset: copying it
    // is undefined), so that the iterations' factorisations allocate nothing.
    ldlt.compute(Mat::Identity(rows, rows));
  }
};

RecedingHorizonPlanner::RecedingHorizonPlanner(const Game& game, MpcOptions options)
    : game_(game), options_(std::move(options)) {
  options_.validate();
  game_.validate();
  if (!options_.margin_agents.empty() && static_cast<int>(options_.margin_agents.size()) != game_.num_agents())
    throw std::invalid_argument("mpc: margin_agents needs one entry per agent");
  for (auto& c : game_.constraints) {
    bool gets = options_.margin_agents.empty();
    for (int a : c.agents) gets = gets || options_.margin_agents[static_cast<size_t>(a)];
    if (gets && (c.kind == SharedConstraint::Kind::MinDistance || c.kind == SharedConstraint::Kind::CylinderClearance))
      c.distance += options_.clearance_margin;
  }
  const int N = game_.num_agents(), H = game_.horizon;
  if (!options_.reference_speed.empty() && static_cast<int>(options_.reference_speed.size()) != N)
    throw std::invalid_argument("mpc: reference_speed needs one entry per agent");
  analysis_ = analyze_potential(game_);
  if (!analysis_.is_potential)
    throw std::invalid_argument("mpc: the game is not a WCPDG (" + analysis_.diagnosis +
                                "); receding-horizon planning minimises its potential");
  for (int i = 0; i < N; ++i) {
    Agent& a = game_.agents[static_cast<size_t>(i)];
    if (a.cost.reference.cols() != 1)
      throw std::invalid_argument("mpc: agent '" + a.name + "' needs a goal (one reference column)");
    goals_.push_back(a.cost.reference.col(0));
    starts_.push_back(a.initial_state);
    line_step_.push_back(0);
    // One column per step of the horizon, so that the reference can move along the line
    // (from a copy: replicate() of itself would read the matrix while it is reallocated).
    const Vec goal = a.cost.reference.col(0);
    a.cost.reference = goal.replicate(1, H + 1);
  }
  ocp_ = std::make_unique<Ocp>(make_potential_ocp(game_, analysis_));
  for (int i = 0; i < N; ++i)
    if (!ocp_->tracking_cost(i))
      throw std::logic_error("mpc: agent " + std::to_string(i) + " has no tracking term");
  add_obstacle_slots();
  if (!options_.predicted_agents.empty()) {
    if (static_cast<int>(options_.predicted_agents.size()) != N)
      throw std::invalid_argument("mpc: predicted_agents needs one entry per agent");
    soft_terms_ = terms_among(*ocp_, game_, options_.predicted_agents);
    // Soft before the solvers are built (IPOPT's slack variables are fixed then); the price is
    // set at the first plan, once the first step's cost gives its unit.
    for (size_t t : soft_terms_) ocp_->set_soft(t, options_.prediction_price);
  }
  if (options_.backend == OcpBackend::Ipopt) {
    IpoptOptions io = options_.ipopt;
    const double budget = options_.ipopt_time_budget_ms >= 0 ? options_.ipopt_time_budget_ms : options_.time_budget_ms;
    if (budget > 0) io.time_budget_ms = budget;
    ipopt_ = std::make_unique<IpoptSolver>(*ocp_, io);
  } else {
    AltroOptions ao = options_.altro;
    // Tolerances in units of the first step's cost (set_cost_scale below): near the goal the
    // terms of the relative gradient test are round-off, and 1e-9 of that cost is negligible.
    if (ao.inner.gradient_floor == 0.0) ao.inner.gradient_floor = 1e-9;
    if (options_.time_budget_ms > 0) ao.time_budget_ms = options_.time_budget_ms;
    altro_ = std::make_unique<AltroSolver>(*ocp_, ao);
  }
  plan_.U = Mat::Zero(ocp_->control_dim(), H);
  plan_.X = Mat::Zero(ocp_->state_dim(), H + 1);
  projection_ = std::make_unique<EqualityProjection>(*ocp_);
}

void RecedingHorizonPlanner::add_obstacle_slots() {
  const int K = options_.obstacle_slots;
  if (K == 0) return;
  constexpr double kFar = 1e6;  // m: where an empty slot waits (its pair terms culled)
  const auto point = std::make_shared<SingleIntegratorDynamics>(2, game_.dt, 2);
  const double clearance = options_.obstacle_clearance + options_.clearance_margin;
  obstacle_x0_ = Vec::Constant(2 * K, kFar);
  for (int s = 0; s < K; ++s) {
    const int b = ocp_->add_fixed_block(point, Mat::Zero(2, game_.horizon));
    obstacle_blocks_.push_back(b);
    const int off = ocp_->blocks()[static_cast<size_t>(b)].state_offset;
    obstacle_x0_(2 * s + 1) = kFar + 10.0 * s;  // apart from each other too
    for (int i = 0; i < game_.num_agents(); ++i) {
      const Agent& a = game_.agents[static_cast<size_t>(i)];
      const std::vector<int>& pos = a.dynamics->position_indices();
      if (pos.size() < 2) continue;
      const int xo = game_.state_offsets()[static_cast<size_t>(i)];
      ocp_->add_constraint(std::make_shared<MinDistanceConstraint>(
          std::vector<int>{xo + pos[0], xo + pos[1]}, std::vector<int>{off, off + 1}, clearance,
          "clearance(" + a.name + ", person slot " + std::to_string(s) + ")", PairDerivatives::FirstOnly));
    }
  }
}

void RecedingHorizonPlanner::set_obstacles(const std::vector<Mat>& paths) {
  const int K = options_.obstacle_slots, H = game_.horizon;
  if (static_cast<int>(paths.size()) > K)
    throw std::invalid_argument("mpc: set_obstacles got " + std::to_string(paths.size()) + " paths for " +
                                std::to_string(K) + " obstacle slots");
  Mat u(2, H);
  for (int s = 0; s < K; ++s) {
    if (s < static_cast<int>(paths.size())) {
      const Mat& p = paths[static_cast<size_t>(s)];
      if (p.rows() != 2 || p.cols() != H + 1 || !p.allFinite())
        throw std::invalid_argument("mpc: an obstacle's path needs 2 x (H+1) finite entries");
      obstacle_x0_.segment<2>(2 * s) = p.col(0);
      for (int k = 0; k < H; ++k) u.col(k) = (p.col(k + 1) - p.col(k)) / game_.dt;  // x_{k+1} = x_k + dt u_k
    } else {
      obstacle_x0_.segment<2>(2 * s) << 1e6, 1e6 + 10.0 * s;
      u.setZero();
    }
    ocp_->set_fixed_controls(obstacle_blocks_[static_cast<size_t>(s)], u);
  }
}

bool RecedingHorizonPlanner::project_equalities(Trajectory& plan) {
  EqualityProjection& w = *projection_;
  if (w.equalities.empty()) return false;
  constexpr int kIterations = 5;
  constexpr double kResidual = 1e-12;  // m: well below the 1e-6 a run is held to
  bool moved = false;
  plan.X.col(0) = ocp_->initial_state();
  for (int k = 0; k < game_.horizon; ++k) {
    for (int it = 0;; ++it) {
      ocp_->step(k, plan.X.col(k), plan.U.col(k), w.x_next);
      int row = 0;
      for (const auto& c : w.equalities) {
        c->evaluate(w.x_next, ocp_->no_control(), w.c.segment(row, c->dim()));
        c->jacobian(w.x_next, ocp_->no_control(), w.J.middleRows(row, c->dim()), w.cu.topRows(c->dim()));
        row += c->dim();
      }
      if (!(w.c.cwiseAbs().maxCoeff() > kResidual) || it == kIterations) break;
      // c(f(x_k, u_k + du)) ~ c + J B du = 0 with the least |du|: du = -M' (M M')^-1 c, M = J B.
      ocp_->linearize(k, plan.X.col(k), plan.U.col(k), w.A, w.B);
      w.M.noalias() = w.J * w.B;
      w.normal.noalias() = w.M * w.M.transpose();
      w.ldlt.compute(w.normal);
      if (w.ldlt.info() != Eigen::Success || !(w.ldlt.vectorD().cwiseAbs().minCoeff() > 0)) break;
      w.y = w.ldlt.solve(w.c);
      plan.U.col(k).noalias() -= w.M.transpose() * w.y;
      moved = true;
    }
    plan.X.col(k + 1) = w.x_next;
  }
  return moved;
}

RecedingHorizonPlanner::~RecedingHorizonPlanner() = default;

void RecedingHorizonPlanner::set_goal(int agent, const Vec& goal, const Vec& x, int step) {
  if (agent < 0 || agent >= game_.num_agents())
    throw std::invalid_argument("mpc: no agent " + std::to_string(agent));
  const Agent& a = game_.agents[static_cast<size_t>(agent)];
  if (goal.size() != a.dynamics->state_dim() || !goal.allFinite())
    throw std::invalid_argument("mpc: the new goal of '" + a.name + "' needs " +
                                std::to_string(a.dynamics->state_dim()) + " finite entries");
  const int off = game_.state_offsets()[static_cast<size_t>(agent)];
  starts_[static_cast<size_t>(agent)] = x.segment(off, a.dynamics->state_dim());
  goals_[static_cast<size_t>(agent)] = goal;
  line_step_[static_cast<size_t>(agent)] = step;
}

void RecedingHorizonPlanner::set_reference(int agent, const Mat& reference) {
  if (agent < 0 || agent >= game_.num_agents())
    throw std::invalid_argument("mpc: no agent " + std::to_string(agent));
  const Agent& a = game_.agents[static_cast<size_t>(agent)];
  if (reference.rows() != a.dynamics->state_dim() || reference.cols() != game_.horizon + 1 || !reference.allFinite())
    throw std::invalid_argument("mpc: the reference of '" + a.name + "' needs " + std::to_string(a.dynamics->state_dim()) +
                                " x " + std::to_string(game_.horizon + 1) + " finite entries (state x steps of the horizon), got " +
                                std::to_string(reference.rows()) + " x " + std::to_string(reference.cols()));
  given_references_.resize(static_cast<size_t>(game_.num_agents()));
  given_references_[static_cast<size_t>(agent)] = reference;
}

void RecedingHorizonPlanner::forget_agent(int agent) {
  if (agent < 0 || agent >= game_.num_agents())
    throw std::invalid_argument("mpc: no agent " + std::to_string(agent));
  const int off = game_.control_offsets()[static_cast<size_t>(agent)];
  const int m = game_.agents[static_cast<size_t>(agent)].dynamics->control_dim();
  if (have_plan_) plan_.U.middleRows(off, m).setZero();
}

// Each agent's reference: points on the straight line from its start to its goal, from just
// ahead of the agent's own projection on the line, moving at its reference speed (Sec.
// Experiments: "a straight line connecting their initial and goal locations").
void RecedingHorizonPlanner::set_references(const Vec& x, int) {
  const int H = game_.horizon;
  const auto off = game_.state_offsets();
  for (int i = 0; i < game_.num_agents(); ++i) {
    const Agent& a = game_.agents[static_cast<size_t>(i)];
    const int n = a.dynamics->state_dim();
    if (static_cast<size_t>(i) < given_references_.size() && given_references_[static_cast<size_t>(i)].size() > 0) {
      ocp_->tracking_cost(i)->set_reference(given_references_[static_cast<size_t>(i)]);
      given_references_[static_cast<size_t>(i)].resize(0, 0);  // the next solve only
      continue;
    }
    const Vec& s = starts_[static_cast<size_t>(i)];
    const Vec& g = goals_[static_cast<size_t>(i)];
    const double v = options_.reference_speed.empty() ? 0.0 : options_.reference_speed[static_cast<size_t>(i)];
    const Vec dir = own_position(a, g) - own_position(a, s);
    const double L = dir.norm();
    reference_.resize(n, H + 1);
    if (v <= 0 || L < 1e-9) {
      reference_.colwise() = g;
    } else {
      const Vec here = own_position(a, x.segment(off[static_cast<size_t>(i)], n)) - own_position(a, s);
      const double along = std::clamp(here.dot(dir) / L, 0.0, L);
      for (int k = 0; k <= H; ++k) {
        const double frac = std::min(L, along + v * game_.dt * (k + 1)) / L;
        reference_.col(k) = s + frac * (g - s);
      }
    }
    ocp_->tracking_cost(i)->set_reference(reference_);
  }
}

PlanStep RecedingHorizonPlanner::run_solver(Trajectory& guess, bool warm) {
  PlanStep p;
  auto record = [&](const auto& r, int iterations) {
    p.status = r.status;
    p.iterations = iterations;
    p.solve_time_ms = r.solve_time_ms;
    p.cost = r.cost;
    p.max_violation = r.max_violation;
    p.warm_started = warm;
  };
  if (ipopt_) {
    if (!warm) ipopt_->reset_multipliers();
    const IpoptResult r = ipopt_->solve(guess);
    record(r, r.iterations);
  } else {
    const AltroResult r = altro_->solve(guess, warm);
    record(r, r.inner_iterations);
  }
  return p;
}

PlanStep RecedingHorizonPlanner::solve(const Vec& x_in, int step) {
  // With obstacle slots the problem's state ends with theirs: the caller's is the game's.
  Vec full;
  if (!obstacle_blocks_.empty() && x_in.size() == game_.joint_state_dim()) {
    full.resize(ocp_->state_dim());
    full << x_in, obstacle_x0_;
  }
  const Vec& x = full.size() ? full : x_in;
  if (x.size() != ocp_->state_dim() || !x.allFinite())
    throw std::invalid_argument("mpc: the state must have " + std::to_string(game_.joint_state_dim()) +
                                " finite entries");
  ocp_->set_initial_state(x);
  set_references(x, step);
  const bool warm = options_.warm_start && have_plan_;
  if (warm) {
    shift_left(plan_.U, guess_.U);
    if (ipopt_) ipopt_->shift_multipliers();
    if (altro_) altro_->shift_multipliers();
  } else {
    guess_.U = Mat::Zero(ocp_->control_dim(), game_.horizon);
    std::mt19937 rng(options_.seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    for (int k = 0; k < guess_.U.cols(); ++k)
      for (int r = 0; r < guess_.U.rows(); ++r) guess_.U(r, k) = options_.perturbation * n01(rng);
  }
  if (!have_scale_) {
    // The first step's cost sets the unit of the tolerances for the whole run.
    const double scale = cost_scale(*ocp_, guess_, scratch_);
    if (altro_) altro_->set_cost_scale(scale);
    if (ipopt_) ipopt_->set_cost_scale(scale);
    if (cold_ipopt_) cold_ipopt_->set_cost_scale(scale);
    scale_ = scale;
    have_scale_ = true;
    for (size_t t : soft_terms_) ocp_->set_soft(t, options_.prediction_price * scale);
  }
  PlanStep p = run_solver(guess_, warm);
  const double tol = ipopt_ ? options_.ipopt.constraint_tolerance : options_.altro.constraint_tolerance;
  const bool ok = p.status == SolveStatus::Converged && p.max_violation <= tol;
  p.flagged = !ok;
  if (!ok && have_plan_) {
    // The best feasible plan it has: the previous one, shifted, if it is better than this.
    shift_left(plan_.U, previous_.U);
    ocp_->rollout(previous_.U, previous_.X);
    const double v = ocp_->max_violation(previous_);
    if (v < p.max_violation || !std::isfinite(p.cost)) {
      p.used_previous_plan = true;
      plan_ = previous_;
    }
  }
  if (!p.used_previous_plan) plan_ = guess_;
  have_plan_ = true;
  if (!ok && plan_.U.allFinite()) {
    p.projected = project_equalities(plan_);
    if (p.projected || p.used_previous_plan) {
      p.max_violation = ocp_->max_violation(plan_);
      p.cost = ocp_->total_cost(plan_);
    }
  }
  return p;
}

PlanStep RecedingHorizonPlanner::solve_cold(const Vec& x, int step) {
  // A planner of its own would duplicate the problem; instead the warm memory is kept aside.
  const Trajectory keep = plan_;
  const bool had = have_plan_;
  have_plan_ = false;
  const bool warm_option = options_.warm_start;
  options_.warm_start = false;
  PlanStep p;
  if (ipopt_) {
    // IPOPT's multipliers are its warm start: a cold solve must not consume or replace them,
    // so it runs on a solver of its own.
    if (!cold_ipopt_) {
      cold_ipopt_ = std::make_unique<IpoptSolver>(*ocp_, ipopt_->options());
      if (have_scale_) cold_ipopt_->set_cost_scale(scale_);
    }
    std::swap(ipopt_, cold_ipopt_);
    p = solve(x, step);
    std::swap(ipopt_, cold_ipopt_);
  } else {
    p = solve(x, step);
  }
  options_.warm_start = warm_option;
  plan_ = keep;
  have_plan_ = had;
  return p;
}

void MpcRunOptions::validate(const Game& game) const {
  planner.validate();
  if (steps < 1) throw std::invalid_argument("mpc: steps must be >= 1");
  if (!(goal_tolerance >= 0)) throw std::invalid_argument("mpc: goal_tolerance must be >= 0");
  if (!(observation_noise >= 0) || !std::isfinite(observation_noise))
    throw std::invalid_argument("mpc: observation_noise must be >= 0");
  std::vector<bool> seen(static_cast<size_t>(game.num_agents()), false);
  for (const auto& p : people) {
    if (p.agent < 0 || p.agent >= game.num_agents()) throw std::invalid_argument("mpc: person index out of range");
    if (seen[static_cast<size_t>(p.agent)]) throw std::invalid_argument("mpc: a person is listed twice");
    seen[static_cast<size_t>(p.agent)] = true;
    const auto& a = game.agents[static_cast<size_t>(p.agent)];
    const std::string t = a.dynamics->type_name();
    if (!(t == "kinematic_unicycle" || (t == "single_integrator" && a.dynamics->state_dim() >= 2)))
      throw std::invalid_argument("mpc: person '" + a.name + "' needs kinematic_unicycle or single_integrator "
                                  "dynamics (the world moves it by its position)");
    p.params.validate();
  }
  for (const auto& c : goal_changes) {
    if (c.agent < 0 || c.agent >= game.num_agents()) throw std::invalid_argument("mpc: goal change: agent index out of range");
    if (c.step < 0 || c.step >= steps) throw std::invalid_argument("mpc: goal change: step must be in 0..steps-1");
    if (c.goal.size() != game.agents[static_cast<size_t>(c.agent)].dynamics->state_dim())
      throw std::invalid_argument("mpc: goal change of '" + game.agents[static_cast<size_t>(c.agent)].name +
                                  "': the goal needs one entry per state");
  }
}

Game perturbed_people(const Game& game, const MpcRunOptions& o, double spread, unsigned seed) {
  if (!(spread >= 0) || !std::isfinite(spread)) throw std::invalid_argument("mpc: spread must be >= 0");
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-spread, spread);
  for (int attempt = 0; attempt < 100; ++attempt) {
    Game g = game;
    for (const auto& p : o.people) {
      Agent& a = g.agents[static_cast<size_t>(p.agent)];
      Vec goal = a.cost.reference.col(0);
      for (int r = 0; r < 2; ++r) {
        a.initial_state(r) += u(rng);
        goal(r) += u(rng);
      }
      if (a.dynamics->type_name() == "kinematic_unicycle")
        a.initial_state(3) = goal(3) = std::atan2(goal(1) - a.initial_state(1), goal(0) - a.initial_state(0));
      a.cost.reference = goal;
    }
    if (initial_state_violations(g).empty()) return g;
  }
  throw std::invalid_argument("mpc: no start within the spread satisfies the constraints (100 draws)");
}

MpcRunOptions mpc_run_options(const Scenario& sc) {
  const MpcSettings& m = sc.mpc;
  MpcRunOptions o;
  o.steps = m.steps;
  o.goal_tolerance = m.goal_tolerance;
  o.planner.backend = m.backend == "ipopt" ? OcpBackend::Ipopt : OcpBackend::Altro;
  o.planner.time_budget_ms = m.time_budget_ms;
  o.planner.ipopt_time_budget_ms = m.ipopt_time_budget_ms;
  o.planner.clearance_margin = m.clearance_margin;
  o.planner.reference_speed = m.reference_speed;
  o.planner.seed = sc.solve.seed;
  o.planner.perturbation = sc.solve.perturbation;
  if (sc.solve.constraint_tolerance > 0) {
    o.planner.altro.constraint_tolerance = sc.solve.constraint_tolerance;
    o.planner.ipopt.constraint_tolerance = sc.solve.constraint_tolerance;
  }
  if (sc.solve.max_iterations > 0) o.planner.altro.max_outer_iterations = sc.solve.max_iterations;
  o.planner.altro.inner.second_order_dynamics = sc.solve.second_order_dynamics;
  for (const auto& p : m.people) {
    MpcPerson person;
    person.agent = p.agent;
    person.params = {p.preferred_speed, p.max_speed, p.relaxation_time, p.repulsion, p.range,
                     p.body_radius, p.robot_clearance};
    o.people.push_back(person);
  }
  for (const auto& c : m.goal_changes) o.goal_changes.push_back({c.step, c.agent, c.goal});
  return o;
}

namespace {

bool is_collision_constraint(const SharedConstraint& c) {
  return c.kind == SharedConstraint::Kind::MinDistance || c.kind == SharedConstraint::Kind::CylinderClearance;
}

// Whether the pair term counts: with `robot` given, only pairs with a robot in them.
bool counts(const SharedConstraint& c, const std::vector<bool>& robot) {
  return robot.empty() || robot[static_cast<size_t>(c.agents[0])] || robot[static_cast<size_t>(c.agents[1])];
}

// The constraint's margin (m) for the positions a and b of its two agents: the distance beyond
// the required one (a cylinder: horizontally, unless the heights do not overlap).
double pair_clearance(const SharedConstraint& c, const Vec& a, const Vec& b) {
  if (c.kind == SharedConstraint::Kind::MinDistance) return (a - b).norm() - c.distance;
  const double horizontal = (a.head(2) - b.head(2)).norm() - c.distance;
  const double vertical = std::abs(a(2) - b(2)) - 0.5 * c.height;
  return std::max(horizontal, vertical);
}

}  // namespace

double min_clearance(const Game& g, const Vec& x, const std::vector<bool>& robot) {
  double m = kInf;
  const auto off = g.state_offsets();
  for (const auto& c : g.constraints)
    if (is_collision_constraint(c) && counts(c, robot))
      m = std::min(m, pair_clearance(c, position_of(g, off, x, c.agents[0]), position_of(g, off, x, c.agents[1])));
  return m;
}

double min_clearance_between(const Game& g, const Vec& x0, const Vec& x1, const std::vector<bool>& robot) {
  // With both positions moving linearly, a pair's margin is convex in the fraction t of the
  // step (a norm of an affine function minus a constant; for a cylinder the larger of two
  // such): golden-section search finds its minimum, which may lie between the samples.
  constexpr double kRatio = 0.6180339887498949;
  constexpr double kFraction = 1e-9;
  double m = kInf;
  const auto off = g.state_offsets();
  for (const auto& c : g.constraints) {
    if (!is_collision_constraint(c) || !counts(c, robot)) continue;
    const Vec a0 = position_of(g, off, x0, c.agents[0]), b0 = position_of(g, off, x0, c.agents[1]);
    const Vec a1 = position_of(g, off, x1, c.agents[0]), b1 = position_of(g, off, x1, c.agents[1]);
    auto at = [&](double t) { return pair_clearance(c, a0 + t * (a1 - a0), b0 + t * (b1 - b0)); };
    double lo = 0.0, hi = 1.0;
    double p = hi - kRatio * (hi - lo), q = lo + kRatio * (hi - lo), fp = at(p), fq = at(q);
    while (hi - lo > kFraction) {
      if (fp <= fq) {
        hi = q;
        q = p;
        fq = fp;
        p = hi - kRatio * (hi - lo);
        fp = at(p);
      } else {
        lo = p;
        p = q;
        fp = fq;
        q = lo + kRatio * (hi - lo);
        fq = at(q);
      }
    }
    m = std::min({m, at(0.0), at(1.0), fp, fq});
  }
  return m;
}

double rod_error(const Game& g, const Vec& x) {
  double e = 0.0;
  const auto off = g.state_offsets();
  for (const auto& c : g.constraints)
    if (c.kind == SharedConstraint::Kind::DistanceEquality)
      e = std::max(e, std::abs((position_of(g, off, x, c.agents[0]) - position_of(g, off, x, c.agents[1])).norm() -
                               c.distance));
  return e;
}

namespace {

// The shared constraints of the world at one step: state terms at the new state, control terms
// at the applied controls.
class WorldCheck {
 public:
  /// The constraints that involve `involving` agents (every one when empty).
  WorldCheck(const Game& g, const std::vector<bool>& involving) : ocp_(1, g.dt) {
    for (const auto& a : g.agents) ocp_.add_free_block(a.dynamics);
    Game kept = g;
    kept.constraints.clear();
    for (const auto& c : g.constraints) {
      bool in = involving.empty();
      for (int a : c.agents) in = in || involving[static_cast<size_t>(a)];
      if (in) kept.constraints.push_back(c);
    }
    add_shared_constraints(kept, AgentLayout{g.state_offsets(), g.control_offsets()}, -1, ocp_);
  }
  double violation(const Vec& x_next, const Vec& u) {
    double v = 0.0;
    for (const auto& c : ocp_.constraints()) {
      c_.resize(c->dim());
      c->evaluate(x_next, u, c_);
      for (int r = 0; r < c_.size(); ++r) v = max_keep_nan(v, gameplan::violation(c->kind(), c_(r)));
    }
    return v;
  }

 private:
  Ocp ocp_;
  Vec c_;
};

}  // namespace

MpcOptions run_planner_options(const Game& game, const MpcRunOptions& opt) {
  const size_t N = static_cast<size_t>(game.num_agents());
  std::vector<bool> is_person(N, false);
  for (const auto& p : opt.people)
    if (p.agent >= 0 && static_cast<size_t>(p.agent) < N) is_person[static_cast<size_t>(p.agent)] = true;
  MpcOptions o = opt.planner;
  if (o.margin_agents.empty()) {  // the margin is for the robots' constraints
    o.margin_agents.resize(N);
    for (size_t i = 0; i < N; ++i) o.margin_agents[i] = !is_person[i];
  }
  if (o.predicted_agents.empty()) o.predicted_agents = is_person;
  return o;
}

MpcRun run_receding_horizon(const Game& game, const MpcRunOptions& opt) {
  opt.validate(game);
  const int N = game.num_agents(), nx = game.joint_state_dim(), nu = game.joint_control_dim();
  const auto xoff = game.state_offsets(), uoff = game.control_offsets();
  std::vector<bool> is_person(static_cast<size_t>(N), false);
  for (const auto& p : opt.people) is_person[static_cast<size_t>(p.agent)] = true;
  std::vector<int> robots;
  for (int i = 0; i < N; ++i)
    if (!is_person[static_cast<size_t>(i)]) robots.push_back(i);
  if (robots.empty()) throw std::invalid_argument("mpc: every agent is a person: nothing to plan");

  // One planner, or (decentralised) one per robot, each its own copy of the problem.
  const MpcOptions planner_options = run_planner_options(game, opt);
  std::vector<std::unique_ptr<RecedingHorizonPlanner>> planners;
  const size_t copies = opt.decentralized ? robots.size() : 1;
  for (size_t c = 0; c < copies; ++c) planners.push_back(std::make_unique<RecedingHorizonPlanner>(game, planner_options));

  std::vector<Walker> walkers;
  for (const auto& p : opt.people) {
    const Agent& a = game.agents[static_cast<size_t>(p.agent)];
    Walker w;
    w.position = a.initial_state.head(2);
    w.velocity.setZero();
    w.goal = a.cost.reference.col(0).head(2);
    w.params = p.params;
    walkers.push_back(w);
  }
  std::mt19937 rng(opt.seed);
  std::normal_distribution<double> noise(0.0, 1.0);

  MpcRun run;
  run.executed.X = Mat::Zero(nx, opt.steps + 1);
  run.executed.U = Mat::Zero(nu, opt.steps);
  Vec x = game.joint_initial_state();
  run.executed.X.col(0) = x;
  // The robots' constraints are the planner's to keep; those among people alone are the
  // world's model's business and are reported apart.
  std::vector<bool> robot_mask(static_cast<size_t>(N), false);
  for (int r : robots) robot_mask[static_cast<size_t>(r)] = true;
  WorldCheck check(game, robot_mask);
  Game people_only = game;
  people_only.constraints.clear();
  for (const auto& c : game.constraints) {
    bool all_people = true;
    for (int a : c.agents) all_people = all_people && is_person[static_cast<size_t>(a)];
    if (all_people) people_only.constraints.push_back(c);
  }
  run.min_clearance = min_clearance(game, x, robot_mask);
  run.min_clearance_between = run.min_clearance;
  run.people_min_clearance = min_clearance(people_only, x, {});
  Vec u(nu), observed(nx), next(nx);
  for (int s = 0; s < opt.steps; ++s) {
    for (const auto& gc : opt.goal_changes) {
      if (gc.step != s) continue;
      for (auto& pl : planners) pl->set_goal(gc.agent, gc.goal, x, s);
      for (size_t w = 0; w < opt.people.size(); ++w)
        if (opt.people[w].agent == gc.agent) walkers[w].goal = gc.goal.head(2);
    }
    MpcStepRecord rec;
    rec.step = s;
    u.setZero();
    for (size_t c = 0; c < copies; ++c) {
      observed = x;
      if (opt.decentralized && opt.observation_noise > 0)
        for (int i = 0; i < N; ++i) {
          if (i == robots[c]) continue;  // a robot knows its own state
          for (int p : game.agents[static_cast<size_t>(i)].dynamics->position_indices())
            observed(xoff[static_cast<size_t>(i)] + p) += opt.observation_noise * noise(rng);
        }
      const PlanStep ps = planners[c]->solve(observed, s);
      if (c == 0 || ps.solve_time_ms > rec.plan.solve_time_ms) {
        const bool flagged = rec.plan.flagged || ps.flagged;
        rec.plan = ps;
        rec.plan.flagged = flagged;
      }
      const Mat& U = planners[c]->plan().U;
      if (opt.decentralized) {
        const int r = robots[c];
        const int m = game.agents[static_cast<size_t>(r)].dynamics->control_dim();
        u.segment(uoff[static_cast<size_t>(r)], m) = U.col(0).segment(uoff[static_cast<size_t>(r)], m);
      } else {
        u = U.col(0);
      }
    }
    if (opt.measure_cold) rec.cold = planners[0]->solve_cold(x, s);
    rec.plan_positions = planners[0]->plan().X;
    if (copies > 1) {
      for (size_t a = 0; a < copies; ++a)
        for (size_t b = a + 1; b < copies; ++b)
          rec.plan_drift = std::max(rec.plan_drift, (planners[a]->plan().X - planners[b]->plan().X).cwiseAbs().maxCoeff());
      run.max_plan_drift = std::max(run.max_plan_drift, rec.plan_drift);
    }

    // The world: robots apply their first control through their own model; people walk.
    std::vector<Eigen::Vector2d> robot_xy;
    for (int r : robots) {
      const Agent& a = game.agents[static_cast<size_t>(r)];
      const int n = a.dynamics->state_dim(), m = a.dynamics->control_dim();
      a.dynamics->step(x.segment(xoff[static_cast<size_t>(r)], n), u.segment(uoff[static_cast<size_t>(r)], m),
                       next.segment(xoff[static_cast<size_t>(r)], n));
      const Vec p = position_of(game, xoff, next, r);
      robot_xy.emplace_back(p(0), p.size() > 1 ? p(1) : 0.0);
    }
    social_force_step(walkers, robot_xy, game.dt);
    for (size_t w = 0; w < opt.people.size(); ++w) {
      const int i = opt.people[w].agent;
      const Agent& a = game.agents[static_cast<size_t>(i)];
      const int o = xoff[static_cast<size_t>(i)], uo = uoff[static_cast<size_t>(i)];
      next.segment(o, a.dynamics->state_dim()) = x.segment(o, a.dynamics->state_dim());
      next(o) = walkers[w].position(0);
      next(o + 1) = walkers[w].position(1);
      const Eigen::Vector2d& v = walkers[w].velocity;
      if (a.dynamics->type_name() == "kinematic_unicycle") {
        const double heading = v.norm() > 1e-6 ? std::atan2(v(1), v(0)) : x(o + 3);
        const double turn = std::remainder(heading - x(o + 3), 2.0 * M_PI);
        next(o + 3) = x(o + 3) + turn;
        u(uo) = v.norm();
        u(uo + 1) = turn / game.dt;
      } else {
        u.segment(uo, a.dynamics->control_dim()).setZero();
        u(uo) = v(0);
        u(uo + 1) = v(1);
      }
    }
    rec.min_clearance = min_clearance(game, next, robot_mask);
    rec.min_clearance_between = min_clearance_between(game, x, next, robot_mask);
    run.people_min_clearance = std::min(run.people_min_clearance, min_clearance(people_only, next, {}));
    rec.max_violation = check.violation(next, u);
    rec.max_rod_error = rod_error(game, next);
    run.min_clearance = std::min(run.min_clearance, rec.min_clearance);
    run.min_clearance_between = std::min(run.min_clearance_between, rec.min_clearance_between);
    run.max_violation = max_keep_nan(run.max_violation, rec.max_violation);
    run.max_rod_error = std::max(run.max_rod_error, rec.max_rod_error);
    run.converged_steps += rec.plan.status == SolveStatus::Converged;
    run.flagged_steps += rec.plan.flagged;
    run.previous_plan_steps += rec.plan.used_previous_plan;
    run.executed.U.col(s) = u;
    run.executed.X.col(s + 1) = next;
    x = next;
    run.steps.push_back(std::move(rec));
    if (opt.on_step) opt.on_step(s + 1, opt.steps);
  }
  for (int i = 0; i < N; ++i) {
    const Agent& a = game.agents[static_cast<size_t>(i)];
    const Vec goal = planners[0]->goal(i);
    const double d = (position_of(game, xoff, x, i) - own_position(a, goal)).norm();
    run.goal_distance.push_back(d);
    run.reached_goal.push_back(d <= opt.goal_tolerance);
  }
  return run;
}

}  // namespace gameplan
