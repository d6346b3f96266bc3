# Agent a must move right at least 0.5 m/s but may not pass x = 0.2 m: after a few steps no
# trajectory satisfies both, and the solver must say so.
name: contradictory constraints
horizon: 20
dt: 0.1
agents:
  - {name: a, dynamics: {type: single_integrator, dimension: 2}, initial_state: [0, 0], cost: {goal: [0, 0], R: 1, Q_terminal: 10}}
  - {name: b, dynamics: {type: single_integrator, dimension: 2}, initial_state: [0, 5], cost: {goal: [0, 5], R: 1, Q_terminal: 10}}
constraints:
  - {type: control_bounds, agents: [a], lower: [0.5, -1], upper: [1, 1]}
  - {type: state_bounds, agents: [a], upper: [0.2, none]}
solve: {max_iterations: 10}
