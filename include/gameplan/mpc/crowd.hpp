#pragma once
// The world's people: a social-force model (Helbing & Molnar 1995) that the planner does not
// know. Each person walks toward its goal at a preferred speed, relaxing its velocity toward
// that with a time constant, and is pushed away from the other people and from the robots by
// exponential repulsions; the planner predicts the same people with the game's unicycle model.
#include <vector>

#include "gameplan/types.hpp"

namespace gameplan {

struct SocialForceParams {
  double preferred_speed = 1.2;   // m/s
  double max_speed = 1.5;         // m/s
  double relaxation_time = 0.5;   // s
  double repulsion = 2.0;         // A, m/s^2
  double range = 0.3;             // B, m
  double body_radius = 0.3;       // m (a person to a person: the sum of both)
  double robot_clearance = 0.9;   // m, the distance at which a robot pushes as hard as a touching person
  void validate() const;
};

struct Walker {
  Eigen::Vector2d position, velocity, goal;
  SocialForceParams params;
};

/// Advances every walker by dt (semi-implicit Euler): velocities first, then positions.
/// `robots` are the planar positions of the other agents (drones), which repel the walkers.
void social_force_step(std::vector<Walker>& walkers, const std::vector<Eigen::Vector2d>& robots,
                       double dt);

}  // namespace gameplan
