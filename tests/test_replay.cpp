// Planning among recorded people: the replayed world (positions as recorded, people entering
// and leaving), the episodes' draw and the episode's scores (collisions between steps exact).
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>

#include "gameplan/io/scenario.hpp"
#include "gameplan/io/tracks.hpp"
#include "gameplan/mpc/replay.hpp"

namespace gameplan {
namespace {

const std::string kHotel = std::string(GAMEPLAN_EXAMPLES_DIR) + "/../data/eth_ucy/biwi_hotel.txt";

// At every annotated frame the replay gives the recorded positions exactly, between two the
// straight line; nobody is there before their first annotation or after their last.
TEST(Replay, PeopleWalkAsRecorded) {
  const Tracks t = load_eth_ucy(kHotel);
  const int start = t.frames[100];
  const ReplayWorld w(t, start);
  for (int f = 100; f < 140; ++f) {
    const int frame = t.frames[static_cast<size_t>(f)];
    const double time = (frame - start) / t.frame_step * t.dt;
    const auto people = w.at(time);
    const auto& recorded = t.positions.at(frame);
    std::set<int> seen;
    for (const auto& p : people) seen.insert(p.id);
    for (const auto& [id, xy] : recorded) {
      ASSERT_TRUE(seen.count(id)) << "pedestrian " << id << " at frame " << frame;
      for (const auto& p : people)
        if (p.id == id) {
          EXPECT_LT((p.position - xy).norm(), 1e-12) << id;
        }
    }
    // Between this frame and the next: the midpoint of anyone annotated at both.
    const int next = t.frames[static_cast<size_t>(f + 1)];
    for (const auto& p : w.at(time + 0.5 * t.dt)) {
      const auto a = recorded.find(p.id);
      const auto b = t.positions.at(next).find(p.id);
      if (a == recorded.end() || b == t.positions.at(next).end()) continue;
      EXPECT_LT((p.position - 0.5 * (a->second + b->second)).norm(), 1e-12);
      EXPECT_LT((p.velocity - (b->second - a->second) / t.dt).norm(), 1e-9);
    }
  }
  // Someone who leaves: present at the last annotation, gone a moment after.
  const auto& first = t.positions.at(start);
  const int id = first.begin()->first;
  double last = 0.0;
  for (const auto& [frame, people] : t.positions)
    if (people.count(id)) last = (frame - start) / t.frame_step * t.dt;
  const auto has = [&](double time) {
    for (const auto& p : w.at(time))
      if (p.id == id) return true;
    return false;
  };
  EXPECT_TRUE(has(last));
  EXPECT_FALSE(has(last + 0.01));
  EXPECT_GT(w.walkable_box().sizes().minCoeff(), 1.0);
  EXPECT_THROW(ReplayWorld(t, start + 1), ScenarioError);
}

// A person walking past a robot that stands still: a collision counted exactly when the
// clearance between the steps falls below 0, also when both ends of the step are clear.
TEST(Replay, CollisionsBetweenStepsAreCountedExactly) {
  Mat robot = Mat::Zero(2, 3);  // still at the origin for two steps
  const Eigen::Vector2d goal(10, 0);
  for (double offset : {0.55, 0.65}) {
    std::vector<ReplayStep> steps(2);
    steps[0] = {{7}, {Eigen::Vector2d(-1, offset)}, {Eigen::Vector2d(1, offset)}, {}};  // passes at `offset`
    steps[1] = {{7}, {Eigen::Vector2d(1, offset)}, {Eigen::Vector2d(3, offset)}, {}};
    const EpisodeScores s = score_episode(robot, steps, 0.4, goal, 0.1, 0.3, 0.3);
    EXPECT_EQ(s.collisions, offset < 0.6 ? 1 : 0) << offset;
    EXPECT_NEAR(s.min_distance, offset, 1e-12);
    EXPECT_FALSE(s.reached_goal);
    EXPECT_FALSE(s.success);
    EXPECT_TRUE(std::isnan(s.time_to_goal));
  }
  // The closest approach of two moving points, against dense sampling.
  const Eigen::Vector2d p0(0, 0), p1(1, 0.2), q0(0.8, -1), q1(0.1, 1.1);
  double sampled = 1e9;
  for (int i = 0; i <= 100000; ++i) {
    const double s = i / 100000.0;
    sampled = std::min(sampled, ((p0 + s * (p1 - p0)) - (q0 + s * (q1 - q0))).norm());
  }
  EXPECT_NEAR(clearance_between(p0, p1, q0, q1, 0.25), sampled - 0.25, 1e-9);
}

// A straight walk to the goal: reached in time, the path as long as the line, no irregularity
// and no jerk at constant speed.
TEST(Replay, ScoresOfAStraightWalk) {
  Mat robot(2, 11);
  for (int k = 0; k <= 10; ++k) robot.col(k) << 0.4 * k, 0.0;
  const EpisodeScores s = score_episode(robot, std::vector<ReplayStep>(10), 0.4, Eigen::Vector2d(3.2, 0), 0.05, 0.3, 0.3);
  EXPECT_TRUE(s.success);
  EXPECT_NEAR(s.time_to_goal, 8 * 0.4, 1e-12);
  EXPECT_NEAR(s.path_length, 3.2, 1e-12);
  EXPECT_NEAR(s.path_irregularity, 0.0, 1e-9);
  EXPECT_NEAR(s.jerk, 0.0, 1e-9);
  EXPECT_EQ(s.collisions, 0);
}

// The same seed draws the same episodes; starts and goals on opposite sides, 8 m apart.
TEST(Replay, EpisodesAreReproducibleFromTheirSeed) {
  const Tracks t = load_eth_ucy(kHotel);
  const auto a = draw_episodes(t, 20, 5, 30.0), b = draw_episodes(t, 20, 5, 30.0), c = draw_episodes(t, 20, 6, 30.0);
  ASSERT_EQ(a.size(), 20u);
  bool differs = false;
  const ReplayWorld w(t, t.frames.front());
  for (size_t e = 0; e < a.size(); ++e) {
    EXPECT_EQ(a[e].start_frame, b[e].start_frame);
    EXPECT_EQ(a[e].start, b[e].start);
    EXPECT_EQ(a[e].goal, b[e].goal);
    differs = differs || a[e].start != c[e].start;
    EXPECT_GE((a[e].goal - a[e].start).norm(), 8.0);
    EXPECT_TRUE(w.walkable_box().contains(a[e].start) && w.walkable_box().contains(a[e].goal));
    EXPECT_GE(static_cast<double>(t.frames.back() - a[e].start_frame) / t.frame_step * t.dt, 30.0);
  }
  EXPECT_TRUE(differs) << "another seed must draw other episodes";
  EXPECT_THROW(draw_episodes(t, 1, 1, 1e6), std::invalid_argument);
}


// The made-up scenes below: the Hotel example's robot from (0, 0) to (10, 0) among made-up
// tracks (a frame every 10, 0.4 s apart), without a time budget (the same plans on any machine),
// every step's scene recorded.
struct MadeUpScene {
  Scenario sc = load_scenario(std::string(GAMEPLAN_EXAMPLES_DIR) + "/replay/hotel.yaml");
  ReplayRunOptions o;
  EpisodeDraw d;
  Tracks t;
  MadeUpScene(const std::string& name, ReplayPrediction prediction, int steps) : o(replay_run_options(sc)) {
    o.prediction = prediction;
    o.planner.time_budget_ms = 0;
    o.max_steps = steps;
    o.record_frames = true;
    d.start_frame = 0;
    d.start = Eigen::Vector2d(0, 0);
    d.goal = Eigen::Vector2d(10, 0);
    t.source = name;
    for (int i = 0; i <= 40; ++i) t.frames.push_back(10 * i);
  }
  ReplayEpisode run() const { return run_replay_episode(sc.game, t, d, o); }
};

// A person walking head-on at the robot, as agents of the planner's game (prediction: game).
// Alone, the person's equilibrium is its constant-velocity path whatever the robot does when
// people do not yield (people_share 0), and the robot's plan keeps clear of it; when they make
// way as much as the robots (people_share 1, the variational equilibrium) the predicted person
// steps aside from that path.
TEST(Replay, GamePredictionsPutThePeopleInThePlannersGame) {
  MadeUpScene m("a person walking west", ReplayPrediction::Game, 30);
  for (int i = 0; i <= 40; ++i) m.t.positions[10 * i][7] = Eigen::Vector2d(5.5 - 0.4 * i, 0.1);  // 1 m/s
  const Scenario& sc = m.sc;
  ReplayRunOptions& o = m.o;
  const double dt = sc.game.dt, v = -1.0, clearance = o.robot_radius + o.person_radius + sc.mpc.clearance_margin;
  double deviation[2] = {0, 0};
  for (double share : {0.0, 1.0}) {
    o.people_share = share;
    const ReplayEpisode ep = m.run();
    ASSERT_GE(ep.frames.size(), 20u);
    for (size_t k = 1; k < 20; ++k) {  // from the second step on: the velocity is observed
      const ReplayFrame& f = ep.frames[k];
      ASSERT_EQ(f.predicted.size(), 1u) << k;
      const Mat& p = f.predicted[0];
      for (int j = 0; j < p.cols(); ++j) {
        const Eigen::Vector2d cv = f.people[0] + Eigen::Vector2d(v * dt * j, 0.0);
        deviation[share > 0] = std::max(deviation[share > 0], (p.col(j) - cv).norm());
        if (share == 0) {
          EXPECT_GE((f.plan.col(j) - p.col(j)).norm(), clearance - 1e-5) << "step " << k << ", " << j;
        }
      }
    }
    EXPECT_EQ(ep.scores.collisions, 0) << share;
  }
  EXPECT_LT(deviation[0], 1e-6);
  EXPECT_GT(deviation[1], 0.05);
}

// At people_share 0 the people do not see the robots, so the planner's game separates: the
// people's equilibrium among themselves, then the robot's plan around it. Two people passing
// each other within the model's range, the robot among them: the game solved whole at shares
// 1e-3 and 1e-4 comes to the separated answer as the share goes to 0.
TEST(Replay, TheGameWithPeopleWhoDoNotYieldSeparates) {
  MadeUpScene m("two people passing", ReplayPrediction::Game, 15);
  for (int i = 0; i <= 40; ++i) {
    m.t.positions[10 * i][3] = Eigen::Vector2d(5.5 - 0.4 * i, 0.4);  // west at 1 m/s
    m.t.positions[10 * i][4] = Eigen::Vector2d(2.0 + 0.4 * i, 1.0);  // east at 1 m/s, 0.6 m beside
  }
  const Scenario& sc = m.sc;
  ReplayRunOptions& o = m.o;
  o.people_share = 0.0;
  const ReplayEpisode apart = m.run();
  EXPECT_EQ(apart.flagged, 0);
  double bent = 0.0, gap[2] = {0, 0};
  for (int e = 0; e < 2; ++e) {
    o.people_share = e == 0 ? 1e-3 : 1e-4;
    const ReplayEpisode whole = m.run();
    EXPECT_EQ(whole.flagged, 0) << o.people_share;
    ASSERT_EQ(apart.frames.size(), whole.frames.size());
    for (size_t k = 1; k < apart.frames.size(); ++k) {
      const ReplayFrame &a = apart.frames[k], &b = whole.frames[k];
      ASSERT_EQ(a.predicted.size(), 2u);
      ASSERT_EQ(b.predicted.size(), 2u);
      gap[e] = std::max(gap[e], (a.plan - b.plan).cwiseAbs().maxCoeff());
      for (const Mat& p : a.predicted) {
        const Mat* same = nullptr;  // the same person in the other run: where it is now
        for (const Mat& q : b.predicted)
          if ((q.col(0) - p.col(0)).norm() < 1e-6) same = &q;
        ASSERT_NE(same, nullptr) << "step " << k;
        gap[e] = std::max(gap[e], (p - *same).cwiseAbs().maxCoeff());
        // Not constant velocity: the proximity cost bends the paths that come within range.
        const Eigen::Vector2d v = (p.col(1) - p.col(0)) / sc.game.dt;
        for (int j = 0; j < p.cols(); ++j) bent = std::max(bent, (p.col(j) - p.col(0) - j * sc.game.dt * v).norm());
      }
    }
  }
  EXPECT_LT(gap[0], 3e-3);
  EXPECT_LT(gap[1], 0.3 * gap[0]) << "the whole game's answer must come to the separated one";
  EXPECT_GT(bent, 1e-2) << "the people's paths should interact";
}

// A collision with someone the recording had not shown for kAppearanceTime counts as one on
// appearance, the whole contact with them as it began; one with someone recorded long before
// does not.
TEST(Replay, CollisionsOnAPersonsAppearanceAreCountedApart) {
  const Mat robot = Mat::Zero(2, 9);  // standing at the origin
  std::vector<ReplayStep> steps(8);
  for (int k = 0; k < 8; ++k) {
    // Person 1 appears 0.3 m from the robot at step 2 and stays 6 steps; person 2, recorded for
    // 10 s, walks through the robot at steps 6 and 7.
    if (k >= 2) steps[static_cast<size_t>(k)] = {{1}, {Eigen::Vector2d(0.3, 0)}, {Eigen::Vector2d(0.3, 0)}, {0.1 * (k - 2)}};
    if (k >= 6) {
      ReplayStep& st = steps[static_cast<size_t>(k)];
      st.ids.push_back(2);
      st.from.push_back(Eigen::Vector2d(0.2 * (k - 7), 0.1));
      st.to.push_back(Eigen::Vector2d(0.2 * (k - 6), 0.1));
      st.recorded_for.push_back(10.0);
    }
  }
  EpisodeScores s = score_episode(robot, steps, 0.1, Eigen::Vector2d(5, 0), 0.1, 0.3, 0.3);
  EXPECT_EQ(s.collisions, 6);                // steps 2..7
  EXPECT_EQ(s.collisions_on_appearance, 4);  // steps 2..5: person 1 alone, past 0.5 s at 5 but still the same contact
  // Without person 2 every collision is person 1's, begun on its appearance.
  for (auto& st : steps)
    if (st.ids.size() == 2) st = {{1}, {st.from[0]}, {st.to[0]}, {st.recorded_for[0]}};
  s = score_episode(robot, steps, 0.1, Eigen::Vector2d(5, 0), 0.1, 0.3, 0.3);
  EXPECT_EQ(s.collisions, 6);
  EXPECT_EQ(s.collisions_on_appearance, 6);
}

// prediction: recorded gives the planner the recording's own future: a person who turns is
// predicted turning, where constant velocity would go straight on.
TEST(Replay, RecordedPredictionsAreTheRecording) {
  MadeUpScene m("a person turning", ReplayPrediction::Recorded, 10);
  for (int i = 0; i <= 40; ++i) {
    const double a = 0.1 * i;  // along a circle of radius 4 m about (4, 4.5): 1 m/s
    m.t.positions[10 * i][9] = Eigen::Vector2d(4.0 + 4.0 * std::sin(a), 4.0 - 4.0 * std::cos(a) + 0.5);
  }
  const ReplayEpisode ep = m.run();
  const ReplayWorld w(m.t, 0);
  ASSERT_EQ(ep.frames.size(), 10u);
  for (const ReplayFrame& f : ep.frames) {
    ASSERT_EQ(f.predicted.size(), 1u);
    for (int j = 0; j < f.predicted[0].cols(); ++j)
      EXPECT_LT((f.predicted[0].col(j) - w.at(f.t + j * m.sc.game.dt).at(0).position).norm(), 1e-12);
  }
}

}  // namespace
}  // namespace gameplan
