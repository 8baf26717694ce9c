name: open_loop_moment_step
description: >-
  Open-loop step of the moment as in the paper: u2 = 1 N m from t = 0 with u1 = 0; phi = u2
  t^2 / (2 J) passes pi at about 0.04 s (ERRATA item 8, u1 = 0 as in the paper's figures).
plant: {kind: fmu, integrator: rk4}
duration: 1.0
controller:
  type: open_loop
  inputs:
    u1: {type: constant, value: 0.0}
    u2: {type: step, time: 0.0, value: 1.0}
