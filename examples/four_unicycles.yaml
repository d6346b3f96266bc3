# Four unicycles on the corners of a 3 m square drive to the opposite corners over 5 s (the
# paper's constrained example, Fig. four_agents). Each agent's cost is the paper's eq. (cost):
# goal deviation Q, control effort C (here R) and terminal Q_f; the agents are coupled through
# the shared constraints: pairwise distance >= 0.3 m and |omega|, |alpha| <= 3.
# Choices the paper leaves open: dt = 0.1 s (T = 50 steps), the weights below, v_0 = 0.
# The scene is symmetric; the solver breaks the tie with a tiny seeded perturbation of its
# initial guess (solve.seed, solve.perturbation).
name: four unicycles (collision and input constraints)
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
solve:
  seed: 1
  perturbation: 0.001
