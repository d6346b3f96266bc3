# The goal is 100 m away, the horizon 1 s and the speed bounded by 1 m/s.
name: unreachable goal
horizon: 10
dt: 0.1
agents:
  - {name: a, dynamics: {type: single_integrator, dimension: 2}, initial_state: [0, 0], cost: {goal: [100, 0], R: 1, Q_terminal: 10}}
  - {name: b, dynamics: {type: single_integrator, dimension: 2}, initial_state: [0, 5], cost: {goal: [0, 5], R: 1, Q_terminal: 10}}
constraints:
  - {type: control_bounds, agents: [a], lower: -1, upper: 1}
