// The receding-horizon loop among replayed people (mpc/replay.hpp): the robots plan around
// the people's predicted paths, execute their first controls, and the recording moves on.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "gameplan/io/parameters.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/mpc/replay.hpp"

namespace gameplan {

namespace {

using Clock = std::chrono::steady_clock;

/// The agents with a planar position (the robots), and their position's entries.
struct Robot {
  int agent, x, y;  // joint-state indices of its position
};

std::vector<Robot> robots_of(const Game& g) {
  std::vector<Robot> out;
  const std::vector<int> off = g.state_offsets();
  for (int i = 0; i < g.num_agents(); ++i) {
    const auto& pos = g.agents[static_cast<size_t>(i)].dynamics->position_indices();
    if (pos.size() >= 2) out.push_back({i, off[static_cast<size_t>(i)] + pos[0], off[static_cast<size_t>(i)] + pos[1]});
  }
  if (out.empty()) throw std::invalid_argument("replay: the scenario has no agent with a planar position to plan for");
  return out;
}

/// The game with its robots moved: their starts' centroid to the draw's start and their goals'
/// to its goal, unicycles and cars turned toward the goal.
Game placed(const Game& game, const EpisodeDraw& d) {
  Game g = game;
  Eigen::Vector2d start = Eigen::Vector2d::Zero(), goal = Eigen::Vector2d::Zero();
  int n = 0;
  for (const Agent& a : g.agents) {
    const auto& pos = a.dynamics->position_indices();
    if (pos.size() < 2 || a.cost.reference.cols() != 1) continue;
    start += Eigen::Vector2d(a.initial_state(pos[0]), a.initial_state(pos[1]));
    goal += Eigen::Vector2d(a.cost.reference(pos[0], 0), a.cost.reference(pos[1], 0));
    ++n;
  }
  if (n == 0) throw std::invalid_argument("replay: no robot has a goal");
  const Eigen::Vector2d shift_start = d.start - start / n, shift_goal = d.goal - goal / n;
  const double heading = std::atan2(d.goal.y() - d.start.y(), d.goal.x() - d.start.x());
  for (Agent& a : g.agents) {
    const auto& pos = a.dynamics->position_indices();
    if (pos.size() < 2) continue;
    a.initial_state(pos[0]) += shift_start.x();
    a.initial_state(pos[1]) += shift_start.y();
    if (a.cost.reference.cols() == 1) {
      a.cost.reference(pos[0], 0) += shift_goal.x();
      a.cost.reference(pos[1], 0) += shift_goal.y();
    }
    const std::string type = a.dynamics->type_name();
    if (type == "unicycle" || type == "car") {
      a.initial_state(2) = heading;
      if (a.cost.reference.cols() == 1) a.cost.reference(2, 0) = heading;
    }
  }
  return g;
}

/// The people to predict at time t: those within the radius of a robot, nearest first.
std::vector<ReplayWorld::Person> visible(const std::vector<ReplayWorld::Person>& present, const Vec& x,
                                         const std::vector<Robot>& robots,
                                         double radius, int slots) {
  std::vector<std::pair<double, ReplayWorld::Person>> near;
  for (const auto& p : present) {
    double d = INFINITY;
    for (const Robot& r : robots) d = std::min(d, (Eigen::Vector2d(x(r.x), x(r.y)) - p.position).norm());
    if (d <= radius) near.emplace_back(d, p);
  }
  std::sort(near.begin(), near.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<ReplayWorld::Person> out;
  for (size_t i = 0; i < near.size() && static_cast<int>(i) < slots; ++i) out.push_back(near[i].second);
  return out;
}

/// Each visible person's velocity from its observations now and one control period ago
/// (standing when it was not there then).
std::vector<Eigen::Vector2d> observed_velocities(const std::vector<ReplayWorld::Person>& earlier,
                                                 const std::vector<ReplayWorld::Person>& people, double dt) {
  std::vector<Eigen::Vector2d> v(people.size(), Eigen::Vector2d::Zero());
  for (size_t i = 0; i < people.size(); ++i)
    for (const auto& q : earlier)
      if (q.id == people[i].id) v[i] = (people[i].position - q.position) / dt;
  return v;
}

/// Each visible person's path over the horizon (2 x (H+1)) at its observed velocity.
std::vector<Mat> constant_velocity_paths(const std::vector<ReplayWorld::Person>& people,
                                         const std::vector<Eigen::Vector2d>& velocity, int H, double dt) {
  std::vector<Mat> paths(people.size(), Mat(2, H + 1));
  for (size_t i = 0; i < people.size(); ++i)
    for (int k = 0; k <= H; ++k) paths[i].col(k) = people[i].position + k * dt * velocity[i];
  return paths;
}

/// The people's equilibrium among themselves over the horizon (2 x (H+1) per person): the
/// planner's game at people_share 0 solved by blocks. With no share of the robot-person
/// constraints, the people's stationarity does not see the robots (with_person_slots' limit as
/// the share goes to 0): their part of the game is the pedestrian game of the visible people
/// alone (predict_window, component by component), the robots' part a plan around its answer.
std::vector<Mat> equilibrium_paths(const PedestrianModel& model, const std::vector<ReplayWorld::Person>& people,
                                   const std::vector<Eigen::Vector2d>& velocity, int H, double dt) {
  if (people.size() < 2) return constant_velocity_paths(people, velocity, H, dt);  // alone: its equilibrium
  TrackWindow win;
  for (size_t i = 0; i < people.size(); ++i) {
    Mat P = Mat::Constant(2, 2 + H, std::nan(""));
    P.col(0) = people[i].position - dt * velocity[i];
    P.col(1) = people[i].position;
    win.pedestrians.push_back(people[i].id);
    win.positions.push_back(P);
    win.scored.push_back(false);
  }
  const WindowPrediction wp = predict_window(model, win, 2, H, dt);
  std::vector<Mat> paths(people.size(), Mat(2, H + 1));
  for (size_t i = 0; i < people.size(); ++i) {
    paths[i].col(0) = people[i].position;
    paths[i].rightCols(H) = wp.positions[i];  // constant velocity where its solve failed
  }
  return paths;
}

/// The visible people's recorded future over the horizon (2 x (H+1) each; one who leaves the
/// recording stays where it was last).
std::vector<Mat> recorded_paths(const ReplayWorld& world, double t, const std::vector<ReplayWorld::Person>& people,
                                int H, double dt) {
  std::vector<Mat> paths(people.size(), Mat(2, H + 1));
  for (size_t i = 0; i < people.size(); ++i) paths[i].col(0) = people[i].position;
  for (int j = 1; j <= H; ++j) {
    const std::vector<ReplayWorld::Person> later = world.at(t + j * dt);
    for (size_t i = 0; i < people.size(); ++i) {
      paths[i].col(j) = paths[i].col(j - 1);
      for (const auto& q : later)
        if (q.id == people[i].id) paths[i].col(j) = q.position;
    }
  }
  return paths;
}

constexpr double kParked = 1e6;  // m: where an empty person slot waits (its pair terms culled)

/// The planner's game for game predictions, the people as agents beside the robots: the
/// robots, then `slots` pedestrians of the model, every pair of them paying the
/// model's proximity cost, and every robot at least `clearance` from each, a shared hard
/// constraint. The people's costs are divided by `people_share`: the game is the same (each
/// person's best response does not change with a factor on its own cost), but the potential's
/// minimiser is the generalized Nash equilibrium whose people carry that share of the shared
/// constraints' multipliers, the robots the rest (1: the variational equilibrium, where people
/// make way as much as the robots; small: people who barely yield, as recorded people do not).
Game with_person_slots(const Game& robots, const PedestrianModel& model, int slots, double clearance,
                       double people_share) {
  Game g = robots;
  const int R = robots.num_agents();
  PedestrianModel m = model;
  for (double* w : {&m.path, &m.velocity, &m.terminal, &m.acceleration, &m.coefficient}) *w /= people_share;
  for (int s = 0; s < slots; ++s) {
    Agent a = pedestrian_agent(m, "person slot " + std::to_string(s), Eigen::Vector2d(kParked, kParked + 10.0 * s),
                               Eigen::Vector2d::Zero(), 0, g.dt);  // a goal: one reference column
    g.agents.push_back(std::move(a));
  }
  for (int i = R; i < R + slots; ++i)
    for (int j = i + 1; j < R + slots && m.coefficient > 0; ++j) {
      Interaction in;
      in.i = i;
      in.j = j;
      in.d_m = m.range;
      in.c_ij.assign(static_cast<size_t>(g.horizon + 1), m.coefficient);
      in.c_ji = in.c_ij;
      g.interactions.push_back(std::move(in));
    }
  for (int r = 0; r < R; ++r) {
    if (robots.agents[static_cast<size_t>(r)].dynamics->position_indices().size() < 2) continue;
    for (int s = R; s < R + slots; ++s) {
      SharedConstraint c;
      c.kind = SharedConstraint::Kind::MinDistance;
      c.agents = {r, s};
      c.distance = clearance;
      g.constraints.push_back(std::move(c));
    }
  }
  return g;
}

/// Which person each slot of the planner's game stands for, kept while the person stays
/// visible (so that the warm start still fits it); -1: empty.
struct SlotAssignment {
  std::vector<int> id;
  explicit SlotAssignment(int slots) : id(static_cast<size_t>(slots), -1) {}
  /// Assigns the visible people (at most one per slot); returns the slots whose person changed.
  std::vector<int> assign(const std::vector<ReplayWorld::Person>& people) {
    std::vector<int> changed;
    for (size_t s = 0; s < id.size(); ++s) {
      const bool stays = std::any_of(people.begin(), people.end(), [&](const auto& p) { return p.id == id[s]; });
      if (!stays && id[s] >= 0) {
        id[s] = -1;
        changed.push_back(static_cast<int>(s));
      }
    }
    for (const auto& p : people) {
      if (std::find(id.begin(), id.end(), p.id) != id.end()) continue;
      const auto free = std::find(id.begin(), id.end(), -1);
      *free = p.id;  // people.size() <= slots
      const int s = static_cast<int>(free - id.begin());
      if (std::find(changed.begin(), changed.end(), s) == changed.end()) changed.push_back(s);
    }
    return changed;
  }
};

/// The planner's state and references for this step: the robots' state x, then each slot's
/// person where it is observed, tracking its constant-velocity path (the model's goal rule); an
/// empty slot waits far away. R: the robots (the first agents).
void fill_person_slots(RecedingHorizonPlanner& planner, SlotAssignment& slots, const std::vector<ReplayWorld::Person>& people,
                       const std::vector<Eigen::Vector2d>& velocity, int R, const Vec& x, Vec& x_planned) {
  const Game& g = planner.game();
  const int nx = static_cast<int>(x.size());
  for (int s : slots.assign(people)) planner.forget_agent(R + s);
  x_planned.head(nx) = x;
  for (size_t s = 0; s < slots.id.size(); ++s) {
    Eigen::Vector2d p(kParked, kParked + 10.0 * static_cast<double>(s)), v = Eigen::Vector2d::Zero();
    for (size_t i = 0; i < people.size(); ++i)
      if (people[i].id == slots.id[s]) p = people[i].position, v = velocity[i];
    x_planned.segment<4>(nx + 4 * static_cast<Eigen::Index>(s)) << p, v;
    planner.set_reference(R + static_cast<int>(s), pedestrian_reference(p, v, g.horizon, g.dt));
  }
}

}  // namespace

ReplayEpisode run_replay_episode(const Game& game, const Tracks& tracks, const EpisodeDraw& draw,
                                 const ReplayRunOptions& o) {
  if (o.max_steps < 1 || o.slots < 1 || !(o.prediction_radius > 0) || !(o.robot_radius >= 0) ||
      !(o.person_radius >= 0) || !(o.goal_tolerance > 0) || !(o.people_share >= 0 && o.people_share <= 1))
    throw std::invalid_argument("replay: steps, slots, the prediction radius and the goal tolerance must be positive, the people's share in [0, 1]");
  const Game g = placed(game, draw);
  const std::vector<Robot> robots = robots_of(g);
  // The people in the planner's game: solved with the robots, or at people_share 0 by blocks
  // (equilibrium_paths): a person's part then does not see the robots. (One solve with
  // one-sided rows on free agents was tried: its steps do not follow the merit function and it
  // stalls.)
  const bool by_game = o.prediction == ReplayPrediction::Game;
  const bool joint = by_game && o.people_share > 0;
  const int R = g.num_agents(), nx = g.joint_state_dim(), nu = g.joint_control_dim();
  MpcOptions po = o.planner;
  if (joint) {
    // The people as agents of the planner's game: slots after the robots.
    po.obstacle_slots = 0;
    po.predicted_agents.assign(static_cast<size_t>(R + o.slots), true);
    po.margin_agents.assign(static_cast<size_t>(R + o.slots), false);
    for (int i = 0; i < R; ++i) po.predicted_agents[static_cast<size_t>(i)] = false, po.margin_agents[static_cast<size_t>(i)] = true;
    if (!po.reference_speed.empty()) po.reference_speed.resize(static_cast<size_t>(R + o.slots), 0.0);
  } else {
    po.obstacle_slots = o.slots;
    po.obstacle_clearance = o.robot_radius + o.person_radius;
  }
  const Game planned = joint ? with_person_slots(g, o.model, o.slots, o.robot_radius + o.person_radius, o.people_share) : g;
  RecedingHorizonPlanner planner(planned, po);
  SlotAssignment slots(o.slots);
  const ReplayWorld world(tracks, draw.start_frame);
  const double dt = g.dt;
  const int H = g.horizon;
  ReplayEpisode ep;
  ep.draw = draw;
  Vec x = g.joint_initial_state();
  Vec x_planned(planned.joint_state_dim());
  std::vector<Mat> robot_paths(robots.size(), Mat(2, o.max_steps + 1));
  const auto at_goal = [&](const Vec& s) {
    for (const Robot& r : robots) {
      const Vec& goal = planner.goal(r.agent);
      const auto& pos = g.agents[static_cast<size_t>(r.agent)].dynamics->position_indices();
      if ((Eigen::Vector2d(s(r.x), s(r.y)) - Eigen::Vector2d(goal(pos[0]), goal(pos[1]))).norm() > o.goal_tolerance)
        return false;
    }
    return true;
  };
  std::vector<ReplayStep> steps;
  std::vector<ReplayWorld::Person> before = world.at(-dt), next = world.at(0.0);
  int k = 0;
  for (size_t r = 0; r < robots.size(); ++r) robot_paths[r].col(0) << x(robots[r].x), x(robots[r].y);
  for (; k < o.max_steps && !at_goal(x); ++k) {
    const double t = k * dt;
    const auto t0 = Clock::now();  // a step's time: the people's prediction and the plan
    // The people one control period ago, now and at the step's end (each asked of the world once).
    const std::vector<ReplayWorld::Person> now = std::move(next);
    next = world.at(t + dt);
    const auto people = visible(now, x, robots, o.prediction_radius, o.slots);
    const std::vector<Eigen::Vector2d> velocity = observed_velocities(before, people, dt);
    std::vector<Mat> predicted;
    if (joint) {
      fill_person_slots(planner, slots, people, velocity, R, x, x_planned);
    } else {
      predicted = by_game ? equilibrium_paths(o.model, people, velocity, H, dt)
                  : o.prediction == ReplayPrediction::Recorded ? recorded_paths(world, t, people, H, dt)
                                                               : constant_velocity_paths(people, velocity, H, dt);
      planner.set_obstacles(predicted);
      x_planned = x;
    }
    const PlanStep p = planner.solve(x_planned, k);
    ep.step_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    if (joint)
      for (int s = 0; s < o.slots; ++s)
        if (slots.id[static_cast<size_t>(s)] >= 0) predicted.push_back(planner.plan().X.middleRows(nx + 4 * s, 2));
    if (p.flagged) {
      ++ep.flagged;
      ++ep.flagged_causes[p.status == SolveStatus::Converged ? "violation" : to_string(p.status)];
    }
    if (o.record_frames) {
      ReplayFrame f;
      f.t = t;
      f.robots.resize(2 * static_cast<Eigen::Index>(robots.size()));
      for (size_t r = 0; r < robots.size(); ++r) f.robots.segment<2>(2 * static_cast<Eigen::Index>(r)) << x(robots[r].x), x(robots[r].y);
      f.plan.resize(2, H + 1);
      for (int j = 0; j <= H; ++j) f.plan.col(j) << planner.plan().X(robots[0].x, j), planner.plan().X(robots[0].y, j);
      for (const auto& person : now) f.people.push_back(person.position);
      f.predicted = std::move(predicted);
      ep.frames.push_back(std::move(f));
    }
    x = g.step_agents(x, planner.plan().U.col(0).head(nu));
    ep.max_rod_error = std::max(ep.max_rod_error, rod_error(g, x));
    for (size_t r = 0; r < robots.size(); ++r) robot_paths[r].col(k + 1) << x(robots[r].x), x(robots[r].y);
    // The people present at both ends of the step, for its clearance.
    ReplayStep st;
    for (const auto& a : now)
      for (const auto& b : next)
        if (a.id == b.id) {
          st.ids.push_back(a.id);
          st.from.push_back(a.position);
          st.to.push_back(b.position);
          st.recorded_for.push_back(a.recorded_for);
        }
    steps.push_back(std::move(st));
    before = now;
    if (o.on_step) o.on_step(k + 1);
  }
  ep.steps = k;
  // Each robot's scores; the episode's: a step collides when a robot's does.
  std::vector<char> collided(static_cast<size_t>(k), 0);
  for (size_t r = 0; r < robots.size(); ++r) {
    const Vec& goal = planner.goal(robots[r].agent);
    const auto& pos = g.agents[static_cast<size_t>(robots[r].agent)].dynamics->position_indices();
    const EpisodeScores s = score_episode(robot_paths[r].leftCols(k + 1), steps, dt, Eigen::Vector2d(goal(pos[0]), goal(pos[1])),
                                          o.goal_tolerance, o.robot_radius, o.person_radius);
    // 1 (a collision with someone seen) wins over 2 (only on appearance).
    for (int j = 0; j < k; ++j) {
      char& c = collided[static_cast<size_t>(j)];
      const char r = s.collided[static_cast<size_t>(j)];
      if (r == 1 || (r == 2 && c == 0)) c = r;
    }
    if (r == 0) {
      ep.scores = s;
      ep.robot_positions = robot_paths[r].leftCols(k + 1);
    } else {
      ep.scores.reached_goal = ep.scores.reached_goal && s.reached_goal;
      ep.scores.min_distance = std::min(ep.scores.min_distance, s.min_distance);
      ep.scores.time_to_goal = std::max(ep.scores.time_to_goal, s.time_to_goal);
    }
  }
  ep.scores.collisions_on_appearance = static_cast<int>(std::count(collided.begin(), collided.end(), 2));
  ep.scores.collisions = static_cast<int>(std::count(collided.begin(), collided.end(), 1)) + ep.scores.collisions_on_appearance;
  ep.scores.collided = collided;
  ep.scores.success = ep.scores.reached_goal && ep.scores.collisions == 0;
  return ep;
}

std::string to_string(ReplayPrediction prediction) {
  switch (prediction) {
    case ReplayPrediction::Game: return "game";
    case ReplayPrediction::Recorded: return "recorded";
    case ReplayPrediction::ConstantVelocity: break;
  }
  return "constant_velocity";
}

ReplayRunOptions replay_run_options(const Scenario& sc) {
  const MpcSettings& m = sc.mpc;
  if (!m.replay) throw std::invalid_argument(sc.source + ": mpc.people is not a replay ({replay: {file: ...}})");
  ReplayRunOptions o;
  o.planner = mpc_run_options(sc).planner;
  o.max_steps = m.steps;
  o.goal_tolerance = m.goal_tolerance;
  o.robot_radius = m.robot_radius;
  o.person_radius = m.replay->radius;
  o.prediction_radius = m.prediction_radius;
  o.people_share = m.people_share;
  for (ReplayPrediction p : {ReplayPrediction::Game, ReplayPrediction::Recorded})
    if (m.prediction == to_string(p)) o.prediction = p;  // else constant velocity, the default
  if (o.prediction == ReplayPrediction::Game)
    o.model = m.model.empty() ? parse_pedestrian_model(default_pedestrian_model_text(), "the default pedestrian model")
                              : parse_pedestrian_model(read_text_file(m.model), m.model);
  return o;
}

}  // namespace gameplan
