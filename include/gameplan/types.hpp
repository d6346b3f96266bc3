#pragma once
// Common numeric types. Trajectories are stored column-per-time-step.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace gameplan {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using VecRef = Eigen::Ref<Vec>;
using MatRef = Eigen::Ref<Mat>;
using CVecRef = Eigen::Ref<const Vec>;
using CMatRef = Eigen::Ref<const Mat>;

/// Which of a pair term's two positions are decision variables and get derivatives. In a best
/// response the partner is replayed data: its entries of the joint-size derivative buffers are
/// never read, and writing, zeroing and scaling them was about half of a best response's time at
/// N = 32 (perf). Values read both positions either way.
enum class PairDerivatives { Both, FirstOnly, SecondOnly };

/// The two sides of a PairDerivatives choice, as a pair term tests them.
struct PairSides {
  bool first = true, second = true;
  PairSides() = default;
  explicit PairSides(PairDerivatives w)
      : first(w != PairDerivatives::SecondOnly), second(w != PairDerivatives::FirstOnly) {}
  /// The entries of positions a and b that get derivatives.
  std::vector<int> entries(const std::vector<int>& a, const std::vector<int>& b) const {
    std::vector<int> out;
    if (first) out = a;
    if (second) out.insert(out.end(), b.begin(), b.end());
    return out;
  }
};

/// A term between two agents' positions that is exactly zero, with zero derivatives, while the
/// positions are at least `range` apart: a proximity cost beyond its threshold, a minimum-distance
/// constraint beyond its distance (its row is then <= 0, and with a zero multiplier its augmented
/// term is zero). Solvers of many agents skip such terms for the pairs a broad phase finds out of
/// range, which is exact, not an approximation.
struct PairReach {
  const std::vector<int>* a = nullptr;  // the two positions' entries of x (same length, 1-3)
  const std::vector<int>* b = nullptr;
  double range = 0.0;
};

/// A state-control trajectory: X is nx x (T+1), U is nu x T.
struct Trajectory {
  Mat X;
  Mat U;
};

/// A maximum that a NaN poisons: std::max(x, NaN) returns x and would hide it from a verdict.
inline double max_keep_nan(double a, double b) {
  return std::isnan(a) || std::isnan(b) ? std::numeric_limits<double>::quiet_NaN() : std::max(a, b);
}

}  // namespace gameplan
