# The paper's two-player LQ game (Sec. "Dyadic Linear Quadratic Interactions", eq. lqgame).
# Player i pays 1/2 x'Q^i x on the joint state x = (x^1, x^2) and 1/2 u^i' R^ii u^i.
# The paper's text has typos here: Q^1 and Q^2 below are as printed, and the potential's Q is
# rows 1-2 of Q^1 with rows 3-4 of Q^2; R^22 = 2 (printed as R^12). The paper states no horizon;
# we choose T = 30 steps (gameplan lq-check --horizon changes it). dt does not enter linear
# dynamics given as matrices; it only labels time in outputs.
name: paper two-player LQ game
horizon: 30
dt: 0.1
agents:
  - name: player1
    dynamics:
      type: linear
      A: [[0, 1], [-1, -1]]
      B: [[0], [1]]
    initial_state: [3, 2]
    cost:
      R: [[3]]
      joint_Q: [[1, -1, 2, 0], [-1, 5, -1, 1], [2, -1, 6, -2], [0, 1, -2, 4]]
  - name: player2
    dynamics:
      type: linear
      A: [[0, 1], [-1, -1]]
      B: [[0], [1]]
    initial_state: [4, 5]
    cost:
      R: [[2]]
      joint_Q: [[1, -1, 2, 0], [-1, 4, -1, 1], [2, -1, 6, 0], [0, 1, 0, 2]]
