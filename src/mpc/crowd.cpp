#include "gameplan/mpc/crowd.hpp"

#include <cmath>
#include <stdexcept>

namespace gameplan {

void SocialForceParams::validate() const {
  for (double v : {preferred_speed, max_speed, relaxation_time, repulsion, range, body_radius, robot_clearance})
    if (!(v >= 0) || !std::isfinite(v))
      throw std::invalid_argument("social force: parameters must be finite numbers >= 0");
  if (!(relaxation_time > 0) || !(range > 0))
    throw std::invalid_argument("social force: relaxation_time and range must be > 0");
}

namespace {
// A (r - d)/B exponential push along the unit vector from `from` to `at`.
Eigen::Vector2d repulsion(const Eigen::Vector2d& at, const Eigen::Vector2d& from, double r,
                          const SocialForceParams& p) {
  const Eigen::Vector2d d = at - from;
  const double dist = d.norm();
  if (dist < 1e-9) return Eigen::Vector2d(p.repulsion, 0.0);
  return p.repulsion * std::exp((r - dist) / p.range) * d / dist;
}
}  // namespace

void social_force_step(std::vector<Walker>& walkers, const std::vector<Eigen::Vector2d>& robots,
                       double dt) {
  std::vector<Eigen::Vector2d> accel(walkers.size(), Eigen::Vector2d::Zero());
  for (size_t i = 0; i < walkers.size(); ++i) {
    const Walker& w = walkers[i];
    const SocialForceParams& p = w.params;
    const Eigen::Vector2d to_goal = w.goal - w.position;
    const double dist = to_goal.norm();
    // Slow down over the last half metre instead of orbiting the goal.
    const double speed = p.preferred_speed * std::min(1.0, dist / 0.5);
    const Eigen::Vector2d desired = dist > 1e-9 ? Eigen::Vector2d(speed * to_goal / dist) : Eigen::Vector2d::Zero();
    accel[i] = (desired - w.velocity) / p.relaxation_time;
    for (size_t j = 0; j < walkers.size(); ++j)
      if (j != i)
        accel[i] += repulsion(w.position, walkers[j].position, p.body_radius + walkers[j].params.body_radius, p);
    for (const auto& r : robots) accel[i] += repulsion(w.position, r, p.robot_clearance, p);
  }
  for (size_t i = 0; i < walkers.size(); ++i) {
    Walker& w = walkers[i];
    w.velocity += dt * accel[i];
    const double s = w.velocity.norm();
    if (s > w.params.max_speed) w.velocity *= w.params.max_speed / s;
    w.position += dt * w.velocity;
  }
}

}  // namespace gameplan
