#pragma once
// A trajectory game: N agents with separable dynamics, each with its own cost, pairwise
// interaction costs c^ij_k L^ij, and shared constraints. The Game keeps every player's own cost
// and constraints so that direct game solvers and the Nash certificate can use them.
#include <string>
#include <vector>

#include "gameplan/ocp/ocp.hpp"

namespace gameplan {

/// L^ii: 1/2 (x^i - r_k)' Q (x^i - r_k) + 1/2 u^i' R u^i, terminal 1/2 (x^i_T - r_T)' Q_T (..)
/// (the paper's eq. (cost)), plus lane-centre terms. The reference is one goal column or T+1
/// columns (per-step references); empty = origin.
/// A lane centre the agent tracks: w/2 dist(p, polyline)^2 on its planar position.
struct Lane {
  Mat points;  // 2 x K vertices
  double weight = 0.0;
};

struct OwnCost {
  Mat Q, R, Q_terminal;
  Mat reference;
  std::vector<Lane> lanes;
};

struct Agent {
  std::string name;
  DynamicsPtr dynamics;
  Vec initial_state;
  OwnCost cost;
};

/// A linear-quadratic game's coupling: agent `agent` pays 1/2 x' Q x (stages) and
/// 1/2 x_T' Q_terminal x_T on the joint state of all agents.
struct JointStateCost {
  int agent = 0;
  Mat Q, Q_terminal;
};

/// The pair (i, j) with i < j: agent i pays c_ij[k] L(x^i, x^j) and agent j pays c_ji[k] L.
/// L is the paper's proximity penalty, the same function for both (Assumption 2).
struct Interaction {
  int i = 0, j = 1;
  double d_m = 1.0;
  /// T+1 entries, >= 0. Zero on both sides: no interaction at that step; zero on one side
  /// only is a well-formed game that is not a WCPDG (Lemma 1 fails).
  std::vector<double> c_ij, c_ji;
};

struct SharedConstraint {
  /// SpeedLimit: |v| <= distance on the agent's control (or state) entries `entries` (a norm,
  /// not per axis). CylinderClearance: agents[0] stays out of a vertical cylinder of radius
  /// `distance` and height `height` centred on agents[1]'s 3-D position.
  enum class Kind { MinDistance, DistanceEquality, ControlBounds, StateBounds, SpeedLimit,
                    CylinderClearance };
  Kind kind = Kind::MinDistance;
  std::vector<int> agents;  // two agents for distances and cylinders, one for bounds and speeds
  double distance = 0.0;    // distance, rod length, speed limit or cylinder radius
  double height = 0.0;      // cylinder height
  std::vector<int> entries; // speed limit: entries of the agent's control (or state)
  bool on_controls = true;  // speed limit: on controls (velocity inputs) or on states
  Vec lower, upper;         // bounds (per entry of the agent's control or state)
  std::string describe(const std::vector<Agent>& agents) const;
};

class Game {
 public:
  std::string name;
  int horizon = 0;
  double dt = 0.0;
  std::vector<Agent> agents;
  std::vector<JointStateCost> joint_costs;
  std::vector<Interaction> interactions;
  std::vector<SharedConstraint> constraints;

  int num_agents() const { return static_cast<int>(agents.size()); }
  int joint_state_dim() const;
  int joint_control_dim() const;
  std::vector<int> state_offsets() const;
  std::vector<int> control_offsets() const;
  Vec joint_initial_state() const;
  /// The joint state one step on, every agent by its own dynamics from joint state x with joint
  /// controls u (sizes checked by the caller).
  Vec step_agents(const Vec& x, const Vec& u) const;
  /// Throws std::invalid_argument naming the agent or term that is inconsistent.
  void validate() const;
};

/// Where each agent's state and control sit inside an Ocp (control offset -1: held fixed).
struct AgentLayout {
  std::vector<int> state_offset, control_offset;
};

/// Agent i's own cost J^i as an Ocp over all agents (every agent free). Used to evaluate J^i on
/// joint trajectories and for derivative checks.
Ocp make_agent_cost_ocp(const Game& game, int agent);

/// Agent i's best-response problem: its own cost, its dynamics free, the other agents replayed
/// from `joint` (their controls fixed), and the shared constraints that involve agent i.
Ocp make_best_response_ocp(const Game& game, int agent, const Trajectory& joint);

/// J^i of every agent along a joint trajectory.
std::vector<double> agent_costs(const Game& game, const Trajectory& joint);

/// The shared constraints as constraint terms of an Ocp with the given layout; constraints that
/// do not involve `only_agent` are skipped when it is >= 0.
/// `sources`, when given, receives for each added term the index of its SharedConstraint.
void add_shared_constraints(const Game& game, const AgentLayout& layout, int only_agent, Ocp& ocp,
                            std::vector<int>* sources = nullptr);

/// Smallest distance between any two agents with positions over the trajectory
/// (infinity when fewer than two agents have positions).
double min_pairwise_distance(const Game& game, const Trajectory& joint);

/// Splits a joint trajectory into one agent's states (n x T+1) and controls (m x T).
Trajectory agent_trajectory(const Game& game, const Trajectory& joint, int agent);

}  // namespace gameplan
