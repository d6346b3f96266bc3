# ilqgames' three-player intersection (intersection.yaml: its cars, pedestrian, lanes, speeds
# and hard constraints) with a proximity cost between every pair whose coefficients are
# inconsistent around the cycle car1 -> car2 -> pedestrian: c^12/c^21 * c^2p/c^p2 * c^p1/c^1p =
# 2 * 3 * 1 = 6, not 1, so no weights make it a weighted potential game (gameplan analyze names
# the cycle). Each wants room within 10 m, beyond the 6 m the constraint requires; car 1 cares
# more about car 2 than car 2 about car 1, and so on. The potential solver refuses it; the
# default (auto) solves it with the direct ALGAMES-style solver on every agent's own cost, and
# the Nash certificate checks the answer. The game with cars for gameplan bench's comparison of
# the direct solvers.
name: three-player intersection, inconsistent proximity coefficients (not a WCPDG)
horizon: 100
dt: 0.1
integrator: euler
agents:
  - name: car1
    dynamics: {type: car, wheelbase: 4.0}
    initial_state: [-2.0, -30.0, 1.5707963267948966, 0.0, 4.0]   # x, y, heading, steering, speed
    cost:
      goal: [0, 0, 0, 0, 8.0]          # only the speed entry is weighted
      Q: [0, 0, 0, 0, 10.0]
      Q_terminal: [0, 0, 0, 0, 10.0]
      R: [0.1, 0.1]
      lanes: [{points: [[-2.0, -1000.0], [-2.0, 1000.0]], weight: 25.0}]
  - name: car2
    dynamics: {type: car, wheelbase: 4.0}
    initial_state: [-10.0, 45.0, -1.5707963267948966, 0.0, 3.0]
    cost:
      goal: [0, 0, 0, 0, 6.0]
      Q: [0, 0, 0, 0, 10.0]
      Q_terminal: [0, 0, 0, 0, 10.0]
      R: [0.1, 0.1]
      lanes:
        - points: [[-10.0, 1000.0], [-10.0, 18.0], [-9.5, 15.0], [-9.0, 14.0], [-7.0, 12.5],
                   [-4.0, 12.0], [1000.0, 12.0]]
          weight: 25.0
  - name: pedestrian
    dynamics: {type: unicycle}
    initial_state: [-11.0, 16.0, 0.0, 1.25]
    cost:
      goal: [0, 0, 0, 1.5]
      Q: [0, 0, 0, 10.0]
      Q_terminal: [0, 0, 0, 10.0]
      R: [0.1, 0.1]
      lanes: [{points: [[-1000.0, 16.0], [1000.0, 16.0]], weight: 25.0}]
constraints:
  - {type: min_distance, distance: 6.0}                       # every pair
  - {type: state_bounds, agents: [car1, car2], lower: [none, none, none, -0.6, 1.0], upper: [none, none, none, 0.6, 12.0]}
  - {type: state_bounds, agents: [pedestrian], lower: [none, none, none, 1.0], upper: [none, none, none, 2.0]}
interactions:
  - type: proximity
    d_m: 10.0
    coefficients: [[0, 2, 1], [1, 0, 3], [1, 1, 0]]
solve:
  # Every agent's optimum alone (its lane and speed, the others ignored) as the start, as in
  # intersection.yaml.
  initial_guess: solo
