name: open_loop_hover_thrust_step
description: >-
  Open-loop thrust step about hover: u1 = m g + 0.1 N from 0.5 s, u2 = 0; y/u1 = 1/(m s^2).
plant: {kind: fmu, integrator: rk4}
duration: 2.0
controller:
  type: open_loop
  inputs:
    u1: {type: step, time: 0.5, before: 1.764, value: 1.864}
