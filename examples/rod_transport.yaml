# Two quadrotors carry a rigid 0.5 m rod across a room while two people walk through it (the
# paper's hardware experiment, solved here open-loop over the whole crossing). Quadrotors are
# 6-DOF single integrators (x, y, z, roll, pitch, yaw; controls are velocities, |v| <= 1.2);
# people are single integrators in 3-D at a constant height of 1 m (vertical speed 0,
# |v| <= 1.5). Shared constraints: the rod (distance equality between the two quadrotors), and
# collision avoidance: 0.63 m (= sqrt(0.4), the paper's human radius) between every quadrotor and
# person and between the two people. Costs are the paper's eq. (cost) towards each goal.
# Choices the paper leaves open: dt = 0.1 s, T = 60 steps, the weights below.
name: rod transport between two people
horizon: 60
dt: 0.1
agents:
  - name: quad1
    dynamics: {type: single_integrator, dimension: 6, position_dims: 3}
    initial_state: [-2.0, -0.25, 1.0, 0, 0, 0]
    cost: {goal: [2.0, -0.25, 1.0, 0, 0, 0], Q: [0.5, 0.5, 0.5, 0.1, 0.1, 0.1], R: 1, Q_terminal: 50}
  - name: quad2
    dynamics: {type: single_integrator, dimension: 6, position_dims: 3}
    initial_state: [-2.0, 0.25, 1.0, 0, 0, 0]
    cost: {goal: [2.0, 0.25, 1.0, 0, 0, 0], Q: [0.5, 0.5, 0.5, 0.1, 0.1, 0.1], R: 1, Q_terminal: 50}
  - name: person1
    dynamics: {type: single_integrator, dimension: 3}
    initial_state: [0.5, -2.5, 1.0]
    cost: {goal: [0.5, 2.5, 1.0], Q: 0.5, R: 1, Q_terminal: 50}
  - name: person2
    dynamics: {type: single_integrator, dimension: 3}
    initial_state: [-0.5, 2.5, 1.0]
    cost: {goal: [-0.5, -2.5, 1.0], Q: 0.5, R: 1, Q_terminal: 50}
constraints:
  - {type: distance_equality, agents: [quad1, quad2], distance: 0.5}
  - {type: min_distance, agents: [quad1, person1], distance: 0.63}
  - {type: min_distance, agents: [quad1, person2], distance: 0.63}
  - {type: min_distance, agents: [quad2, person1], distance: 0.63}
  - {type: min_distance, agents: [quad2, person2], distance: 0.63}
  - {type: min_distance, agents: [person1, person2], distance: 0.63}
  - {type: control_bounds, agents: [quad1, quad2], lower: [-1.2, -1.2, -1.2, -1, -1, -1], upper: [1.2, 1.2, 1.2, 1, 1, 1]}
  - {type: control_bounds, agents: [person1, person2], lower: [-1.5, -1.5, 0], upper: [1.5, 1.5, 0]}
