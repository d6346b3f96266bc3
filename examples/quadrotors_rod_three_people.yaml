# The quadrotor-rod experiment (quadrotors_rod_humans.yaml) with three people walking faster,
# 1.3 m/s, from three sides: one from the south and one from the north across the drones' path,
# and one from the east against them. The harder scene of issue 22: the people pass the drones
# sooner and closer, and the planner's prediction (unicycles tracking straight lines) is wrong
# for longer. Everything else as in quadrotors_rod_humans.yaml; 150 steps.
name: quadrotors carrying a rod among three fast walkers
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
    initial_state: [0.4, -3.0, 1.0, 1.5707963]
    cost: {goal: [0.4, 3.0, 1.0, 1.5707963], Q: [10, 10, 0, 0], R: 1, Q_terminal: [20, 20, 0, 0]}
  - name: person2
    dynamics: {type: kinematic_unicycle}
    initial_state: [-0.4, 3.0, 1.0, -1.5707963]
    cost: {goal: [-0.4, -3.0, 1.0, -1.5707963], Q: [10, 10, 0, 0], R: 1, Q_terminal: [20, 20, 0, 0]}
  - name: person3
    dynamics: {type: kinematic_unicycle}
    initial_state: [3.5, 0.9, 1.0, 3.1415927]
    cost: {goal: [-3.5, 0.9, 1.0, 3.1415927], Q: [10, 10, 0, 0], R: 1, Q_terminal: [20, 20, 0, 0]}
constraints:
  - {type: distance_equality, agents: [quad1, quad2], distance: 0.5}
  - {type: cylinder_clearance, agents: [quad1, quad2], around: [person1, person2, person3], radius: 0.6324555, height: 2.0}
  - {type: min_distance, agents: [person1, person2, person3], distance: 0.6}
  - {type: speed_limit, agents: [quad1, quad2], controls: [0, 1, 2], max: 1.2}
  - {type: control_bounds, agents: [quad1, quad2], lower: [none, none, none, -1, -1, -1], upper: [none, none, none, 1, 1, 1]}
  - {type: control_bounds, agents: [person1, person2, person3], lower: [0, -2], upper: [1.8, 2]}
mpc:
  steps: 150
  backend: altro
  time_budget_ms: 20
  ipopt_time_budget_ms: 100  # one control period (see quadrotors_rod_humans.yaml)
  goal_tolerance: 0.1
  # 0.15 m: with the 0.1 m of quadrotors_rod_humans.yaml the 1.3 m/s walkers entered a cylinder
  # in 2 of 20 random scenes (people within +-1 m; by up to 3.0 cm), with 0.13 m in 1 (0.8 mm),
  # with 0.15 m in none (the closest +1.6 cm).
  clearance_margin: 0.15
  reference_speed: {quad1: 0.6, quad2: 0.6, person1: 1.3, person2: 1.3, person3: 1.3}
  people:
    - {agent: person1, preferred_speed: 1.3, max_speed: 1.8, robot_clearance: 0.6, repulsion: 1.0}
    - {agent: person2, preferred_speed: 1.3, max_speed: 1.8, robot_clearance: 0.6, repulsion: 1.0}
    - {agent: person3, preferred_speed: 1.3, max_speed: 1.8, robot_clearance: 0.6, repulsion: 1.0}
