// Interaction groups: agents that never meet are solved as separate games, the answer is
// checked for contacts between groups, and the certificate judges each agent in its group.
#include <gtest/gtest.h>

#include <cmath>

#include "gameplan/equilibrium.hpp"
#include "gameplan/game/decompose.hpp"
#include "gameplan/io/generate.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/verify/certificate.hpp"

using namespace gameplan;

namespace {

Game grid(int groups) {
  CrossingGridSpec spec;
  spec.groups = groups;
  return parse_scenario(crossing_grid_scenario(spec), "grid").game;
}

// Two agents swap along y = 0 and must swerve round each other; C and D drive alongside at
// y = +-0.4, out of reach of the 0.3 m constraint as long as A and B keep to their line.
Game swerve() {
  return parse_scenario(R"(
name: swerve past neighbours
horizon: 40
dt: 0.1
agents:
  - {name: A, dynamics: {type: unicycle}, initial_state: [0, 0, 0, 0],
     cost: {goal: [4, 0, 0, 0], Q: [0.1, 0.1, 0, 0], R: [1, 1], Q_terminal: [50, 50, 0, 5]}}
  - {name: B, dynamics: {type: unicycle}, initial_state: [4, 0, 3.14159, 0],
     cost: {goal: [0, 0, 3.14159, 0], Q: [0.1, 0.1, 0, 0], R: [1, 1], Q_terminal: [50, 50, 0, 5]}}
  - {name: C, dynamics: {type: unicycle}, initial_state: [0, 0.4, 0, 0],
     cost: {goal: [4, 0.4, 0, 0], Q: [0.1, 0.1, 0, 0], R: [1, 1], Q_terminal: [50, 50, 0, 5]}}
  - {name: D, dynamics: {type: unicycle}, initial_state: [0, -0.4, 0, 0],
     cost: {goal: [4, -0.4, 0, 0], Q: [0.1, 0.1, 0, 0], R: [1, 1], Q_terminal: [50, 50, 0, 5]}}
constraints:
  - {type: min_distance, distance: 0.3}
)", "swerve").game;
}

Trajectory rolled_out_guess(const Game& g) {
  Trajectory t;
  t.U = Mat::Zero(g.joint_control_dim(), g.horizon);
  t.X = Mat::Zero(g.joint_state_dim(), g.horizon + 1);
  const Vec x0 = g.joint_initial_state();
  for (int k = 0; k <= g.horizon; ++k) t.X.col(k) = x0;  // zero controls from rest: no motion
  return t;
}

}  // namespace

TEST(Decompose, GroupsTheGridByCrossing) {
  const Game g = grid(4);
  const auto groups = interaction_groups(g, rolled_out_guess(g), 1.0);
  ASSERT_EQ(groups.size(), 4u);
  for (size_t c = 0; c < 4; ++c) {
    ASSERT_EQ(groups[c].size(), 4u);
    for (int a = 0; a < 4; ++a) EXPECT_EQ(groups[c][static_cast<size_t>(a)], static_cast<int>(4 * c) + a);
  }
  // Crossings 3.3 m apart are 0.3 m apart at their corners: within range plus margin, one group.
  CrossingGridSpec close;
  close.groups = 2;
  close.spacing = 3.3;
  const Game near = parse_scenario(crossing_grid_scenario(close), "near").game;
  EXPECT_EQ(interaction_groups(near, rolled_out_guess(near), 1.0).size(), 1u);
}

TEST(Decompose, ARodOrAnAgentWithoutAGoalJoinsItsPartners) {
  Game g = grid(2);
  // A distance equality has no range: its two agents are one group whatever the distance.
  SharedConstraint rod;
  rod.kind = SharedConstraint::Kind::DistanceEquality;
  rod.agents = {0, 4};
  rod.distance = 10.0;  // agents 0 and 4 start 10 m apart
  g.constraints.push_back(rod);
  EXPECT_EQ(interaction_groups(g, rolled_out_guess(g), 1.0).size(), 1u);
  // No goal position: where it goes is unknown, so it stays with everyone it has a term with.
  Game h = grid(2);
  h.agents[0].cost.Q_terminal.setZero();
  h.agents[0].cost.Q.setZero();
  EXPECT_EQ(interaction_groups(h, rolled_out_guess(h), 1.0).size(), 1u);
}

TEST(Decompose, ContactsAreWithinRangeOnly) {
  const Game g = grid(2);
  const std::vector<std::vector<int>> groups = {{0, 1, 2, 3}, {4, 5, 6, 7}};
  Trajectory t = rolled_out_guess(g);
  EXPECT_TRUE(cross_group_contacts(g, groups, t).empty());
  // Agent 4 moved to 0.3 m from agent 1 (at x = 3) at one step: at the range itself, a contact.
  const auto xoff = g.state_offsets();
  t.X(xoff[4], 20) = 3.3;
  t.X(xoff[4] + 1, 20) = 0.0;
  auto c = cross_group_contacts(g, groups, t);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0], std::make_pair(1, 4));
  t.X(xoff[4], 20) = 3.3 + 1e-9;  // just beyond: the constraint is inactive there
  EXPECT_TRUE(cross_group_contacts(g, groups, t).empty());
  t.X(xoff[4], 20) = std::nan("");  // nothing known: a contact with everyone it has a term with
  EXPECT_EQ(cross_group_contacts(g, groups, t).size(), 4u);
  EXPECT_EQ(merge_groups(groups, c).size(), 1u);
}

TEST(Decompose, SubgameKeepsOnlyItsMembersTerms) {
  Game g = grid(2);
  Interaction in;  // a one-sided coefficient across the agents' new order
  in.i = 2;
  in.j = 5;
  in.d_m = 0.5;
  in.c_ij.assign(static_cast<size_t>(g.horizon + 1), 1.0);
  in.c_ji.assign(static_cast<size_t>(g.horizon + 1), 2.0);
  g.interactions.push_back(in);
  const Game s = subgame(g, {2, 5});
  ASSERT_EQ(s.num_agents(), 2);
  EXPECT_EQ(s.agents[0].name, g.agents[2].name);
  ASSERT_EQ(s.interactions.size(), 1u);
  EXPECT_EQ(s.interactions[0].i, 0);
  EXPECT_EQ(s.interactions[0].c_ji[0], 2.0);
  // Their own bounds and their pair's minimum distance; no term with anyone else.
  int pairs = 0, bounds = 0;
  for (const auto& c : s.constraints) (c.agents.size() == 2 ? pairs : bounds)++;
  EXPECT_EQ(pairs, 1);
  EXPECT_EQ(bounds, 2);
  EXPECT_NO_THROW(s.validate());
}

TEST(Decompose, SolvesTheGridAsTheWholeGameDoes) {
  const Game g = grid(2);
  EquilibriumOptions whole;
  whole.decompose = false;
  const EquilibriumResult a = solve_equilibrium(g, whole);
  const EquilibriumResult b = solve_equilibrium(g, EquilibriumOptions{});
  ASSERT_TRUE(a.ok());
  ASSERT_TRUE(b.ok()) << b.certificate->reason;
  EXPECT_EQ(a.groups.size(), 1u);
  EXPECT_EQ(b.groups.size(), 2u);
  EXPECT_EQ(b.group_merges, 0);
  // The same equilibrium from the same start: the groups' problems are the whole one's blocks.
  EXPECT_NEAR(b.potential_value, a.potential_value, 1e-7 * std::abs(a.potential_value));
  EXPECT_LT((b.trajectory.X - a.trajectory.X).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_GE(b.min_distance, 0.3 - 1e-6);
}

TEST(Decompose, GroupsThatMeetAreMergedAndSolvedAgain) {
  const Game g = swerve();
  EquilibriumOptions o;
  o.decomposition_margin = 0.0;  // A and B's line is 0.4 m from C's and D's: three groups
  const auto first = interaction_groups(g, rolled_out_guess(g), 0.0);
  ASSERT_EQ(first.size(), 3u);
  const EquilibriumResult r = solve_equilibrium(g, o);
  ASSERT_TRUE(r.ok()) << (r.certificate ? r.certificate->reason : to_string(r.status));
  EXPECT_GT(r.group_merges, 0);  // A and B swerved into C's or D's reach
  EXPECT_LT(r.groups.size(), 3u);
  EXPECT_GE(r.min_distance, 0.3 - 1e-6);
  EXPECT_TRUE(cross_group_contacts(g, r.groups, r.trajectory).empty());
}

TEST(Decompose, GroupCertificateRejectsWhatTheWholeOneRejects) {
  const Game g = grid(2);
  const EquilibriumResult r = solve_equilibrium(g, EquilibriumOptions{});
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r.groups.size(), 2u);
  const Certificate whole = certify(g, r.trajectory);
  const Certificate parts = certify_groups(g, r.groups, r.trajectory);
  EXPECT_TRUE(whole.certified);
  EXPECT_TRUE(parts.certified);
  ASSERT_EQ(parts.agents.size(), 8u);
  for (size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(parts.agents[i].agent, g.agents[i].name);
    EXPECT_NEAR(parts.agents[i].cost, whole.agents[i].cost, 1e-12 * std::abs(whole.agents[i].cost));
  }
  // One agent's controls 1e-4 off the answer: the first-order test sees it in both.
  Trajectory off = r.trajectory;
  off.U.row(g.control_offsets()[5]).array() += 1e-4;
  Ocp ocp = make_agent_cost_ocp(g, 5);
  ocp.rollout(off.U, off.X);
  EXPECT_FALSE(certify(g, off).certified);
  EXPECT_FALSE(certify_groups(g, r.groups, off).certified);
  // Non-finite entries: never certified.
  off.X(0, 3) = std::nan("");
  EXPECT_FALSE(certify_groups(g, r.groups, off).certified);
}

TEST(Decompose, TrajectoryGroupsFollowTheAnswer) {
  const Game g = grid(2);
  const EquilibriumResult r = solve_equilibrium(g, EquilibriumOptions{});
  ASSERT_TRUE(r.ok());
  // The crossings' agents meet within their own crossing only.
  EXPECT_EQ(trajectory_groups(g, r.trajectory, 1.0), r.groups);
  // With a margin that reaches across the 10 m gap (7 m between corners): one group.
  EXPECT_EQ(trajectory_groups(g, r.trajectory, 7.0).size(), 1u);
  Trajectory bad = r.trajectory;
  bad.X(0, 5) = std::nan("");  // unknown: linked to everyone it has a term with
  EXPECT_EQ(trajectory_groups(g, bad, 1.0).size(), 1u);
  EXPECT_THROW(trajectory_groups(g, r.trajectory, -1.0), std::invalid_argument);
}
