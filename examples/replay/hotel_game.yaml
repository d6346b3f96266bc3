# A robot crossing the recorded Hotel scene (ETH) as in examples/replay/hotel.yaml, but predicting
# the people as agents of its own potential game: each visible person a pedestrian of the model
# fitted on the other three scenes of the data (pedestrians_zara_univ.yaml), going on at its
# observed velocity and keeping its distance from the other people. They do not yield to the
# robot (people_share 0): recorded people do not see it. Run:
#   gameplan mpc examples/replay/hotel_game.yaml --episodes K --seed S
name: a unicycle robot among the Hotel scene's pedestrians, the visible ones agents of its game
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
  prediction: game                    # the visible people as agents of the planner's game
  model: pedestrians_zara_univ.yaml   # fitted on the other three scenes
  people_share: 0                     # recorded people do not make way for the robot
  prediction_radius: 6.0
  people:
    replay: {file: ../../data/eth_ucy/biwi_hotel.txt, format: eth-ucy}
    radius: 0.3
