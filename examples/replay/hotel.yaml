# A robot crossing the recorded Hotel scene (ETH) among the people as they walked: they do not
# react to it, so every collision counts against the planner (SocNavBench's replay). Each
# episode (gameplan mpc examples/replay/hotel.yaml --episodes K --seed S) starts at a random
# frame with the robot's start and goal on opposite sides of the scene, at least 8 m apart;
# they replace the start and goal written here.
name: a unicycle robot among the Hotel scene's pedestrians
horizon: 20          # 2 s of plan
dt: 0.1              # the control period (the recording's 0.4 s interpolated)
agents:
  - name: robot
    dynamics: {type: unicycle}
    initial_state: [0, 0, 0, 0]
    cost:
      goal: [10, 0, 0, 0]
      Q: [1, 1, 0, 0]
      R: [1, 1]
      Q_terminal: [20, 20, 0, 5]
constraints:
  - {type: control_bounds, lower: [-2, -2], upper: [2, 2]}     # turn rate, acceleration
  - {type: state_bounds, lower: [none, none, none, -0.2], upper: [none, none, none, 1.2]}  # speed (m/s)
mpc:
  steps: 400                      # the time limit: 40 s
  time_budget_ms: 50              # per plan: a plan that runs out returns its best, flagged
  goal_tolerance: 0.3
  reference_speed: {robot: 1.0}
  clearance_margin: 0.1
  robot_radius: 0.3
  prediction: constant_velocity
  prediction_radius: 6.0
  people:
    replay: {file: ../../data/eth_ucy/biwi_hotel.txt, format: eth-ucy}
    radius: 0.3
