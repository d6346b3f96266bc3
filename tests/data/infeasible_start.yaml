# Two agents that start 0.1 m apart with a 0.3 m collision constraint.
name: infeasible start
horizon: 20
dt: 0.1
agents:
  - {name: a, dynamics: {type: unicycle}, initial_state: [0, 0, 0, 0], cost: {goal: [2, 0, 0, 0], R: 1, Q_terminal: 10}}
  - {name: b, dynamics: {type: unicycle}, initial_state: [0.1, 0, 0, 0], cost: {goal: [-2, 0, 0, 0], R: 1, Q_terminal: 10}}
constraints:
  - {type: min_distance, distance: 0.3}
