name: open_loop_thrust_step
description: >-
  Open-loop step of the thrust as in the paper's figure: u1 = 1 N from t = 0, u2 = 0
  (ERRATA item 8: the paper's open-loop figures start from u1 = 0, below the hover thrust
  m g = 1.764 N, so the quadrotor falls: y = (u1/m - g) t^2 / 2).
plant: {kind: fmu, integrator: rk4}
duration: 2.0
controller:
  type: open_loop
  inputs:
    u1: {type: step, time: 0.0, value: 1.0}
    u2: {type: constant, value: 0.0}
