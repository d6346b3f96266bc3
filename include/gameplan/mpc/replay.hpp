#pragma once
// Planning among recorded people (SocNavBench's replay, Biswas et al. 2021): the pedestrians of
// a recorded scene walk as they walked, whatever the robot does, so every collision counts
// against the planner. This header has the replayed world, the draw of an episode's start and
// goal, and the episode's scores; the receding-horizon loop that plans in it is mpc/.
#include <Eigen/Geometry>

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "gameplan/io/tracks.hpp"

namespace gameplan {

/// A recorded scene from one of its frames on. A person is present from its first annotation
/// to its last, its position linear between consecutive annotations (no extrapolation: people
/// enter and leave as in the data); a gap in a person's annotations is walked through linearly.
class ReplayWorld {
 public:
  /// Time 0 is `start_frame` (an annotated frame of the tracks). Throws ScenarioError when it
  /// is not one.
  ReplayWorld(const Tracks& tracks, int start_frame);

  struct Person {
    int id = 0;
    Eigen::Vector2d position, velocity;  // m, m/s (the slope of the segment it is on)
    double recorded_for = 0.0;           // s since its first annotation
  };
  /// The people present at time t (s from the start frame), in id order.
  std::vector<Person> at(double t) const;
  /// The time of the scene's last annotation after the start (s).
  double duration() const { return duration_; }
  /// The data's bounding box: every annotated position of the scene (the walkable area).
  const Eigen::AlignedBox2d& walkable_box() const { return box_; }

 private:
  struct Track {
    int id = 0;
    std::vector<double> times;             // s from the start frame, increasing
    std::vector<Eigen::Vector2d> points;
  };
  std::vector<Track> tracks_;
  Eigen::AlignedBox2d box_;
  double duration_ = 0.0;
};

/// One episode's draw: the start frame and the robot's start and goal.
struct EpisodeDraw {
  int start_frame = 0;
  Eigen::Vector2d start, goal;
};

/// `count` episodes from `seed` (the same seed, the same episodes on every platform): each
/// start frame uniform among the annotated frames from `first_frame` on that leave at least
/// `time_limit` s of data; the start and the goal on opposite sides of the walkable box (a
/// random pair of opposite sides; each point uniform along its side, 0.5 m inside it), at
/// least `min_separation` m apart (redrawn until they are).
std::vector<EpisodeDraw> draw_episodes(const Tracks& tracks, int count, unsigned seed, double time_limit,
                                       int first_frame = 0, double min_separation = 8.0);

/// The least clearance |p(t) - q(t)| - radius while two points move linearly from (p0, q0) to
/// (p1, q1) over one step: exact (the closest approach of the relative motion).
double clearance_between(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1, const Eigen::Vector2d& q0,
                         const Eigen::Vector2d& q1, double radius);

/// An episode's scores from the robot's executed positions (2 x (K+1), one column per control
/// period dt) and the people's positions at the same instants (per step: the people present at
/// both ends of it, by id).
struct EpisodeScores {
  bool reached_goal = false, success = false;  // success: reached, no collision
  /// Steps whose clearance (robot to person, robot radius + person radius) fell below 0 at the
  /// step or between it and the next.
  int collisions = 0;
  /// Of those, the steps whose every collision was with someone on appearance (kAppearanceTime).
  int collisions_on_appearance = 0;
  std::vector<char> collided;      // per step: 0 none, 1 a collision, 2 only on appearance
  double min_distance = 0.0;       // least centre distance to a person (m), between steps included
  double time_to_goal = 0.0;       // s; NaN when not reached
  double path_length = 0.0;        // m, up to the goal (or the end)
  /// SocNavBench's path irregularity: the mean over steps of the angle between the direction of
  /// motion and the direction to the goal (rad).
  double path_irregularity = 0.0;
  /// The mean squared jerk of the position's third difference ((m/s^3)^2), up to the goal.
  double jerk = 0.0;
};

struct ReplayStep {
  std::vector<int> ids;                     // the people present at both ends of the step
  std::vector<Eigen::Vector2d> from, to;    // their positions at its start and its end
  std::vector<double> recorded_for;         // s each had been in the recording at its start (empty: long)
};

/// A collision with someone who had been in the recording for less than this (s) counts as one
/// on appearance: a person the tracker had not shown yet, whom no planner could have seen
/// coming (the recording's annotations are 0.4 s apart: at most one annotation before).
constexpr double kAppearanceTime = 0.5;

EpisodeScores score_episode(const Mat& robot, const std::vector<ReplayStep>& people, double dt,
                            const Eigen::Vector2d& goal, double goal_tolerance, double robot_radius,
                            double person_radius);

}  // namespace gameplan

#include "gameplan/fit/pedestrians.hpp"
#include "gameplan/mpc/receding_horizon.hpp"

namespace gameplan {

/// How the planner predicts the replayed people over its horizon.
enum class ReplayPrediction {
  /// Each person's position extrapolated from its last two observations (one control period
  /// apart), avoided as a moving disc.
  ConstantVelocity,
  /// The recording's own future of the visible people (one who leaves stays where it was last
  /// seen), avoided as moving discs: what no predictor can beat, a measure of how much of the
  /// failures are the prediction's.
  Recorded,
  /// The visible people as agents of the planner's potential game beside the robots: each a
  /// pedestrian of a model fitted by `gameplan fit --tracks` (its weights, its proximity cost
  /// to the other people, its goal rule: going on at its observed velocity), refreshed from
  /// its observations at every step; every robot keeps the clearance from each (shared, hard).
  Game,
};

/// The prediction's name in a scenario file and in outputs: constant_velocity, recorded, game.
std::string to_string(ReplayPrediction prediction);

struct ReplayRunOptions {
  MpcOptions planner;             // its obstacle slots are set from `slots`
  ReplayPrediction prediction = ReplayPrediction::ConstantVelocity;
  PedestrianModel model;          // for ReplayPrediction::Game
  int max_steps = 300;            // the time limit, in control periods
  double goal_tolerance = 0.3;    // m, the robots' positions to their goals
  double robot_radius = 0.3, person_radius = 0.3;  // m
  double prediction_radius = 6.0; // m: the people predicted (nearest first, at most `slots`)
  /// Game predictions: the people's share of the robot-person clearances' multipliers, [0, 1]
  /// (1: the variational equilibrium; 0: people who do not yield, as a replay's: the game then
  /// separates, the people's equilibrium among themselves first, the robots' plan around it;
  /// see with_person_slots in replay_run.cpp).
  double people_share = 0.0;
  int slots = 12;
  /// Keep every step's scene for a figure (ReplayEpisode::frames).
  bool record_frames = false;
  std::function<void(int step)> on_step;
};

/// One step of an episode as a figure draws it.
struct ReplayFrame {
  double t = 0.0;
  Vec robots;                     // the robots' positions (x, y per robot)
  Mat plan;                       // the first robot's planned positions, 2 x (H+1)
  std::vector<Eigen::Vector2d> people;
  std::vector<Mat> predicted;     // the predicted people's paths, 2 x (H+1) each
};

struct ReplayEpisode {
  EpisodeDraw draw;
  EpisodeScores scores;           // the robots together: a step collides when one of them does
  std::vector<double> step_ms;    // each step's prediction and plan
  int flagged = 0;
  std::map<std::string, int> flagged_causes;  // the solver's status, or "violation"
  int steps = 0;
  double max_rod_error = 0.0;     // the robots' distance equalities in the world (m)
  Mat robot_positions;            // the first robot's, 2 x (steps + 1)
  std::vector<ReplayFrame> frames;  // with record_frames
};

/// One episode: the game's agents are the robots, moved to the draw's start (their formation's
/// centroid there, unicycles and cars facing the goal) with their goals moved alike; the
/// recorded people walk from the draw's frame on as recorded. Throws std::invalid_argument when
/// the game cannot be planned (not a WCPDG, an agent without a goal).
ReplayEpisode run_replay_episode(const Game& game, const Tracks& tracks, const EpisodeDraw& draw,
                                 const ReplayRunOptions& options);

struct Scenario;
/// The episodes' options a scenario's `mpc:` section describes (its replay, radii, prediction
/// and model: the model file is read here, and throws ScenarioError naming it).
ReplayRunOptions replay_run_options(const Scenario& scenario);

}  // namespace gameplan
