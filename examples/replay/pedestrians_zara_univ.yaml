# Fitted by: gameplan fit --tracks data/eth_ucy/crowds_zara01.txt --tracks data/eth_ucy/crowds_zara02.txt
#   --tracks data/eth_ucy/students003.txt --max-windows 60 --max-iterations 15 -o this file
# (Zara 1, Zara 2 and Univ: not Hotel, which examples/replay/hotel_game.yaml replays). The fit ran
# out of iterations (residual 0.693 -> 0.679 m rms); the standard errors were wide (path +- 10.8,
# coefficient +- 3.5, range +- 0.11 m).
# gameplan's pedestrian model: each pedestrian a planar double integrator that prefers to go on
# as it went (it tracks the constant-velocity path from its last observed position and velocity)
# and pays the paper's proximity cost 1{d < d_m} (d - d_m)^2 for every other pedestrian near it,
# the same coefficient for all (an exact potential game). Only the weights' ratios matter.
pedestrian_model:
  weights:
    path: 2.8295147568473507          # 1/2 w |p_k - p_cv,k|^2 at every step: the constant-velocity path
    velocity: 0.6277389690850037      # 1/2 w |v_k - v_0|^2 at every step and the end
    terminal: 0      # 1/2 w |p_T - p_cv,T|^2: the point the observed velocity reaches
    acceleration: 1.0  # 1/2 w |a_k|^2 (kept at 1: the scale)
  interaction:
    coefficient: 0.9634655698425796  # c: each pedestrian's weight on its proximity cost to each other one
    range: 0.5205126449586437         # d_m (m)
  groups:
    distance: 1.5          # closer than this (m) at the last observation ...
    speed_difference: 0.5  # ... and moving alike (m/s): walking together, no proximity cost
fit:
  parameters: [pedestrian_model.weights.path, pedestrian_model.weights.velocity, pedestrian_model.weights.terminal,
               pedestrian_model.interaction.coefficient, pedestrian_model.interaction.range]
