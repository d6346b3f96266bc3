# The paper LQ game with player 1 coupling to player 2 through a 3 where player 2 has a 2:
# the cross blocks are not proportional, so no weights satisfy Lemma 1.
name: LQ game that is not a potential game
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
      joint_Q: [[1, -1, 3, 0], [-1, 5, -1, 1], [3, -1, 6, -2], [0, 1, -2, 4]]
  - name: player2
    dynamics:
      type: linear
      A: [[0, 1], [-1, -1]]
      B: [[0], [1]]
    initial_state: [4, 5]
    cost:
      R: [[2]]
      joint_Q: [[1, -1, 2, 0], [-1, 4, -1, 1], [2, -1, 6, 0], [0, 1, 0, 2]]
