name: open_loop_hover_moment_step
description: >-
  Open-loop moment step about hover (what the transfer function x/u2 = -g/(J s^4) assumes):
  u1 = m g, u2 = 1e-5 N m from 0.5 s; x runs away as -g u2 t^4 / (24 J).
plant: {kind: fmu, integrator: rk4}
duration: 2.0
controller:
  type: open_loop
  inputs:
    u1: {type: hover}
    u2: {type: step, time: 0.5, value: 1.0e-5}
