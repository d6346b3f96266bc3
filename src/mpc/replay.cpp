#include "gameplan/mpc/replay.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <stdexcept>
#include <string>

#include "gameplan/io/scenario.hpp"

namespace gameplan {

namespace {

/// Uniform in (0, 1) from mt19937's 32-bit output: the same numbers on every platform (the
/// standard library's distributions differ between implementations).
double uniform(std::mt19937& rng) { return (static_cast<double>(rng()) + 0.5) / 4294967296.0; }

double seconds(const Tracks& t, int frames) { return static_cast<double>(frames) / t.frame_step * t.dt; }

}  // namespace

ReplayWorld::ReplayWorld(const Tracks& tracks, int start_frame) {
  if (!std::binary_search(tracks.frames.begin(), tracks.frames.end(), start_frame))
    throw ScenarioError(tracks.source + ": frame " + std::to_string(start_frame) +
                        " is not annotated (the replay starts at an annotated frame)");
  std::map<int, Track> by_id;
  box_.setEmpty();
  for (const auto& [frame, people] : tracks.positions)
    for (const auto& [id, p] : people) {
      Track& tr = by_id[id];
      tr.id = id;
      tr.times.push_back(seconds(tracks, frame - start_frame));
      tr.points.push_back(p);
      box_.extend(p);
    }
  for (auto& [id, tr] : by_id)
    if (tr.times.back() >= 0.0) tracks_.push_back(std::move(tr));  // gone before the start: never seen
  duration_ = seconds(tracks, tracks.frames.back() - start_frame);
}

std::vector<ReplayWorld::Person> ReplayWorld::at(double t) const {
  std::vector<Person> out;
  for (const Track& tr : tracks_) {
    if (t < tr.times.front() || t > tr.times.back()) continue;
    Person p;
    p.id = tr.id;
    p.recorded_for = t - tr.times.front();
    if (tr.times.size() == 1) {
      p.position = tr.points.front();
      p.velocity.setZero();
    } else {
      // The segment [k, k + 1] that holds t (the last one at the final annotation).
      size_t k = static_cast<size_t>(std::upper_bound(tr.times.begin(), tr.times.end(), t) - tr.times.begin());
      k = std::min(std::max<size_t>(k, 1), tr.times.size() - 1) - 1;
      const double span = tr.times[k + 1] - tr.times[k];
      const double s = (t - tr.times[k]) / span;
      p.position = tr.points[k] + s * (tr.points[k + 1] - tr.points[k]);
      p.velocity = (tr.points[k + 1] - tr.points[k]) / span;
    }
    out.push_back(p);
  }
  return out;
}

std::vector<EpisodeDraw> draw_episodes(const Tracks& tracks, int count, unsigned seed, double time_limit,
                                       int first_frame, double min_separation) {
  std::vector<int> eligible;
  for (int f : tracks.frames)
    if (f >= first_frame && seconds(tracks, tracks.frames.back() - f) >= time_limit) eligible.push_back(f);
  if (eligible.empty())
    throw std::invalid_argument(tracks.source + ": no annotated frame from " + std::to_string(first_frame) +
                                " on leaves " + std::to_string(time_limit) + " s of data for an episode");
  Eigen::AlignedBox2d box;
  box.setEmpty();
  for (const auto& [frame, people] : tracks.positions)
    for (const auto& [id, p] : people) box.extend(p);
  const Eigen::Vector2d lo = box.min(), hi = box.max();
  std::mt19937 rng(seed);
  std::vector<EpisodeDraw> out;
  for (int e = 0; e < count; ++e) {
    EpisodeDraw d;
    d.start_frame = eligible[std::min(eligible.size() - 1, static_cast<size_t>(uniform(rng) * eligible.size()))];
    bool drawn = false;
    for (int attempt = 0; attempt < 100 && !drawn; ++attempt) {
      const int axis = uniform(rng) < 0.5 ? 0 : 1;  // 0: the left and right sides, 1: bottom and top
      const bool flip = uniform(rng) < 0.5;
      const int other = 1 - axis;
      const auto along = [&] { return lo(other) + 0.5 + uniform(rng) * std::max(hi(other) - lo(other) - 1.0, 0.0); };
      d.start(axis) = flip ? hi(axis) - 0.5 : lo(axis) + 0.5;
      d.goal(axis) = flip ? lo(axis) + 0.5 : hi(axis) - 0.5;
      d.start(other) = along();
      d.goal(other) = along();
      drawn = (d.goal - d.start).norm() >= min_separation;
    }
    if (!drawn)
      throw std::invalid_argument(tracks.source + ": the walkable box (" + std::to_string(hi(0) - lo(0)) + " x " +
                                  std::to_string(hi(1) - lo(1)) + " m) has no opposite sides " +
                                  std::to_string(min_separation) + " m apart");
    out.push_back(d);
  }
  return out;
}

double clearance_between(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1, const Eigen::Vector2d& q0,
                         const Eigen::Vector2d& q1, double radius) {
  const Eigen::Vector2d r0 = p0 - q0, d = (p1 - q1) - r0;
  const double dd = d.squaredNorm();
  const double s = dd > 0 ? std::clamp(-r0.dot(d) / dd, 0.0, 1.0) : 0.0;
  return (r0 + s * d).norm() - radius;
}

EpisodeScores score_episode(const Mat& robot, const std::vector<ReplayStep>& people, double dt,
                            const Eigen::Vector2d& goal, double goal_tolerance, double robot_radius,
                            double person_radius) {
  if (robot.rows() != 2 || robot.cols() < 1 || static_cast<Eigen::Index>(people.size()) != robot.cols() - 1)
    throw std::invalid_argument("score_episode: 2 x (K+1) robot positions and K steps of people are needed");
  EpisodeScores s;
  const int K = static_cast<int>(robot.cols()) - 1;
  const double radius = robot_radius + person_radius;
  s.min_distance = std::numeric_limits<double>::infinity();
  s.collided.assign(static_cast<size_t>(K), 0);
  // The people in contact at the previous step, and whether that contact began on their
  // appearance (the whole contact counts as it began).
  std::map<int, bool> contact, next;
  for (int k = 0; k < K; ++k) {
    const ReplayStep& st = people[static_cast<size_t>(k)];
    bool hit = false, seen = false;  // seen: a collision with someone recorded long enough to see
    next.clear();
    for (size_t j = 0; j < st.ids.size(); ++j) {
      const double c = clearance_between(robot.col(k), robot.col(k + 1), st.from[j], st.to[j], radius);
      s.min_distance = std::min(s.min_distance, c + radius);
      if (!(c < 0.0)) continue;
      const auto before = contact.find(st.ids[j]);
      const bool on_appearance = before != contact.end()
                                     ? before->second
                                     : !st.recorded_for.empty() && st.recorded_for[j] < kAppearanceTime;
      next[st.ids[j]] = on_appearance;
      hit = true;
      seen = seen || !on_appearance;
    }
    contact.swap(next);
    s.collisions += hit;
    s.collisions_on_appearance += hit && !seen;
    s.collided[static_cast<size_t>(k)] = hit ? (seen ? 1 : 2) : 0;
  }
  int end = K;  // the first step at the goal
  for (int k = 0; k <= K; ++k)
    if ((robot.col(k) - goal).norm() <= goal_tolerance) {
      end = k;
      s.reached_goal = true;
      break;
    }
  s.success = s.reached_goal && s.collisions == 0;
  s.time_to_goal = s.reached_goal ? end * dt : std::numeric_limits<double>::quiet_NaN();
  double turning = 0.0;
  int moving = 0;
  for (int k = 0; k < end; ++k) {
    const Eigen::Vector2d step = robot.col(k + 1) - robot.col(k), to_goal = goal - robot.col(k);
    s.path_length += step.norm();
    if (step.norm() > 1e-9 && to_goal.norm() > 1e-9) {
      turning += std::acos(std::clamp(step.dot(to_goal) / (step.norm() * to_goal.norm()), -1.0, 1.0));
      ++moving;
    }
  }
  s.path_irregularity = moving > 0 ? turning / moving : 0.0;
  int n = 0;
  for (int k = 0; k + 3 <= end; ++k, ++n) {
    const Eigen::Vector2d j = (robot.col(k + 3) - 3.0 * robot.col(k + 2) + 3.0 * robot.col(k + 1) - robot.col(k)) /
                              (dt * dt * dt);
    s.jerk += j.squaredNorm();
  }
  if (n > 0) s.jerk /= n;
  return s;
}

}  // namespace gameplan
