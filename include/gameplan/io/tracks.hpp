#pragma once
// Recorded pedestrian tracks in (gameplan predict, gameplan fit --tracks), and the windows of
// the trajectory-prediction protocol cut from them.
#include <map>
#include <string>
#include <vector>

#include "gameplan/types.hpp"

namespace gameplan {

/// A scene's tracks: every pedestrian's position at every frame it was annotated in.
struct Tracks {
  std::string source;
  int frame_step = 10;  // between consecutive annotated frames
  double dt = 0.4;      // s between them
  std::vector<int> frames;                                  // sorted, unique
  std::map<int, std::map<int, Eigen::Vector2d>> positions;  // frame -> pedestrian -> (x, y)
};

/// ETH / UCY in the world-coordinate form (`frame  pedestrian  x  y`, whitespace-separated,
/// frames every 10, 0.4 s apart). Throws ScenarioError naming the file and line for a row that
/// is not four numbers, a repeated pedestrian in one frame, or frames off the step.
Tracks read_eth_ucy(const std::string& text, const std::string& source, double dt = 0.4);
Tracks load_eth_ucy(const std::string& path, double dt = 0.4);

/// One window of the protocol: `observe` steps seen, `predict` steps to predict, consecutive
/// annotated frames. Positions are NaN where a pedestrian was not annotated.
struct TrackWindow {
  int first_frame = 0;
  std::vector<int> pedestrians;  // present at the last observed step
  std::vector<Mat> positions;    // per pedestrian: 2 x (observe + predict)
  std::vector<bool> scored;      // present at every step of the window
};

/// Every window (one starting at each annotated frame, Social-GAN's stride) with at least one
/// scored pedestrian.
std::vector<TrackWindow> track_windows(const Tracks& tracks, int observe = 8, int predict = 12);

}  // namespace gameplan
