#pragma once
// Finite-difference helpers shared by the derivative tests.
#include <functional>

#include "gameplan/types.hpp"

namespace gameplan::test {

inline Vec fd_gradient(const std::function<double(const Vec&)>& f, const Vec& x, double h = 1e-6) {
  Vec g(x.size());
  Vec y = x;
  for (int i = 0; i < x.size(); ++i) {
    const double s = h * (1.0 + std::abs(x(i)));
    y(i) = x(i) + s;
    const double fp = f(y);
    y(i) = x(i) - s;
    const double fm = f(y);
    y(i) = x(i);
    g(i) = (fp - fm) / (2 * s);
  }
  return g;
}

inline Mat fd_jacobian(const std::function<Vec(const Vec&)>& f, const Vec& x, double h = 1e-6) {
  const Vec f0 = f(x);
  Mat J(f0.size(), x.size());
  Vec y = x;
  for (int i = 0; i < x.size(); ++i) {
    const double s = h * (1.0 + std::abs(x(i)));
    y(i) = x(i) + s;
    const Vec fp = f(y);
    y(i) = x(i) - s;
    const Vec fm = f(y);
    y(i) = x(i);
    J.col(i) = (fp - fm) / (2 * s);
  }
  return J;
}

}  // namespace gameplan::test
