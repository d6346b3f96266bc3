# The four-unicycle crossing with proximity costs whose coefficients are inconsistent around a
# cycle: c^12/c^21 * c^23/c^32 * c^31/c^13 = 2 * 3 * 1 = 6, not 1, so no weights make it a
# weighted potential game (gameplan analyze names the cycle). The potential solver cannot
# solve it (gameplan solve --solver potential refuses); the default (auto) solves it with the
# direct ALGAMES-style solver on every agent's own cost, and the same Nash certificate checks
# the answer.
name: four unicycles, inconsistent proximity coefficients (not a WCPDG)
horizon: 50
dt: 0.1
agents:
  - name: agent1
    dynamics: {type: unicycle}
    initial_state: [0.0, 0.0, 0.7854, 0.0]
    cost: {goal: [3.0, 3.0, 0.7854, 0.0], Q: [0.1, 0.1, 0.0, 0.0], R: [1.0, 1.0], Q_terminal: [50.0, 50.0, 0.0, 5.0]}
  - name: agent2
    dynamics: {type: unicycle}
    initial_state: [3.0, 0.0, 2.3562, 0.0]
    cost: {goal: [0.0, 3.0, 2.3562, 0.0], Q: [0.1, 0.1, 0.0, 0.0], R: [1.0, 1.0], Q_terminal: [50.0, 50.0, 0.0, 5.0]}
  - name: agent3
    dynamics: {type: unicycle}
    initial_state: [3.0, 3.0, -2.3562, 0.0]
    cost: {goal: [0.0, 0.0, -2.3562, 0.0], Q: [0.1, 0.1, 0.0, 0.0], R: [1.0, 1.0], Q_terminal: [50.0, 50.0, 0.0, 5.0]}
  - name: agent4
    dynamics: {type: unicycle}
    initial_state: [0.0, 3.0, -0.7854, 0.0]
    cost: {goal: [3.0, 0.0, -0.7854, 0.0], Q: [0.1, 0.1, 0.0, 0.0], R: [1.0, 1.0], Q_terminal: [50.0, 50.0, 0.0, 5.0]}
constraints:
  - type: min_distance        # every pair
    distance: 0.3
  - type: control_bounds      # every agent: omega [rad/s^... per step], alpha
    lower: [-3.0, -3.0]
    upper: [3.0, 3.0]
interactions:
  - type: proximity
    d_m: 1.0
    coefficients: [[0, 2, 1, 1], [1, 0, 3, 1], [1, 1, 0, 1], [1, 1, 1, 0]]
solve:
  seed: 1
  perturbation: 0.001
