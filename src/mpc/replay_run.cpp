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

/// Each visible person's path over the horizon (2 x (H+1)), from its observations now and one
/// control period ago.
std::vector<Mat> predict(const std::vector<ReplayWorld::Person>& earlier, const std::vector<ReplayWorld::Person>& people, int H,
                         double dt, const ReplayRunOptions& o) {
  std::vector<Eigen::Vector2d> before(people.size());
  for (size_t i = 0; i < people.size(); ++i) {
    before[i] = people[i].position;  // no earlier observation: standing
    for (const auto& q : earlier)
      if (q.id == people[i].id) before[i] = q.position;
  }
  std::vector<Mat> paths(people.size(), Mat(2, H + 1));
  if (o.prediction == ReplayPrediction::Game && people.size() > 1) {
    // The pedestrian game of the visible people: their last two observations as a window.
    TrackWindow win;
    for (size_t i = 0; i < people.size(); ++i) {
      Mat P = Mat::Constant(2, 2 + H, std::nan(""));
      P.col(0) = before[i];
      P.col(1) = people[i].position;
      win.pedestrians.push_back(people[i].id);
      win.positions.push_back(P);
      win.scored.push_back(false);
    }
    const WindowPrediction wp = predict_window(o.model, win, 2, H, dt);
    for (size_t i = 0; i < people.size(); ++i) {
      paths[i].col(0) = people[i].position;
      paths[i].rightCols(H) = wp.positions[i];  // constant velocity where its solve failed
    }
    return paths;
  }
  for (size_t i = 0; i < people.size(); ++i) {
    const Eigen::Vector2d v = (people[i].position - before[i]) / dt;
    for (int k = 0; k <= H; ++k) paths[i].col(k) = people[i].position + k * dt * v;
  }
  return paths;
}

}  // namespace

ReplayEpisode run_replay_episode(const Game& game, const Tracks& tracks, const EpisodeDraw& draw,
                                 const ReplayRunOptions& o) {
  if (o.max_steps < 1 || o.slots < 1 || !(o.prediction_radius > 0) || !(o.robot_radius >= 0) ||
      !(o.person_radius >= 0) || !(o.goal_tolerance > 0))
    throw std::invalid_argument("replay: steps, slots, the prediction radius and the goal tolerance must be positive");
  const Game g = placed(game, draw);
  const std::vector<Robot> robots = robots_of(g);
  MpcOptions po = o.planner;
  po.obstacle_slots = o.slots;
  po.obstacle_clearance = o.robot_radius + o.person_radius;
  RecedingHorizonPlanner planner(g, po);
  const ReplayWorld world(tracks, draw.start_frame);
  const double dt = g.dt;
  const int H = g.horizon;
  ReplayEpisode ep;
  ep.draw = draw;
  Vec x = g.joint_initial_state();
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
    std::vector<Mat> predicted = predict(before, people, H, dt, o);
    planner.set_obstacles(predicted);
    const PlanStep p = planner.solve(x, k);
    ep.step_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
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
    x = g.step_agents(x, planner.plan().U.col(0));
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
    for (int j = 0; j < k; ++j) collided[static_cast<size_t>(j)] |= s.collided[static_cast<size_t>(j)];
    if (r == 0) {
      ep.scores = s;
      ep.robot_positions = robot_paths[r].leftCols(k + 1);
    } else {
      ep.scores.reached_goal = ep.scores.reached_goal && s.reached_goal;
      ep.scores.min_distance = std::min(ep.scores.min_distance, s.min_distance);
      ep.scores.time_to_goal = std::max(ep.scores.time_to_goal, s.time_to_goal);
    }
  }
  ep.scores.collisions = static_cast<int>(std::count(collided.begin(), collided.end(), 1));
  ep.scores.success = ep.scores.reached_goal && ep.scores.collisions == 0;
  return ep;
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
  o.prediction = m.prediction == "game" ? ReplayPrediction::Game : ReplayPrediction::ConstantVelocity;
  if (o.prediction == ReplayPrediction::Game)
    o.model = m.model.empty() ? parse_pedestrian_model(default_pedestrian_model_text(), "the default pedestrian model")
                              : parse_pedestrian_model(read_text_file(m.model), m.model);
  return o;
}

}  // namespace gameplan
