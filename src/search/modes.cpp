// The interaction mode of a joint trajectory: how every close pair passed.
#include <algorithm>
#include <cmath>
#include <limits>

#include "gameplan/game/decompose.hpp"
#include "gameplan/search.hpp"

namespace gameplan {

namespace {

using Point = Eigen::Vector2d;

// Agent i's planar positions (2 x T+1): its first two position indices; empty without them.
Mat planar_path(const Game& game, const Trajectory& joint, int agent) {
  const auto& pos = game.agents[static_cast<size_t>(agent)].dynamics->position_indices();
  if (pos.size() < 2) return {};
  const int off = game.state_offsets()[static_cast<size_t>(agent)];
  Mat P(2, joint.X.cols());
  P.row(0) = joint.X.row(off + pos[0]);
  P.row(1) = joint.X.row(off + pos[1]);
  return P;
}

double cross(const Point& a, const Point& b) { return a.x() * b.y() - a.y() * b.x(); }

// The motion of a path at step k: toward the next step (from the previous one at the end).
Point velocity(const Mat& P, int k) {
  const int last = static_cast<int>(P.cols()) - 1;
  if (last < 1) return Point::Zero();
  return k < last ? Point(P.col(k + 1) - P.col(k)) : Point(P.col(k) - P.col(k - 1));
}

// Where the two polylines cross: the fractional steps (t_a, t_b) of the crossing nearest to step
// `near` (in |t_a - near| + |t_b - near|); false when they do not cross.
bool crossing_times(const Mat& A, const Mat& B, int near, double& ta, double& tb) {
  bool found = false;
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k + 1 < A.cols(); ++k) {
    const Point p = A.col(k), r = A.col(k + 1) - A.col(k);
    if (r.squaredNorm() == 0.0) continue;
    for (int l = 0; l + 1 < B.cols(); ++l) {
      const Point q = B.col(l), s = B.col(l + 1) - B.col(l);
      const double denom = cross(r, s);
      if (std::abs(denom) <= 1e-12 * r.norm() * s.norm()) continue;  // parallel segments
      const double u = cross(q - p, s) / denom, v = cross(q - p, r) / denom;
      if (u < 0.0 || u > 1.0 || v < 0.0 || v > 1.0) continue;
      const double a = k + u, b = l + v, score = std::abs(a - near) + std::abs(b - near);
      if (score < best) {
        best = score;
        ta = a;
        tb = b;
        found = true;
      }
    }
  }
  return found;
}

}  // namespace

InteractionMode interaction_mode(const Game& game, const Trajectory& joint, double margin) {
  InteractionMode mode;
  for (const auto& [pair, range] : pair_ranges(game)) {
    if (!std::isfinite(range)) continue;  // rods and cylinders: no passing to speak of
    const auto [i, j] = pair;
    const Mat A = planar_path(game, joint, i), B = planar_path(game, joint, j);
    if (A.size() == 0 || B.size() == 0) continue;
    PairPassing p;
    p.i = i;
    p.j = j;
    p.closest_distance = std::numeric_limits<double>::infinity();
    for (int k = 0; k < A.cols(); ++k) {
      const double d = (A.col(k) - B.col(k)).norm();
      if (d < p.closest_distance) {
        p.closest_distance = d;
        p.closest_step = k;
      }
    }
    if (!(p.closest_distance <= range + margin)) continue;
    // Which side of i j was: i's motion (or, if i stood still, its motion relative to j).
    const Point rel = B.col(p.closest_step) - A.col(p.closest_step);
    Point v = velocity(A, p.closest_step);
    if (v.norm() <= 1e-9) v -= velocity(B, p.closest_step);
    const double c = cross(v, rel);
    p.side = std::abs(c) <= 1e-9 * (v.norm() * rel.norm() + 1e-300) ? 0 : (c > 0 ? 1 : -1);
    double ta = 0.0, tb = 0.0;
    if (crossing_times(A, B, p.closest_step, ta, tb) && ta != tb) {
      p.first = ta < tb ? i : j;
      p.crossing_i = ta;
      p.crossing_j = tb;
    }
    mode.pairs.push_back(p);
  }
  return mode;
}

namespace {

std::string passing_text(const Game& game, const PairPassing& p) {
  const std::string& a = game.agents[static_cast<size_t>(p.i)].name;
  const std::string& b = game.agents[static_cast<size_t>(p.j)].name;
  std::string out = a + "-" + b + ": ";
  out += p.side > 0 ? b + " on " + a + "'s left" : p.side < 0 ? b + " on " + a + "'s right" : "side unresolved";
  out += p.first < 0 ? ", paths do not cross" : ", " + game.agents[static_cast<size_t>(p.first)].name + " first";
  return out;
}

}  // namespace

std::string InteractionMode::describe(const Game& game) const {
  if (pairs.empty()) return "no pair came close";
  std::string out;
  for (const auto& p : pairs) out += (out.empty() ? "" : "; ") + passing_text(game, p);
  return out;
}

std::string InteractionMode::difference(const Game& game, const InteractionMode& from) const {
  auto find = [](const std::vector<PairPassing>& in, const PairPassing& p) {
    return std::find_if(in.begin(), in.end(), [&](const PairPassing& q) { return q.i == p.i && q.j == p.j; });
  };
  std::string out;
  for (const auto& p : pairs) {
    const auto q = find(from.pairs, p);
    if (q == from.pairs.end() || !(*q == p)) out += (out.empty() ? "" : "; ") + passing_text(game, p);
  }
  for (const auto& q : from.pairs)
    if (find(pairs, q) == pairs.end())
      out += (out.empty() ? "" : "; ") + game.agents[static_cast<size_t>(q.i)].name + "-" +
             game.agents[static_cast<size_t>(q.j)].name + ": not close";
  return out.empty() ? "the same passings" : out;
}

}  // namespace gameplan
