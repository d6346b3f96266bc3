# gameplan fit's example: the three unicycles of three_unicycles.yaml with three of their numbers
# unknown (agent1's goal x, agent2's turn-rate weight and the proximity range), to be estimated
# from their observed positions (fit/three_unicycles_observed.csv: the true game's equilibrium,
# every second step, with Gaussian noise of 0.05 m). The truth: goal x 0, R 1, d_m 2; the file
# starts from 0.2, 1.2 and 1.9.
#
# Three unicycles exchange positions across a circle of radius 3 m over 5 s (the paper's
# "Multi-agent Interactive Planning" section, unconstrained). Each agent pays the proximity
# penalty 1{d < d_m} (d - d_m)^2 with d_m = 2 m, weighted by its own caution c^i for every other
# agent (c^ij = c^i: Lemma 4, "each agent treats all others alike"). Agent 1 is far more
# cautious (c^1 = 20 against 1), so it should yield: its path bends the most.
# Choices the paper leaves open: dt = 0.1 s (T = 50 steps), the weights below, v_0 = 0.
name: three unicycles, three numbers to fit
horizon: 50
dt: 0.1
agents:
  - name: agent1
    dynamics: {type: unicycle}
    initial_state: [0.0, 3.0, -1.5708, 0.0]          # p, q, theta, v
    cost:
      goal: [0.2, -3.0, -1.5708, 0.0]
      Q: [0.1, 0.1, 0.0, 0.0]                        # running goal deviation (diagonal)
      R: [1.0, 1.0]                                  # omega, alpha
      Q_terminal: [50.0, 50.0, 0.0, 5.0]
  - name: agent2
    dynamics: {type: unicycle}
    initial_state: [-2.598, -1.5, 0.5236, 0.0]
    cost:
      goal: [2.598, 1.5, 0.5236, 0.0]
      Q: [0.1, 0.1, 0.0, 0.0]
      R: [1.0, 1.2]
      Q_terminal: [50.0, 50.0, 0.0, 5.0]
  - name: agent3
    dynamics: {type: unicycle}
    initial_state: [2.598, -1.5, 2.618, 0.0]
    cost:
      goal: [-2.598, 1.5, 2.618, 0.0]
      Q: [0.1, 0.1, 0.0, 0.0]
      R: [1.0, 1.0]
      Q_terminal: [50.0, 50.0, 0.0, 5.0]
interactions:
  - type: proximity
    d_m: 1.9
    form: treats_others_alike        # c^ij = c^i
    coefficients: {agent1: 20.0, agent2: 1.0, agent3: 1.0}
fit:
  parameters: [agents.agent1.cost.goal.0, agents.agent2.cost.R.1, interactions.0.d_m]
  bounds: {interactions.0.d_m: [0.5, 5.0]}
  noise: 0.05
