# Three agents whose proximity coefficients are inconsistent around the cycle a -> b -> c -> a
# (2/1 * 3/1 * 1/1 = 6, not 1): not a weighted potential game.
name: inconsistent coefficients
horizon: 20
dt: 0.1
agents:
  - {name: a, dynamics: {type: single_integrator, dimension: 2}, initial_state: [0, 0], cost: {goal: [2, 2], R: 1, Q_terminal: 10}}
  - {name: b, dynamics: {type: single_integrator, dimension: 2}, initial_state: [2, 0], cost: {goal: [0, 2], R: 1, Q_terminal: 10}}
  - {name: c, dynamics: {type: single_integrator, dimension: 2}, initial_state: [1, 2], cost: {goal: [1, 0], R: 1, Q_terminal: 10}}
interactions:
  - type: proximity
    d_m: 1.0
    coefficients: [[0, 2, 1], [1, 0, 3], [1, 1, 0]]
