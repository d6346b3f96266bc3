# The paper's two quadrotors carrying a 0.5 m rod (examples/quadrotors_rod_humans.yaml), with
# its two simulated people replaced by the recorded people of the Hotel scene, who walk as
# they walked (gameplan mpc examples/replay/quadrotors_rod_hotel.yaml --episodes K). Each
# episode moves the pair (its centroid) to a random start and goal on opposite sides of the
# scene, 8 m or more apart. A person is a vertical cylinder: the drones keep their horizontal
# distance (robot_radius + radius, plus the margin).
name: quadrotors carrying a rod among the Hotel scene's pedestrians
horizon: 10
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
constraints:
  - {type: distance_equality, agents: [quad1, quad2], distance: 0.5}
  - {type: speed_limit, agents: [quad1, quad2], controls: [0, 1, 2], max: 1.2}
  - {type: control_bounds, agents: [quad1, quad2], lower: [none, none, none, -1, -1, -1], upper: [none, none, none, 1, 1, 1]}
mpc:
  steps: 400
  time_budget_ms: 50
  goal_tolerance: 0.3
  clearance_margin: 0.1
  reference_speed: {quad1: 0.6, quad2: 0.6}
  robot_radius: 0.3
  prediction: constant_velocity
  people:
    replay: {file: ../../data/eth_ucy/biwi_hotel.txt}
    radius: 0.3
