#pragma once
// People from data: a pedestrian game of recorded scenes, its population parameters fitted to
// tracks, and its equilibria as predictions scored against constant velocity and social force.
//
// The game of a window: the pedestrians present at its last observed step are the agents, each
// a planar double integrator (position, velocity; acceleration as control) starting from its
// last observed position and velocity (from its last two positions). Each prefers to go on as
// it went (the rule for the goal): it tracks the constant-velocity path from where it is, with
// weights on the path, its velocity and the end point, pays for acceleration, and pays the
// paper's proximity cost within a range of each other pedestrian, the same coefficient for all
// (an exact potential game, Lemmas 4 and 5). Pedestrians walking together (close and moving
// alike at the last observation) pay nothing for each other's closeness. With no one near, the
// equilibrium is constant velocity itself; the interaction bends it.
#include <string>
#include <vector>

#include "gameplan/equilibrium.hpp"
#include "gameplan/fit/fit.hpp"
#include "gameplan/io/parameters.hpp"
#include "gameplan/io/tracks.hpp"

namespace gameplan {

struct PedestrianModel {
  double path = 1.0, velocity = 1.0, terminal = 1.0, acceleration = 1.0;  // weights
  double coefficient = 10.0, range = 1.0;                                 // proximity: c, d_m (m)
  double group_distance = 1.5, group_speed_difference = 0.5;              // m, m/s
  /// The model's numbers by path in its file (pedestrian_model.weights.path, ...).
  static const std::vector<std::string>& paths();
  /// The paths `gameplan fit --tracks` estimates by default (acceleration stays 1: only the
  /// weights' ratios matter).
  static const std::vector<std::string>& fitted_by_default();
  double get(const std::string& path) const;
  /// Throws ScenarioError for a path that is not one of paths().
  void set(const std::string& path, double value);
};

/// The model file (YAML, `pedestrian_model:` and an optional `fit:` section); throws
/// ScenarioError naming the key for an unknown key or a value outside its range.
PedestrianModel parse_pedestrian_model(const std::string& text, const std::string& source);
/// The paths a model file's `fit.parameters` names (PedestrianModel::fitted_by_default() without
/// that section); throws ScenarioError for a path the model does not have.
std::vector<std::string> model_fit_paths(const std::string& text, const std::string& source);
/// The default model's file text (with comments): the start of a fit without --model.
std::string default_pedestrian_model_text();

/// One pedestrian of the model: a planar double integrator (position, velocity) at p0 moving at
/// v0, its weights the model's, tracking its constant-velocity path (the goal rule) over
/// `predict` steps.
Agent pedestrian_agent(const PedestrianModel& model, const std::string& name, const Eigen::Vector2d& p0,
                       const Eigen::Vector2d& v0, int predict, double dt);
/// That path as the agent's reference: 4 x (predict+1) columns (p0 + k dt v0, v0).
Mat pedestrian_reference(const Eigen::Vector2d& p0, const Eigen::Vector2d& v0, int predict, double dt);

/// The game of a window: agents, their starts and their constant-velocity references.
Game window_game(const PedestrianModel& model, const TrackWindow& window, int observe, int predict, double dt);

/// A window's prediction: the equilibrium's positions per pedestrian (2 x predict; constant
/// velocity where the solve failed), solved component by component. Pedestrians whose
/// constant-velocity paths stay beyond the range of each other's pay no proximity
/// cost, so the potential separates and each group is a game of its own (alone: constant
/// velocity, no solve); components whose answers come within the range are merged and solved
/// again, so the answer is the whole window's equilibrium.
struct WindowPrediction {
  bool ok = false;                // every component's solve converged
  std::vector<Mat> positions;
  /// Per pedestrian: its positions in its component's further equilibria (best_of > 1: the
  /// equilibrium search's, lowest potential first, at most best_of - 1).
  std::vector<std::vector<Mat>> alternatives;
  int components = 0, solves = 0, largest = 0;  // the largest component solved (pedestrians)
  double time_ms = 0.0;
};
WindowPrediction predict_window(const PedestrianModel& model, const TrackWindow& window, int observe, int predict,
                                double dt, const EquilibriumOptions& solve = {}, int best_of = 1);

struct PredictionScores {
  int windows = 0, pedestrians = 0;  // scored pedestrian-windows
  double ade = 0.0, fde = 0.0;
};

struct PredictionReport {
  PredictionScores model, constant_velocity, social_force;
  /// The same on the windows where two pedestrians come within 1 m during the prediction.
  PredictionScores model_interacting, constant_velocity_interacting, social_force_interacting;
  /// The best of up to `best_of` equilibria per window (PredictOptions::best_of > 1): each
  /// pedestrian's lowest ADE and lowest FDE over them; the single lowest potential's otherwise.
  int best_of = 1;
  PredictionScores best_of_k, best_of_k_interacting;
  int failed = 0;                   // windows whose equilibrium did not converge (scored as constant velocity)
  std::vector<double> window_ms;    // the equilibrium solve of each window
  /// The window with the most pedestrians within 1 m of each other: observed, predicted
  /// (model, constant velocity) and true positions per pedestrian, for a figure.
  struct Example {
    std::string scene;
    std::vector<Mat> observed, predicted, constant_velocity, truth;
  } example;
};

struct PredictOptions {
  int observe = 8, predict = 12;
  /// Every stride-th window (1: all of them, the protocol).
  int stride = 1;
  /// K > 1: also the best of up to K equilibria of each window (the equilibrium search).
  int best_of = 1;
  EquilibriumOptions solve;
  std::function<void(int done, int windows)> progress;
};

/// Predicts every window of the scenes and scores it (and the baselines) against the truth.
PredictionReport predict_tracks(const PedestrianModel& model, const std::vector<Tracks>& scenes,
                                const PredictOptions& options = {});

/// The population's parameters (paths of the model file) fitted to the windows of the scenes:
/// the scored pedestrians' true future positions. At most `max_windows` windows, those with the
/// most interaction first (the parameters of the proximity cost are seen only there).
struct TrackFitOptions {
  int observe = 8, predict = 12, max_windows = 200;
  FitOptions fit;
};
FitResult fit_pedestrian_model(const NumberDocument& model_file, const std::vector<std::string>& paths,
                               const std::vector<Tracks>& scenes, const TrackFitOptions& options = {});

}  // namespace gameplan
