# ilqgames' three-player intersection (HJReachability/ilqgames,
# src/three_player_intersection_example.cpp): two cars and a pedestrian, 10 s at dt = 0.1 s.
# Car 1 drives north on x = -2, car 2 comes south on x = -10 and turns left (east) onto y = 12,
# the pedestrian walks east along y = 16. Numbers taken from an earlier version of that file
# (commit 0405bb2): wheelbase 4 m; lane-centre weight 25; nominal speeds 8, 6 and 1.5 m/s with
# weight 10; control weights 0.1 on steering rate and acceleration; initial states as below
# (headings pi/2, -pi/2, 0). The current version (commit 85a1ed7) is another game: speed weight
# 100, car 2 at 5 m/s, the 6 m a hard constraint between every pair, cars with a jerk input, no
# speed or lane-boundary terms. The literal port of that version, its timings beside ilqgames',
# is the crowd issue's small hard scene, not this file.
# What differs from the earlier ilqgames, and why:
#  - the 6 m separation is a hard constraint between every pair (ilqgames penalises it with a
#    soft proximity cost of weight 100 and, measured, ends 3.5-5.3 m apart);
#  - speed limits are hard state bounds (cars 1..12 m/s, pedestrian 1..2 m/s) instead of
#    ilqgames' semi-quadratic costs of weight 100; the lane-boundary costs (half width 2.5 m)
#    are left out: the lane-centre cost keeps the agents in lane;
#  - ilqgames computes feedback Nash equilibria; gameplan computes open-loop ones (the game has
#    no coupling costs, only shared constraints, so it is an exact potential game);
#  - ilqgames' state/control regularisation (1 and 5) is a solver setting, not a cost: omitted;
#  - the steering angle is bounded, |phi| <= 0.6 rad (about 34 degrees): ilqgames leaves it free,
#    and without a bound the optimum drives phi towards the tan(phi) pole at 90 degrees, where the
#    model means nothing and its curvature (1e9 and more) stalls any Newton-type solver.
name: three-player intersection (ilqgames)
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
solve:
  # DDP steps: the cars' curvature (v tan(phi) / L) is what Gauss-Newton iLQR misses; measured on
  # this scene: 242 inner iterations with it, stalled after 2088 without.
  second_order_dynamics: true
  # Start from every agent's optimum alone (its lane and speed, the others ignored) instead of
  # zero controls. Measured (gameplan bench, 30 random starts, one run each): 30/30 certified
  # with 1 restart, 36 +- 10 ms, against 28/30 certified with 4 restarts, 80 +- 31 ms from zero
  # controls; the nominal scene 152 inner iterations, ~27-38 ms (178, ~51-70 ms: the machine's
  # load moved every figure), and another equilibrium, the cars'
  # costs 308 / 351 and the pedestrian's 252 (732 / 807 / 182): the pedestrian waits.
  initial_guess: solo
