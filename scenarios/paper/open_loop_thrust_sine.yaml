name: open_loop_thrust_sine
description: >-
  Open-loop sinusoidal thrust (the paper's "Sinusoidal Response - Thrust Input"):
  u1 = sin(2 pi t) N, u2 = 0 (u1 = 0 mean, as in the paper's figures).
plant: {kind: fmu, integrator: rk4}
duration: 5.0
controller:
  type: open_loop
  inputs:
    u1: {type: sine, amplitude: 1.0, frequency: 1.0}
