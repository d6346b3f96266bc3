#pragma once
// Common numeric types. Trajectories are stored column-per-time-step.
#include <Eigen/Core>

namespace gameplan {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using VecRef = Eigen::Ref<Vec>;
using MatRef = Eigen::Ref<Mat>;
using CVecRef = Eigen::Ref<const Vec>;
using CMatRef = Eigen::Ref<const Mat>;

/// A state-control trajectory: X is nx x (T+1), U is nu x T.
struct Trajectory {
  Mat X;
  Mat U;
};

}  // namespace gameplan
