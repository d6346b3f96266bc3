name: not a number
horizon: 20
dt: 0.1
agents:
  - {name: a, dynamics: {type: unicycle}, initial_state: [0, .nan, 0, 0], cost: {goal: [2, 0, 0, 0], R: 1}}
