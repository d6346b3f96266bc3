// The WCPDG decision (cycle condition), the paper's lemmas by name, and Lemma 1 numerically.
#include <gtest/gtest.h>

#include "gameplan/game/lemma1.hpp"
#include "gameplan/game/potential.hpp"
#include "test_games.hpp"

using namespace gameplan;
using namespace gameplan::test;

TEST(Weights, ConsistentTriangleGivesTheRatios) {
  // w0/w1 = 2, w1/w2 = 3, w0/w2 = 6.
  const std::vector<RatioEdge> e{{0, 1, 2, 1, "a"}, {1, 2, 3, 1, "b"}, {0, 2, 6, 1, "c"}};
  const WeightSolution s = solve_weight_ratios(3, e);
  ASSERT_TRUE(s.consistent);
  EXPECT_NEAR(s.weights(0) / s.weights(1), 2.0, 1e-12);
  EXPECT_NEAR(s.weights(1) / s.weights(2), 3.0, 1e-12);
  EXPECT_NEAR(s.weights.array().log().sum(), 0.0, 1e-12);  // geometric mean 1
}

TEST(Weights, InconsistentCycleIsNamedWithItsProduct) {
  const std::vector<RatioEdge> e{{0, 1, 2, 1, "a"}, {1, 2, 3, 1, "b"}, {2, 0, 1, 1, "c"}};
  const WeightSolution s = solve_weight_ratios(3, e);
  ASSERT_FALSE(s.consistent);
  ASSERT_TRUE(s.conflict.has_value());
  EXPECT_EQ(s.conflict->cycle.front(), s.conflict->cycle.back());
  EXPECT_EQ(s.conflict->cycle.size(), 4u);
  // Around the cycle the ratios multiply to 6 (or 1/6, depending on the direction).
  EXPECT_NEAR(std::max(s.conflict->product, 1.0 / s.conflict->product), 6.0, 1e-12);
}

TEST(Weights, DisconnectedComponentsAreNormalisedSeparately) {
  const WeightSolution s = solve_weight_ratios(4, {{0, 1, 4, 1, "a"}});
  ASSERT_TRUE(s.consistent);
  EXPECT_NEAR(s.weights(0), 2.0, 1e-12);
  EXPECT_NEAR(s.weights(1), 0.5, 1e-12);
  EXPECT_NEAR(s.weights(2), 1.0, 1e-12);
}

TEST(Potential, DyadicIsAlwaysPotential) {
  Mat C(2, 2);
  C << 0, 7.0, 0.3, 0;
  const PotentialAnalysis a = analyze_potential(integrator_game(C));
  ASSERT_TRUE(a.is_potential);
  EXPECT_EQ(a.structure, PotentialStructure::Dyadic);
  // Lemma 3: w^1 = 1/c^2, w^2 = 1/c^1 up to scale, i.e. w^1/w^2 = c^12/c^21.
  EXPECT_NEAR(a.weights(0, 0) / a.weights(1, 0), 7.0 / 0.3, 1e-10);
}

TEST(Potential, Lemma4TreatsOthersAlike) {
  Mat C(4, 4);
  const double c[4] = {10, 1, 2, 0.5};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) C(i, j) = i == j ? 0 : c[i];
  const PotentialAnalysis a = analyze_potential(integrator_game(C));
  ASSERT_TRUE(a.is_potential);
  EXPECT_EQ(a.structure, PotentialStructure::TreatsOthersAlike);
  for (int i = 1; i < 4; ++i) EXPECT_NEAR(a.weights(i, 0) / a.weights(0, 0), c[i] / c[0], 1e-10);
}

TEST(Potential, Lemma5TreatedAlikeByOthers) {
  Mat C(4, 4);
  const double c[4] = {10, 1, 2, 0.5};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) C(i, j) = i == j ? 0 : c[j];
  const PotentialAnalysis a = analyze_potential(integrator_game(C));
  ASSERT_TRUE(a.is_potential);
  EXPECT_EQ(a.structure, PotentialStructure::TreatedAlikeByOthers);
  for (int i = 1; i < 4; ++i) EXPECT_NEAR(a.weights(i, 0) / a.weights(0, 0), c[0] / c[i], 1e-10);
}

TEST(Potential, AllEqualIsBothLemmas) {
  Mat C = Mat::Constant(3, 3, 2.0);
  C.diagonal().setZero();
  EXPECT_EQ(analyze_potential(integrator_game(C)).structure, PotentialStructure::AllCoefficientsEqual);
}

TEST(Potential, GeneralConsistentCoefficients) {
  // c^ij = a^i s_ij with s symmetric: consistent on every cycle, neither Lemma 4 nor 5.
  const double a[4] = {3, 1, 0.2, 5};
  Mat S(4, 4);
  S << 0, 1, 2, 3, 1, 0, 4, 5, 2, 4, 0, 6, 3, 5, 6, 0;
  Mat C(4, 4);
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) C(i, j) = a[i] * S(i, j);
  const Game g = integrator_game(C);
  const PotentialAnalysis p = analyze_potential(g);
  ASSERT_TRUE(p.is_potential) << p.diagnosis;
  EXPECT_EQ(p.structure, PotentialStructure::GeneralWeighted);
  for (int i = 1; i < 4; ++i) EXPECT_NEAR(p.weights(i, 0) / p.weights(0, 0), a[i] / a[0], 1e-10);
  const Lemma1Check l1 = check_lemma1(g, p, 30, 3);
  EXPECT_TRUE(l1.holds) << l1.message;
}

TEST(Potential, InconsistentCycleIsDiagnosedWithNumbers) {
  Mat C(3, 3);
  C << 0, 2, 1, 1, 0, 3, 1, 1, 0;  // 2/1 * 3/1 * 1/1 = 6 around 0 -> 1 -> 2 -> 0
  const Game g = integrator_game(C);
  const PotentialAnalysis p = analyze_potential(g);
  EXPECT_FALSE(p.is_potential);
  EXPECT_EQ(p.structure, PotentialStructure::NotPotential);
  EXPECT_NE(p.diagnosis.find("not a WCPDG"), std::string::npos);
  for (const char* name : {"a0", "a1", "a2"}) EXPECT_NE(p.diagnosis.find(name), std::string::npos);
  EXPECT_NE(p.diagnosis.find("multiply to 6"), std::string::npos) << p.diagnosis;
  EXPECT_THROW(make_potential_ocp(g, p), std::logic_error);
}

TEST(Potential, RatiosThatChangeOverTimeAreNotAPotentialGame) {
  // Each step alone is dyadic (Lemma 3), but w^0/w^1 would have to be 1 before step 5 and 4
  // after: Theorem 1 needs one weight per agent for the whole horizon.
  Mat C(2, 2);
  C << 0, 1, 1, 0;
  Game g = integrator_game(C, 10);
  for (int k = 5; k <= 10; ++k) g.interactions[0].c_ij[static_cast<size_t>(k)] = 4.0;
  const PotentialAnalysis p = analyze_potential(g);
  EXPECT_FALSE(p.is_potential);
  EXPECT_NE(p.diagnosis.find("steps 0-4"), std::string::npos) << p.diagnosis;
  EXPECT_NE(p.diagnosis.find("steps 5-10"), std::string::npos) << p.diagnosis;
  EXPECT_NE(p.diagnosis.find("change over time"), std::string::npos) << p.diagnosis;
  EXPECT_NE(p.diagnosis.find("multiply to 4"), std::string::npos) << p.diagnosis;
}

TEST(Potential, CoefficientsScaledTogetherOverTimeKeepConstantWeights) {
  // Lemma 4 with every coefficient doubled from step 6 on: the ratios never change.
  Mat C(3, 3);
  const double c[3] = {5, 1, 2};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) C(i, j) = i == j ? 0 : c[i];
  Game g = integrator_game(C, 12);
  for (auto& in : g.interactions)
    for (int k = 6; k <= 12; ++k) {
      in.c_ij[static_cast<size_t>(k)] *= 2;
      in.c_ji[static_cast<size_t>(k)] *= 2;
    }
  const PotentialAnalysis p = analyze_potential(g);
  ASSERT_TRUE(p.is_potential) << p.diagnosis;
  EXPECT_EQ(p.structure, PotentialStructure::TreatsOthersAlike);
  for (int i = 1; i < 3; ++i) EXPECT_NEAR(p.weights(i) / p.weights(0), c[i] / c[0], 1e-12);
  const Lemma1Check l1 = check_lemma1(g, p, 40, 5);
  EXPECT_TRUE(l1.holds) << l1.message;
}

TEST(Potential, ACycleClosedAtOneStepOnlyIsNamedWithItsStep) {
  // Lemma 4 at every step except step 3, where agent 0 cares twice as much about agent 2.
  Mat C(3, 3);
  C << 0, 1, 1, 2, 0, 2, 3, 3, 0;
  Game g = integrator_game(C, 8);
  for (auto& in : g.interactions)
    if (in.i == 0 && in.j == 2) in.c_ij[3] = 2.0;
  const PotentialAnalysis p = analyze_potential(g);
  EXPECT_FALSE(p.is_potential);
  EXPECT_NE(p.diagnosis.find("step 3"), std::string::npos) << p.diagnosis;
}

TEST(Potential, OneSidedCoefficientIsNotAPotentialGame) {
  // c^01 > 0 but c^10 = 0: a well-formed game where Lemma 1 has no positive ratio.
  Mat C(2, 2);
  C << 0, 3, 0, 0;
  const PotentialAnalysis p = analyze_potential(integrator_game(C));
  EXPECT_FALSE(p.is_potential);
  EXPECT_NE(p.diagnosis.find("c[a1][a0] = 0"), std::string::npos) << p.diagnosis;
}

TEST(Potential, NearlyConsistentCycleShowsHowFarFromOne) {
  Mat C(3, 3);
  C << 0, 1.000001, 1, 1, 0, 1, 1, 1, 0;
  const PotentialAnalysis p = analyze_potential(integrator_game(C));
  EXPECT_FALSE(p.is_potential);
  EXPECT_NE(p.diagnosis.find("multiply to 1 + 1.000e-06"), std::string::npos) << p.diagnosis;
}

TEST(Lemma1, HoldsForConstructedPotentials) {
  Mat C(3, 3);
  C << 0, 10, 10, 1, 0, 1, 2, 2, 0;
  const Game g = integrator_game(C);
  const PotentialAnalysis p = analyze_potential(g);
  ASSERT_TRUE(p.is_potential);
  const Lemma1Check l1 = check_lemma1(g, p, 40, 11);
  EXPECT_TRUE(l1.holds) << l1.message;
  EXPECT_LT(l1.max_residual, 1e-6);
}

TEST(Lemma1, DetectsCostsThatAreNotParallel) {
  // Two scalar agents: L^1 = x1^2 + x1 x2, L^2 = x2^2 + 3 x1 x2 and the candidate potential
  // x1^2 + x2^2 + x1 x2: agent 2's gradient 2 x2 + 3 x1 is not a multiple of 2 x2 + x1.
  const std::vector<StageFunction> agents{
      [](int, const Vec& x, const Vec&) { return x(0) * x(0) + x(0) * x(1); },
      [](int, const Vec& x, const Vec&) { return x(1) * x(1) + 3 * x(0) * x(1); }};
  const StageFunction pot = [](int, const Vec& x, const Vec&) {
    return x(0) * x(0) + x(1) * x(1) + x(0) * x(1);
  };
  const std::vector<AgentBlock> blocks{{0, 1, 0, 0}, {1, 1, 0, 0}};
  std::vector<Lemma1Sample> s;
  for (int i = 0; i < 4; ++i) s.push_back({0, (Vec(2) << 0.3 * i + 0.1, 1.0 - 0.4 * i).finished(), Vec()});
  const Lemma1Check bad = check_lemma1(agents, pot, blocks, s);
  EXPECT_FALSE(bad.holds);
  EXPECT_NE(bad.message.find("agent 1"), std::string::npos) << bad.message;
  // With L^2 = x2^2 + x1 x2 scaled by 3 the candidate is a weighted potential (w = 1, 3).
  const std::vector<StageFunction> good{
      agents[0], [](int, const Vec& x, const Vec&) { return 3 * (x(1) * x(1) + x(0) * x(1)) + 5 * x(0); }};
  const Lemma1Check ok = check_lemma1(good, pot, blocks, s);
  EXPECT_TRUE(ok.holds) << ok.message;
  EXPECT_NEAR(ok.multipliers(1, 0), 3.0, 1e-6);
}
