// Cost and constraint derivatives against finite differences.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <random>

#include "gameplan/model/constraints.hpp"
#include "gameplan/model/costs.hpp"
#include "test_helpers.hpp"

using namespace gameplan;
using namespace gameplan::test;

namespace {

constexpr int kNx = 6, kNu = 3;

// Gradient and Hessian of a cost term in z = (x, u) against finite differences.
void check_cost(const CostTerm& c, const Vec& x, const Vec& u, bool terminal, HessianMode mode,
                double tol = 1e-6) {
  StageDerivatives d;
  d.resize(kNx, kNu);
  c.accumulate(3, terminal, x, u, mode, d);
  EXPECT_NEAR(d.value, c.value(3, terminal, x, u), 1e-12);
  auto f = [&](const Vec& z) { return c.value(3, terminal, z.head(kNx), z.tail(kNu)); };
  Vec z(kNx + kNu);
  z << x, u;
  const Vec g = fd_gradient(f, z);
  EXPECT_LT((d.lx - g.head(kNx)).cwiseAbs().maxCoeff(), tol) << c.describe();
  if (!terminal) {
    EXPECT_LT((d.lu - g.tail(kNu)).cwiseAbs().maxCoeff(), tol) << c.describe();
  }
  if (mode != HessianMode::Exact) return;
  auto grad = [&](const Vec& zz) {
    StageDerivatives dd;
    dd.resize(kNx, kNu);
    c.accumulate(3, terminal, zz.head(kNx), zz.tail(kNu), mode, dd);
    Vec out(kNx + kNu);
    out << dd.lx, dd.lu;
    return out;
  };
  const Mat H = fd_jacobian(grad, z);
  EXPECT_LT((d.lxx - H.topLeftCorner(kNx, kNx)).cwiseAbs().maxCoeff(), 1e-5) << c.describe();
  if (!terminal) {
    EXPECT_LT((d.luu - H.bottomRightCorner(kNu, kNu)).cwiseAbs().maxCoeff(), 1e-5);
    EXPECT_LT((d.lux - H.bottomLeftCorner(kNu, kNx)).cwiseAbs().maxCoeff(), 1e-5);
  }
}

void check_constraint(const ConstraintTerm& c, const Vec& x, const Vec& u) {
  Vec v(c.dim());
  Mat cx(c.dim(), kNx), cu(c.dim(), kNu);
  c.jacobian(x, u, cx, cu);
  auto fx = [&](const Vec& y) { Vec o(c.dim()); c.evaluate(y, u, o); return o; };
  auto fu = [&](const Vec& w) { Vec o(c.dim()); c.evaluate(x, w, o); return o; };
  EXPECT_LT((cx - fd_jacobian(fx, x)).cwiseAbs().maxCoeff(), 1e-7) << c.describe();
  EXPECT_LT((cu - fd_jacobian(fu, u)).cwiseAbs().maxCoeff(), 1e-7) << c.describe();
}

Vec random_vec(std::mt19937& rng, int n) {
  std::normal_distribution<double> n01(0.0, 1.0);
  Vec v(n);
  for (int r = 0; r < n; ++r) v(r) = n01(rng);
  return v;
}

}  // namespace

TEST(Costs, QuadraticCostDerivatives) {
  std::mt19937 rng(1);
  QuadraticCostSpec s;
  s.state_indices = {1, 2, 4};
  Mat M = Mat::Random(3, 3);
  s.Q = M * M.transpose();
  s.Q_terminal = 2 * s.Q + Mat::Identity(3, 3);
  s.reference = Mat::Random(3, 11);
  s.control_indices = {0, 2};
  s.R = (Mat(2, 2) << 2, 0.5, 0.5, 1).finished();
  s.scale.assign(11, 0.7);
  QuadraticCost c(s);
  for (int t = 0; t < 3; ++t) {
    const Vec x = random_vec(rng, kNx), u = random_vec(rng, kNu);
    check_cost(c, x, u, false, HessianMode::Exact);
    check_cost(c, x, u, true, HessianMode::Exact);
  }
}

TEST(Costs, ProximityCostDerivativesInsideAndOutside) {
  std::mt19937 rng(2);
  ProximityCost c({0, 1}, {3, 4}, 2.0, TimeScale(11, 1.7));
  int inside = 0;
  for (int t = 0; t < 20; ++t) {
    Vec x = random_vec(rng, kNx);
    const Vec u = random_vec(rng, kNu);
    const double d = position_distance(x, {0, 1}, {3, 4});
    if (std::abs(d - 2.0) < 1e-3) continue;  // the kink at d_m
    inside += d < 2.0;
    check_cost(c, x, u, false, HessianMode::Exact);
    check_cost(c, x, u, true, HessianMode::Exact);
    if (d >= 2.0) {
      EXPECT_EQ(c.value(3, false, x, u), 0.0);
    }
  }
  EXPECT_GT(inside, 3);
}

TEST(Costs, ProximityGaussNewtonHessianIsPositiveSemidefinite) {
  ProximityCost c({0, 1}, {3, 4}, 2.0, {});
  Vec x = Vec::Zero(kNx), u = Vec::Zero(kNu);
  x << 0.3, 0.1, 0, 0.5, -0.2, 0;
  StageDerivatives exact, gn;
  exact.resize(kNx, kNu);
  gn.resize(kNx, kNu);
  c.accumulate(0, false, x, u, HessianMode::Exact, exact);
  c.accumulate(0, false, x, u, HessianMode::GaussNewton, gn);
  EXPECT_LT((exact.lx - gn.lx).norm(), 1e-14);  // same gradient
  Eigen::SelfAdjointEigenSolver<Mat> es_exact(exact.lxx), es_gn(gn.lxx);
  EXPECT_LT(es_exact.eigenvalues().minCoeff(), -1e-3);  // the exact one is indefinite inside d_m
  EXPECT_GT(es_gn.eigenvalues().minCoeff(), -1e-12);
}

TEST(Costs, ProximityGradientIsFiniteAtZeroDistance) {
  ProximityCost c({0, 1}, {3, 4}, 2.0, {});
  Vec x = Vec::Zero(kNx), u = Vec::Zero(kNu);
  StageDerivatives d;
  d.resize(kNx, kNu);
  c.accumulate(0, false, x, u, HessianMode::Exact, d);
  EXPECT_TRUE(d.lx.allFinite());
  EXPECT_TRUE(d.lxx.allFinite());
  EXPECT_GT(d.lx.norm(), 0.0);  // still pushes the agents apart
  EXPECT_DOUBLE_EQ(d.value, 4.0);
}

TEST(Constraints, JacobiansMatchFiniteDifferences) {
  std::mt19937 rng(3);
  MinDistanceConstraint md({0, 1}, {3, 4}, 0.3, "md");
  DistanceEqualityConstraint de({0, 1, 2}, {3, 4, 5}, 0.5, "rod");
  BoxConstraint ub(true, {0, 2}, Vec::Constant(2, -3.0), Vec::Constant(2, 3.0), "ub");
  BoxConstraint sb(false, {1, 5}, (Vec(2) << -1.0, -INFINITY).finished(),
                   (Vec(2) << 1.0, 2.0).finished(), "sb");
  EXPECT_EQ(ub.dim(), 4);
  EXPECT_EQ(sb.dim(), 3);  // the infinite bound is skipped
  for (int t = 0; t < 5; ++t) {
    const Vec x = random_vec(rng, kNx), u = random_vec(rng, kNu);
    check_constraint(md, x, u);
    check_constraint(de, x, u);
    check_constraint(ub, x, u);
    check_constraint(sb, x, u);
  }
}

// The curvature hooks against differences of the analytic Jacobian: w' d^2c/dx^2 and /du^2.
void check_curvature(const ConstraintTerm& c, const Vec& x, const Vec& u) {
  const Vec w = Vec::Constant(c.dim(), 0.7);
  auto grad_x = [&](const Vec& y) {
    Mat cx(c.dim(), kNx), cu(c.dim(), kNu);
    c.jacobian(y, u, cx, cu);
    return Vec(cx.transpose() * w);
  };
  auto grad_u = [&](const Vec& v) {
    Mat cx(c.dim(), kNx), cu(c.dim(), kNu);
    c.jacobian(x, v, cx, cu);
    return Vec(cu.transpose() * w);
  };
  Mat Hxx = Mat::Zero(kNx, kNx), Huu = Mat::Zero(kNu, kNu);
  c.add_curvature(x, w, Hxx);
  c.add_control_curvature(u, w, Huu);
  EXPECT_LT((Hxx - fd_jacobian(grad_x, x)).cwiseAbs().maxCoeff(), 1e-6) << c.describe();
  EXPECT_LT((Huu - fd_jacobian(grad_u, u)).cwiseAbs().maxCoeff(), 1e-6) << c.describe();
  // Every non-zero lies on the declared curvature indices and the Jacobian on the support.
  auto on = [](const std::vector<int>& v, int i) { return std::find(v.begin(), v.end(), i) != v.end(); };
  const auto ci = c.curvature_indices(), cci = c.control_curvature_indices();
  for (int r = 0; r < kNx; ++r)
    for (int q = 0; q < kNx; ++q)
      if (Hxx(r, q) != 0.0) {
        EXPECT_TRUE(on(ci, r) && on(ci, q)) << c.describe();
      }
  for (int r = 0; r < kNu; ++r)
    for (int q = 0; q < kNu; ++q)
      if (Huu(r, q) != 0.0) {
        EXPECT_TRUE(on(cci, r) && on(cci, q)) << c.describe();
      }
  std::vector<int> sx, su;
  ASSERT_TRUE(c.support(sx, su)) << c.describe();
  Mat cx(c.dim(), kNx), cu(c.dim(), kNu);
  c.jacobian(x, u, cx, cu);
  for (int q = 0; q < kNx; ++q)
    if (cx.col(q).any()) {
      EXPECT_TRUE(on(sx, q)) << c.describe();
    }
  for (int q = 0; q < kNu; ++q)
    if (cu.col(q).any()) {
      EXPECT_TRUE(on(su, q)) << c.describe();
    }
}

TEST(Constraints, SpeedLimitAndCylinderDerivatives) {
  std::mt19937 rng(5);
  SpeedLimitConstraint speed(true, {0, 1, 2}, 1.2, "speed");
  SpeedLimitConstraint state_speed(false, {3, 4}, 1.5, "state speed");
  CylinderClearanceConstraint cyl({0, 1, 2}, {3, 4, 5}, std::sqrt(0.4), 2.0, "cylinder");
  MinDistanceConstraint md({0, 1}, {3, 4}, 0.3, "md");
  DistanceEqualityConstraint de({0, 1, 2}, {3, 4, 5}, 0.5, "rod");
  for (int t = 0; t < 8; ++t) {
    Vec x = random_vec(rng, kNx), u = random_vec(rng, kNu);
    if (t % 2) x(2) = x(5) + 1.5 * (t % 4 == 1 ? 1 : -1);  // above / below: the vertical piece
    for (const ConstraintTerm* c : std::initializer_list<const ConstraintTerm*>{&speed, &state_speed, &cyl, &md, &de}) {
      check_constraint(*c, x, u);
      check_curvature(*c, x, u);
    }
  }
  // The cylinder: inside horizontally and within the height -> violated; above it -> satisfied.
  Vec x = Vec::Zero(kNx), u = Vec::Zero(kNu), c(1);
  x << 0.3, 0.0, 1.5, 0.0, 0.0, 1.0;
  cyl.evaluate(x, u, c);
  EXPECT_NEAR(c(0), (0.4 - 0.09) / (2 * std::sqrt(0.4)), 1e-15);
  x(2) = 2.1;  // 1.1 m above the person's centre: over the 2 m cylinder
  cyl.evaluate(x, u, c);
  EXPECT_NEAR(c(0), -0.1, 1e-15);
  u << 1.2, 0.0, 0.0;  // exactly at the speed limit; a per-axis box would allow 1.2 sqrt(3)
  speed.evaluate(x, u, c);
  EXPECT_NEAR(c(0), 0.0, 1e-15);
  u << 0.8, 0.8, 0.8;
  speed.evaluate(x, u, c);
  EXPECT_GT(c(0), 0.0);
  EXPECT_THROW(SpeedLimitConstraint(true, {0}, 0.0, "s"), std::invalid_argument);
  EXPECT_THROW(CylinderClearanceConstraint({0, 1}, {3, 4}, 1.0, 2.0, "c"), std::invalid_argument);
}

TEST(Constraints, ValuesHaveTheDocumentedSign) {
  MinDistanceConstraint md({0, 1}, {3, 4}, 1.0, "md");
  Vec x = Vec::Zero(kNx), u = Vec::Zero(kNu), c(1);
  x(0) = 0.5;  // 0.5 m apart: violated, by (1 - 0.25) / 2 in metres (0.5 to first order)
  md.evaluate(x, u, c);
  EXPECT_NEAR(c(0), 0.375, 1e-15);
  x(0) = 0.999;  // near the boundary the value is the distance missing
  md.evaluate(x, u, c);
  EXPECT_NEAR(c(0), 0.001, 1e-6);
  x(0) = 2.0;
  md.evaluate(x, u, c);
  EXPECT_LT(c(0), 0.0);
  EXPECT_EQ(violation(ConstraintKind::Inequality, -1.0), 0.0);
  EXPECT_EQ(violation(ConstraintKind::Equality, -1.0), 1.0);
  EXPECT_THROW(BoxConstraint(true, {0}, Vec::Constant(1, 2.0), Vec::Constant(1, 1.0), "b"),
               std::invalid_argument);
}

TEST(Costs, LaneCostDerivatives) {
  // An L-shaped lane: segment interiors and the corner vertex (the Hessian is exact in both
  // regions; FD points are taken away from the region borders).
  Mat pts(2, 3);
  pts << -5, 0, 0,
          0, 0, 5;
  const PolylineCost c({1, 4}, pts, 25.0, {}, "lane");
  Vec u = Vec::Zero(kNu);
  for (const auto& p : {std::pair{-2.0, 0.7}, std::pair{-3.0, -1.5}, std::pair{0.8, 2.5},
                        std::pair{1.0, -1.0}}) {
    Vec x = Vec::Zero(kNx);
    x(1) = p.first;
    x(4) = p.second;
    check_cost(c, x, u, false, HessianMode::Exact);
    check_cost(c, x, u, true, HessianMode::Exact);
  }
  Vec x = Vec::Zero(kNx);
  x(1) = -2.0;
  x(4) = 1.0;  // 1 m off the first segment
  EXPECT_NEAR(c.value(0, false, x, u), 0.5 * 25.0 * 1.0, 1e-12);
  EXPECT_THROW(PolylineCost({1, 4}, Mat::Zero(2, 1), 1.0, {}), std::invalid_argument);
}

// A pair term whose partner is replayed data (a best response's) has exactly the two-sided
// term's derivatives in the free position, none in the partner's, and declares only the free
// entries.
TEST(PairTerms, OneSidedDerivativesAreTheFreeSidesOfTheTwoSidedOnes) {
  std::mt19937 rng(9);
  const std::vector<int> a{0, 1, 2}, b{3, 4, 5};
  for (PairDerivatives which : {PairDerivatives::FirstOnly, PairDerivatives::SecondOnly}) {
    const std::vector<int>& free = which == PairDerivatives::FirstOnly ? a : b;
    const std::vector<int>& fixed = which == PairDerivatives::FirstOnly ? b : a;
    const ProximityCost both_cost({0, 1}, {3, 4}, 2.0, {}), one_cost({0, 1}, {3, 4}, 2.0, {}, "p", which);
    const MinDistanceConstraint md2({0, 1}, {3, 4}, 0.9, "md"), md1({0, 1}, {3, 4}, 0.9, "md", which);
    const DistanceEqualityConstraint de2(a, b, 0.5, "rod"), de1(a, b, 0.5, "rod", which);
    const CylinderClearanceConstraint cy2(a, b, 0.8, 2.0, "cyl"), cy1(a, b, 0.8, 2.0, "cyl", which);
    for (int t = 0; t < 6; ++t) {
      const Vec x = 0.3 * random_vec(rng, kNx), u = random_vec(rng, kNu);
      StageDerivatives d2, d1;
      d2.resize(kNx, kNu);
      d1.resize(kNx, kNu);
      both_cost.accumulate(2, false, x, u, HessianMode::Exact, d2);
      one_cost.accumulate(2, false, x, u, HessianMode::Exact, d1);
      ASSERT_GT(d2.value, 0.0);  // inside d_m: derivatives to compare
      EXPECT_EQ(d1.value, d2.value);
      for (size_t r = 0; r < 2; ++r) {
        EXPECT_EQ(d1.lx(free[r]), d2.lx(free[r]));
        EXPECT_EQ(d1.lx(fixed[r]), 0.0);
        for (size_t q = 0; q < 2; ++q) {
          EXPECT_EQ(d1.lxx(free[r], free[q]), d2.lxx(free[r], free[q]));
          EXPECT_EQ(d1.lxx(fixed[r], fixed[q]), 0.0);
          EXPECT_EQ(d1.lxx(free[r], fixed[q]), 0.0);
        }
      }
      for (const auto& [two, one] : {std::pair<const ConstraintTerm*, const ConstraintTerm*>{&md2, &md1},
                                     {&de2, &de1}, {&cy2, &cy1}}) {
        Vec c2(1), c1(1);
        two->evaluate(x, u, c2);
        one->evaluate(x, u, c1);
        EXPECT_EQ(c1(0), c2(0)) << one->describe();
        Mat cx2(1, kNx), cu2(1, kNu), cx1(1, kNx), cu1(1, kNu);
        two->jacobian(x, u, cx2, cu2);
        one->jacobian(x, u, cx1, cu1);
        Mat H2 = Mat::Zero(kNx, kNx), H1 = Mat::Zero(kNx, kNx);
        two->add_curvature(x, Vec::Constant(1, 0.7), H2);
        one->add_curvature(x, Vec::Constant(1, 0.7), H1);
        std::vector<int> sx, su;
        ASSERT_TRUE(one->support(sx, su));
        for (int q : sx) EXPECT_TRUE(std::find(free.begin(), free.end(), q) != free.end()) << one->describe();
        for (int q : one->curvature_indices())
          EXPECT_TRUE(std::find(free.begin(), free.end(), q) != free.end()) << one->describe();
        for (size_t r = 0; r < free.size(); ++r) {
          EXPECT_EQ(cx1(0, free[r]), cx2(0, free[r])) << one->describe();
          EXPECT_EQ(cx1(0, fixed[r]), 0.0) << one->describe();
          for (size_t q = 0; q < free.size(); ++q) {
            EXPECT_EQ(H1(free[r], free[q]), H2(free[r], free[q])) << one->describe();
            EXPECT_EQ(H1(fixed[r], fixed[q]), 0.0) << one->describe();
            EXPECT_EQ(H1(free[r], fixed[q]), 0.0) << one->describe();
          }
        }
      }
    }
  }
}
