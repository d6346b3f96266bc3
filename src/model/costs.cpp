#include "gameplan/model/costs.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gameplan {

void StageDerivatives::resize(int nx, int nu) {
  lx.resize(nx);
  lu.resize(nu);
  lxx.resize(nx, nx);
  luu.resize(nu, nu);
  lux.resize(nu, nx);
  set_zero();
}

void StageDerivatives::set_zero() {
  value = 0.0;
  zero_outside_stamp = 0;
  pairs_known = false;
  pairs.clear();
  lx.setZero();
  lu.setZero();
  lxx.setZero();
  luu.setZero();
  lux.setZero();
}

namespace {
bool is_diagonal(const Mat& M) {
  return M.size() == 0 || (M - Mat(M.diagonal().asDiagonal())).cwiseAbs().maxCoeff() == 0.0;
}
}  // namespace

QuadraticCost::QuadraticCost(QuadraticCostSpec spec) : CostTerm(spec.scale), spec_(std::move(spec)) {
  const auto ns = static_cast<Eigen::Index>(spec_.state_indices.size());
  const auto nc = static_cast<Eigen::Index>(spec_.control_indices.size());
  auto check_square = [&](const Mat& M, Eigen::Index n, const char* what) {
    if (M.size() != 0 && (M.rows() != n || M.cols() != n))
      throw std::invalid_argument(std::string("quadratic cost '") + spec_.label + "': " + what +
                                  " has the wrong size");
  };
  check_square(spec_.Q, ns, "Q");
  check_square(spec_.Q_terminal, ns, "Q_terminal");
  check_square(spec_.R, nc, "R");
  if (spec_.reference.size() != 0 && spec_.reference.rows() != ns)
    throw std::invalid_argument("quadratic cost '" + spec_.label + "': reference has wrong rows");
  diagonal_Q_ = is_diagonal(spec_.Q);
  diagonal_Qf_ = is_diagonal(spec_.Q_terminal);
  diagonal_R_ = is_diagonal(spec_.R);
}

// Most weights are diagonal (goal tracking, control effort): those take a path that touches
// only the non-zero entries; the line search evaluates this many times per iteration.
double QuadraticCost::value(int k, bool terminal, const CVecRef& x, const CVecRef& u) const {
  const Mat& Q = terminal ? spec_.Q_terminal : spec_.Q;
  const auto& S = spec_.state_indices;
  const int ns = static_cast<int>(S.size());
  const Mat& ref_m = spec_.reference;
  const double* rk = ref_m.size() == 0 ? nullptr : ref_m.data() + (ref_m.cols() == 1 ? 0 : k) * ns;
  auto err = [&](int r) { return x(S[static_cast<size_t>(r)]) - (rk ? rk[r] : 0.0); };
  double v = 0.0;
  if (Q.size() != 0) {
    if (terminal ? diagonal_Qf_ : diagonal_Q_) {
      for (int r = 0; r < ns; ++r)
        if (Q(r, r) != 0.0) {
          const double e = err(r);
          v += 0.5 * Q(r, r) * e * e;
        }
    } else {
      for (int r = 0; r < ns; ++r) {
        const double er = err(r);
        for (int c = 0; c < ns; ++c) v += 0.5 * er * Q(r, c) * err(c);
      }
    }
  }
  if (!terminal && spec_.R.size() != 0) {
    const auto& C = spec_.control_indices;
    const int nc = static_cast<int>(C.size());
    if (diagonal_R_) {
      for (int r = 0; r < nc; ++r) v += 0.5 * spec_.R(r, r) * u(C[static_cast<size_t>(r)]) * u(C[static_cast<size_t>(r)]);
    } else {
      for (int r = 0; r < nc; ++r)
        for (int c = 0; c < nc; ++c)
          v += 0.5 * u(C[static_cast<size_t>(r)]) * spec_.R(r, c) * u(C[static_cast<size_t>(c)]);
    }
  }
  return scale(k) * v;
}

void QuadraticCost::accumulate(int k, bool terminal, const CVecRef& x, const CVecRef& u,
                               HessianMode, StageDerivatives& d) const {
  const double s = scale(k);
  d.value += value(k, terminal, x, u);
  const Mat& Q = terminal ? spec_.Q_terminal : spec_.Q;
  const auto& S = spec_.state_indices;
  const int ns = static_cast<int>(S.size());
  const Mat& ref_m = spec_.reference;
  const double* rk = ref_m.size() == 0 ? nullptr : ref_m.data() + (ref_m.cols() == 1 ? 0 : k) * ns;
  auto err = [&](int r) { return x(S[static_cast<size_t>(r)]) - (rk ? rk[r] : 0.0); };
  if (Q.size() != 0) {
    if (terminal ? diagonal_Qf_ : diagonal_Q_) {
      for (int r = 0; r < ns; ++r)
        if (Q(r, r) != 0.0) {
          d.lx(S[static_cast<size_t>(r)]) += s * Q(r, r) * err(r);
          d.lxx(S[static_cast<size_t>(r)], S[static_cast<size_t>(r)]) += s * Q(r, r);
        }
    } else {
      for (int r = 0; r < ns; ++r) {
        double g = 0.0;
        for (int c = 0; c < ns; ++c) {
          g += Q(r, c) * err(c);
          d.lxx(S[static_cast<size_t>(r)], S[static_cast<size_t>(c)]) += s * Q(r, c);
        }
        d.lx(S[static_cast<size_t>(r)]) += s * g;
      }
    }
  }
  if (!terminal && spec_.R.size() != 0) {
    const auto& C = spec_.control_indices;
    const int nc = static_cast<int>(C.size());
    for (int r = 0; r < nc; ++r) {
      double g = 0.0;
      for (int c = 0; c < nc; ++c) {
        if (diagonal_R_ && c != r) continue;
        g += spec_.R(r, c) * u(C[static_cast<size_t>(c)]);
        d.luu(C[static_cast<size_t>(r)], C[static_cast<size_t>(c)]) += s * spec_.R(r, c);
      }
      d.lu(C[static_cast<size_t>(r)]) += s * g;
    }
  }
}

ProximityCost::ProximityCost(std::vector<int> position_a, std::vector<int> position_b, double d_m,
                             TimeScale scale, std::string label, PairDerivatives which)
    : CostTerm(std::move(scale)), a_(std::move(position_a)), b_(std::move(position_b)), d_m_(d_m),
      label_(std::move(label)), sides_(which) {
  if (a_.size() != b_.size() || a_.empty() || a_.size() > 3)
    throw std::invalid_argument("proximity cost: positions must have the same dimension (1 to 3)");
  if (!(d_m > 0) || !std::isfinite(d_m))
    throw std::invalid_argument("proximity cost: d_m must be a positive number");
}

double position_distance(const CVecRef& x, const std::vector<int>& a, const std::vector<int>& b) {
  double d2 = 0.0;
  for (size_t r = 0; r < a.size(); ++r) {
    const double e = x(a[r]) - x(b[r]);
    d2 += e * e;
  }
  return std::sqrt(d2);
}

double ProximityCost::value(int k, bool, const CVecRef& x, const CVecRef&) const {
  const double d = position_distance(x, a_, b_);
  if (d >= d_m_) return 0.0;
  return scale(k) * (d - d_m_) * (d - d_m_);
}

void ProximityCost::accumulate(int k, bool terminal, const CVecRef& x, const CVecRef& u,
                               HessianMode mode, StageDerivatives& d) const {
  const double dist = position_distance(x, a_, b_);
  if (dist >= d_m_) return;
  const double s = scale(k);
  d.value += value(k, terminal, x, u);
  // sqrt has no derivative at 0: below a small floor the direction is taken as the first axis,
  // so the gradient stays finite and still pushes the agents apart.
  const double floor = 1e-9 * d_m_;
  const int dim = static_cast<int>(a_.size());
  double n[3] = {0.0, 0.0, 0.0};
  if (dist > floor) {
    for (int r = 0; r < dim; ++r) n[r] = (x(a_[r]) - x(b_[r])) / dist;
  } else {
    n[0] = 1.0;
  }
  const double gscale = 2.0 * s * (dist - d_m_);
  // Hessian in p_a of (d - d_m)^2 is 2 n n' + 2 (d - d_m) (I - n n') / d; the second part is
  // negative semidefinite inside d_m and is dropped in Gauss-Newton mode.
  const double curv =
      (mode == HessianMode::Exact && dist > floor) ? 2.0 * s * (dist - d_m_) / dist : 0.0;
  for (int r = 0; r < dim; ++r) {
    if (sides_.first) d.lx(a_[r]) += gscale * n[r];
    if (sides_.second) d.lx(b_[r]) -= gscale * n[r];
    for (int c = 0; c < dim; ++c) {
      const double h = 2.0 * s * n[r] * n[c] + curv * ((r == c ? 1.0 : 0.0) - n[r] * n[c]);
      if (sides_.first) d.lxx(a_[r], a_[c]) += h;
      if (sides_.second) d.lxx(b_[r], b_[c]) += h;
      if (sides_.first && sides_.second) {
        d.lxx(a_[r], b_[c]) -= h;
        d.lxx(b_[r], a_[c]) -= h;
      }
    }
  }
}

PolylineCost::PolylineCost(std::vector<int> position, Mat points, double weight, TimeScale scale,
                           std::string label)
    : CostTerm(std::move(scale)), pos_(std::move(position)), pts_(std::move(points)), w_(weight),
      label_(std::move(label)) {
  if (pos_.size() != 2) throw std::invalid_argument(label_ + ": a lane needs a planar position");
  if (pts_.rows() != 2 || pts_.cols() < 2)
    throw std::invalid_argument(label_ + ": a lane needs at least two points (x, y)");
  if (!pts_.allFinite()) throw std::invalid_argument(label_ + ": lane points must be finite");
  for (int c = 0; c + 1 < pts_.cols(); ++c)
    if ((pts_.col(c + 1) - pts_.col(c)).norm() == 0.0)
      throw std::invalid_argument(label_ + ": consecutive lane points " + std::to_string(c) + " and " +
                                  std::to_string(c + 1) + " coincide");
  if (!(w_ >= 0) || !std::isfinite(w_)) throw std::invalid_argument(label_ + ": weight must be >= 0");
}

void PolylineCost::closest(double px, double py, double& cx, double& cy, bool& interior,
                           double& dx, double& dy) const {
  double best = INFINITY;
  for (int c = 0; c + 1 < pts_.cols(); ++c) {
    const double ax = pts_(0, c), ay = pts_(1, c);
    const double sx = pts_(0, c + 1) - ax, sy = pts_(1, c + 1) - ay;
    const double len2 = sx * sx + sy * sy;
    const double t = ((px - ax) * sx + (py - ay) * sy) / len2;
    const double tc = std::clamp(t, 0.0, 1.0);
    const double qx = ax + tc * sx, qy = ay + tc * sy;
    const double d2 = (px - qx) * (px - qx) + (py - qy) * (py - qy);
    if (d2 < best) {
      best = d2;
      cx = qx;
      cy = qy;
      interior = t > 0.0 && t < 1.0;
      const double len = std::sqrt(len2);
      dx = sx / len;
      dy = sy / len;
    }
  }
}

double PolylineCost::value(int k, bool, const CVecRef& x, const CVecRef&) const {
  double cx = 0, cy = 0, dx = 0, dy = 0;
  bool interior = false;
  const double px = x(pos_[0]), py = x(pos_[1]);
  closest(px, py, cx, cy, interior, dx, dy);
  return scale(k) * 0.5 * w_ * ((px - cx) * (px - cx) + (py - cy) * (py - cy));
}

void PolylineCost::accumulate(int k, bool, const CVecRef& x, const CVecRef&, HessianMode,
                              StageDerivatives& d) const {
  double cx = 0, cy = 0, dx = 0, dy = 0;
  bool interior = false;
  const double px = x(pos_[0]), py = x(pos_[1]);
  closest(px, py, cx, cy, interior, dx, dy);
  const double sw = scale(k) * w_;
  const double ex = px - cx, ey = py - cy;
  d.value += 0.5 * sw * (ex * ex + ey * ey);
  d.lx(pos_[0]) += sw * ex;
  d.lx(pos_[1]) += sw * ey;
  // Inside a segment: curvature only across it (normal n = (-dy, dx)); at a vertex: all ways.
  const double nx = -dy, ny = dx;
  const double hxx = interior ? sw * nx * nx : sw, hyy = interior ? sw * ny * ny : sw;
  const double hxy = interior ? sw * nx * ny : 0.0;
  d.lxx(pos_[0], pos_[0]) += hxx;
  d.lxx(pos_[1], pos_[1]) += hyy;
  d.lxx(pos_[0], pos_[1]) += hxy;
  d.lxx(pos_[1], pos_[0]) += hxy;
}

}  // namespace gameplan

namespace gameplan {

bool QuadraticCost::support(std::vector<int>& states, std::vector<int>& controls) const {
  states = spec_.state_indices;
  controls = spec_.control_indices;
  return true;
}

void QuadraticCost::set_reference(const Mat& reference) {
  const auto ns = static_cast<Eigen::Index>(spec_.state_indices.size());
  if (reference.rows() != ns || (reference.cols() != 1 && reference.cols() != spec_.reference.cols()))
    throw std::invalid_argument("quadratic cost '" + spec_.label + "': a new reference must be " +
                                std::to_string(ns) + " x 1 or keep the current " +
                                std::to_string(spec_.reference.cols()) + " columns");
  if (!reference.allFinite())
    throw std::invalid_argument("quadratic cost '" + spec_.label + "': the reference must be finite");
  spec_.reference = reference;
}

bool ProximityCost::support(std::vector<int>& states, std::vector<int>& controls) const {
  states = sides_.entries(a_, b_);
  controls.clear();
  return true;
}

bool PolylineCost::support(std::vector<int>& states, std::vector<int>& controls) const {
  states = pos_;
  controls.clear();
  return true;
}

}  // namespace gameplan
