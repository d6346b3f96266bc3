#pragma once
// Receding-horizon planning with the potential game (the paper's experiment): at every step the
// potential OCP over a short horizon is solved from the current state, the robots apply the
// first control, the world advances one step (people by their own model, which the planner
// does not know), and the previous solution, shifted by one step, is the next initial guess.
// The problem is built once; between solves only its initial state and the agents' tracking
// references move (and goals, when they change mid-run).
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gameplan/equilibrium.hpp"
#include "gameplan/mpc/crowd.hpp"

namespace gameplan {

/// The receding-horizon solver's defaults: Gauss-Newton throughout (no Newton tail). Warm
/// started, every outer iteration is near the solution already, and under a time budget the
/// cheaper, convex model was measured safer: 20 random scenes at 20 ms, 208 flagged steps and
/// worst violation 2.9e-6 without the Newton tail, 251 and 3.1e-4 with it.
inline AltroOptions receding_horizon_altro_options() {
  AltroOptions o;
  o.newton_tail = false;
  return o;
}

struct MpcOptions {
  OcpBackend backend = OcpBackend::Altro;
  AltroOptions altro = receding_horizon_altro_options();
  IpoptOptions ipopt;
  /// Per-solve budget (0 = none). A solve that runs out returns what it has, flagged.
  double time_budget_ms = 0.0;
  /// The IPOPT backend's budget instead (< 0: time_budget_ms).
  double ipopt_time_budget_ms = -1.0;
  /// Each agent's reference moves along the straight line from its start to its goal at this
  /// speed (m/s), ahead of the agent's projection on the line; 0 = the goal itself at every
  /// step (the paper's eq. (cost)). One entry per agent, or empty for all 0.
  std::vector<double> reference_speed;
  bool warm_start = true;
  /// The planner keeps this much more than the required clearance (m) in every collision
  /// constraint (cylinders, minimum distances): the world's people do not move as predicted,
  /// and what they do differently within one step must not bring them inside. The world is
  /// checked against the true clearances.
  double clearance_margin = 0.0;
  /// The agents whose constraints get the margin (per agent; empty = all). A run gives it to
  /// the robots' constraints only: between two people it would only make the planner's
  /// prediction infeasible whenever the world's people walk closer than predicted.
  std::vector<bool> margin_agents;
  /// The agents the planner does not control (per agent; empty = none): the people it predicts.
  /// Their constraints among themselves (people keeping apart, their turn and speed bounds) are
  /// predictions, not promises: they become soft in the plan (Ocp::set_soft), priced at
  /// `prediction_price` times the first step's cost per unit of violation, so that a world
  /// whose people break them does not make the whole plan infeasible. Constraints that involve
  /// a robot stay hard. (Both backends: the ALTRO-style one by bounded multipliers, IPOPT by
  /// slack variables.)
  std::vector<bool> predicted_agents;
  /// Large enough that a prediction that can keep its constraints keeps them (an exact penalty:
  /// the constraints' multipliers stay below it), in units of the first step's cost per metre
  /// (per unit of control for a bound).
  double prediction_price = 100.0;
  /// Moving obstacles the planner keeps its robots away from (recorded people, their paths
  /// predicted by the caller: set_obstacles): this many slots, each a point in the plane, and
  /// every robot's horizontal position at least `obstacle_clearance` (plus clearance_margin)
  /// from each at every step of the horizon (hard: the people do not yield).
  int obstacle_slots = 0;
  double obstacle_clearance = 0.6;
  /// The symmetry-breaking perturbation of a cold start's zero controls.
  double perturbation = 1e-3;
  unsigned seed = 1;
  void validate() const;
};

/// How one receding-horizon solve went.
struct PlanStep {
  SolveStatus status = SolveStatus::MaxIterations;
  int iterations = 0;
  double solve_time_ms = 0.0;
  double cost = 0.0;
  double max_violation = 0.0;   // of the plan returned
  bool warm_started = false;
  /// The solve failed or ran out of time and its plan was worse than the previous plan shifted
  /// by one step, which is returned instead.
  bool used_previous_plan = false;
  /// The flagged plan's controls were moved, step by step, by the least amount that makes every
  /// planned state satisfy the problem's equality constraints (the rod): see project_equalities.
  bool projected = false;
  /// Not a converged, feasible solve: the plan is the best the planner had, not an equilibrium.
  bool flagged = false;
};

class RecedingHorizonPlanner {
 public:
  /// `game` must be a WCPDG whose horizon is the planning horizon; every agent needs a goal
  /// (its cost's reference, one column). Throws std::invalid_argument otherwise.
  RecedingHorizonPlanner(const Game& game, MpcOptions options);
  ~RecedingHorizonPlanner();
  RecedingHorizonPlanner(const RecedingHorizonPlanner&) = delete;
  RecedingHorizonPlanner& operator=(const RecedingHorizonPlanner&) = delete;

  /// Solves over the horizon from joint state x (the world's step `step`, for the references).
  /// The plan is in plan(); its first control is the one to apply.
  PlanStep solve(const Vec& x, int step);
  /// The same from a cold start (zero controls, no multipliers), leaving the warm-start memory
  /// untouched: for measuring cold against warm on the same states.
  PlanStep solve_cold(const Vec& x, int step);
  /// The obstacles of the next solves (at most obstacle_slots; the rest of the slots wait far
  /// away): each one's predicted path, 2 x (H+1), its position now first.
  void set_obstacles(const std::vector<Mat>& paths);
  /// The plan; with obstacle slots its states end with theirs (2 per slot).
  const Trajectory& plan() const { return plan_; }
  /// Moves agent i's goal from `step` on: its line now runs from its position in x to `goal`.
  void set_goal(int agent, const Vec& goal, const Vec& x, int step);
  /// Agent i's reference for the next solve only, instead of the point on its line: the states
  /// (n x (H+1), one column per step of the horizon) its tracking cost pulls it toward.
  void set_reference(int agent, const Mat& reference);
  /// Agent i's controls in the warm start of the next solve set to zero: the agent now stands
  /// for another (a person slot whose person changed), whose motion the old plan does not know.
  void forget_agent(int agent);
  const Game& game() const { return game_; }
  const Vec& goal(int agent) const { return goals_.at(static_cast<size_t>(agent)); }

 private:
  void set_references(const Vec& x, int step);
  PlanStep run_solver(Trajectory& guess, bool warm);
  /// Moves each control u_k of `plan` by the least amount (Gauss-Newton, minimum norm) that
  /// makes x_{k+1} satisfy the state equality constraints, first step first, and rolls the
  /// plan out again; true when a control moved. A time-limited or failed solve can leave the
  /// rod off by 1e-6 .. 1e-4; the robots then still execute a first step that keeps it.
  bool project_equalities(Trajectory& plan);

  void add_obstacle_slots();

  Game game_;
  MpcOptions options_;
  std::vector<int> obstacle_blocks_;  // the slots' fixed blocks in ocp_
  Vec obstacle_x0_;                   // their positions, after the game's joint state
  PotentialAnalysis analysis_;
  std::unique_ptr<Ocp> ocp_;
  std::unique_ptr<AltroSolver> altro_;
  std::unique_ptr<IpoptSolver> ipopt_, cold_ipopt_;
  std::vector<Vec> starts_, goals_;
  std::vector<Mat> given_references_;  // set_reference's, for the next solve (empty: the line)
  std::vector<int> line_step_;
  Trajectory plan_, guess_, previous_, scratch_;
  std::vector<size_t> soft_terms_;  // the constraint terms among predicted agents alone
  struct EqualityProjection;  // the state equalities and project_equalities' workspace
  std::unique_ptr<EqualityProjection> projection_;
  bool have_plan_ = false, have_scale_ = false;
  double scale_ = 1.0;
  Mat reference_;
};

/// A person of the world: which agent, and its social-force parameters.
struct MpcPerson {
  int agent = 0;
  SocialForceParams params;
};

/// A goal that changes during the run.
struct GoalChange {
  int step = 0;
  int agent = 0;
  Vec goal;
};

struct MpcRunOptions {
  MpcOptions planner;
  int steps = 100;
  /// Called after every step with (steps done, steps): a progress display. Empty: nothing.
  std::function<void(int, int)> on_step;
  std::vector<MpcPerson> people;     // the other agents are robots and execute the plan
  std::vector<GoalChange> goal_changes;
  double goal_tolerance = 0.1;       // m
  /// Also solve every step from a cold start (not applied) to report cold against warm.
  bool measure_cold = false;
  /// Decentralised: every robot holds its own planner and sees the other agents' positions
  /// with Gaussian noise of this standard deviation (m); each robot applies its own plan.
  bool decentralized = false;
  double observation_noise = 0.0;
  unsigned seed = 1;
  void validate(const Game& game) const;
};

struct MpcStepRecord {
  int step = 0;
  PlanStep plan;
  std::optional<PlanStep> cold;           // when measure_cold
  double min_clearance = 0.0;             // robots' pairs, world after the step (m; < 0: collision)
  /// The same along the step, the motion from the state before to the state after interpolated
  /// linearly (its least value, which may lie between the two states).
  double min_clearance_between = 0.0;
  double max_violation = 0.0;             // robots' shared constraints, world after the step
  double max_rod_error = 0.0;             // |d - L| of the distance equalities, world
  double plan_drift = 0.0;                // decentralised: largest spread of the copies' plans (m)
  Mat plan_positions;                     // the plan's states, nx x (H+1)
};

struct MpcRun {
  Trajectory executed;                    // the world: X nx x (steps+1), U nu x steps
  std::vector<MpcStepRecord> steps;
  std::vector<bool> reached_goal;         // per agent, at the end
  std::vector<double> goal_distance;      // per agent, at the end (m)
  double min_clearance = 0.0;             // over the run, pairs with a robot in them
  double min_clearance_between = 0.0;     // over the run, the motion between steps interpolated
  double max_violation = 0.0;             // over the run, constraints with a robot in them
  double people_min_clearance = 0.0;      // pairs of people (kept by the world's model, not the planner)
  double max_rod_error = 0.0;
  double max_plan_drift = 0.0;
  int converged_steps = 0, flagged_steps = 0, previous_plan_steps = 0;
};

struct Scenario;
/// The run a scenario's `mpc:` section describes (backend, steps, people, goal changes, ...).
MpcRunOptions mpc_run_options(const Scenario& scenario);

/// A random scene for measuring: every person's start and goal moved uniformly within +-spread
/// (m, horizontally; a unicycle's heading turned to face its new goal), redrawn (at most 100
/// times) while the start violates a shared constraint; the robots stay as they are.
Game perturbed_people(const Game& game, const MpcRunOptions& options, double spread, unsigned seed);

/// The planner of a run: its options with the people as the agents it predicts (their own
/// constraints soft) and the clearance margin on the robots' constraints, unless set already.
MpcOptions run_planner_options(const Game& game, const MpcRunOptions& options);

/// Runs the loop from the game's initial state.
MpcRun run_receding_horizon(const Game& game, const MpcRunOptions& options);

/// Margins of the shared collision constraints at one joint state (m): min over pairs of the
/// distance minus the required one (cylinders: horizontal, while the heights overlap); +inf
/// when there are none. With `robot` not empty, only pairs with a robot in them.
double min_clearance(const Game& game, const Vec& x, const std::vector<bool>& robot = {});
/// The largest |d - L| of the game's distance equalities (the rod) at a joint state (m).
double rod_error(const Game& game, const Vec& x);
/// The least margin while every agent's position moves linearly from x0 to x1 (the motion
/// between two steps interpolated), the same pairs as min_clearance.
double min_clearance_between(const Game& game, const Vec& x0, const Vec& x1, const std::vector<bool>& robot = {});

}  // namespace gameplan
