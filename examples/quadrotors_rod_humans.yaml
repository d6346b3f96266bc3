# The paper's experiment (Sec. Experiments): two quadrotors carry a rigid 0.5 m rod across a room
# while two people walk through it, planned in a receding-horizon loop (`gameplan mpc`).
# Quadrotors: 6-DOF single integrators (x, y, z, roll, pitch, yaw; controls: linear and angular
# velocities), linear speed |v| <= 1.2 m/s as a bound on the speed itself. People: unicycles at a
# constant height of 1 m (state x, y, z, heading; controls speed <= 1.5 m/s and turn rate), each
# a vertical cylinder of radius sqrt(0.4) m and height 2 m that the quadrotors keep out of. The rod
# is a distance equality between the quadrotors. Costs: the paper's eq. (cost) for every agent
# (people included: the drones are assumed to know their goals), tracking a straight-line
# reference from its start to its goal. Horizon 0.5 s with steps of 0.1 s, as in the paper.
# Choices the paper leaves open: the room and the start/goal positions, the weights, the
# reference speeds, 0.6 m between the two people, turn rates within +-2 rad/s, a 0.1 m planning
# margin on the cylinders, and the world's people: a social-force model (mpc.people) that the
# planner does not know.
name: quadrotors carrying a rod among walking people
horizon: 5
dt: 0.1
agents:
  - name: quad1
    dynamics: {type: single_integrator, dimension: 6, position_dims: 3}
    initial_state: [-2.5, -0.25, 1.0, 0, 0, 0]
    cost: {goal: [2.5, -0.25, 1.0, 0, 0, 0], Q: [10, 10, 10, 1, 1, 1], R: 1, Q_terminal: [20, 20, 20, 1, 1, 1]}
  - name: quad2
    dynamics: {type: single_integrator, dimension: 6, position_dims: 3}
    initial_state: [-2.5, 0.25, 1.0, 0, 0, 0]
    cost: {goal: [2.5, 0.25, 1.0, 0, 0, 0], Q: [10, 10, 10, 1, 1, 1], R: 1, Q_terminal: [20, 20, 20, 1, 1, 1]}
  - name: person1
    dynamics: {type: kinematic_unicycle}
    initial_state: [0.4, -2.5, 1.0, 1.5707963]
    cost: {goal: [0.4, 2.5, 1.0, 1.5707963], Q: [10, 10, 0, 0], R: 1, Q_terminal: [20, 20, 0, 0]}
  - name: person2
    dynamics: {type: kinematic_unicycle}
    initial_state: [-0.4, 2.5, 1.0, -1.5707963]
    cost: {goal: [-0.4, -2.5, 1.0, -1.5707963], Q: [10, 10, 0, 0], R: 1, Q_terminal: [20, 20, 0, 0]}
constraints:
  - {type: distance_equality, agents: [quad1, quad2], distance: 0.5}
  - {type: cylinder_clearance, agents: [quad1, quad2], around: [person1, person2], radius: 0.6324555, height: 2.0}
  - {type: min_distance, agents: [person1, person2], distance: 0.6}
  - {type: speed_limit, agents: [quad1, quad2], controls: [0, 1, 2], max: 1.2}
  - {type: control_bounds, agents: [quad1, quad2], lower: [none, none, none, -1, -1, -1], upper: [none, none, none, 1, 1, 1]}
  - {type: control_bounds, agents: [person1, person2], lower: [0, -2], upper: [1.5, 2]}
mpc:
  steps: 120
  backend: altro
  time_budget_ms: 20       # a solve that runs longer returns what it has, flagged
  # IPOPT (--backend ipopt) gets one control period: its steps took a median 26 ms here (3
  # iterations of ~6 ms: MUMPS analyses and factors at every one), so at 20 ms it cut 1733 of
  # 2400 steps over 20 random scenes; at 100 ms 20 (0.8 %).
  ipopt_time_budget_ms: 100
  goal_tolerance: 0.1
  # The drones plan 0.1 m beyond the people's cylinders: the world's people do not walk as the
  # planner predicts (measured over 20 random scenes: with no margin 6 of 20 runs entered a
  # cylinder by up to 6.8 cm; with 0.1 m none did).
  clearance_margin: 0.1
  reference_speed: {quad1: 0.6, quad2: 0.6, person1: 1.0, person2: 1.0}
  people:
    - {agent: person1, preferred_speed: 1.0, max_speed: 1.5, robot_clearance: 0.6, repulsion: 1.0}
    - {agent: person2, preferred_speed: 1.0, max_speed: 1.5, robot_clearance: 0.6, repulsion: 1.0}
