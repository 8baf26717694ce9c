name: wind_gust_hover
description: >-
  Hover at (0, 1) under wind: a steady 0.02 N headwind, a 1 - cos gust of 0.15 N in x
  between 2 s and 3 s, a 0.1 N updraft window from 5 s to 5.5 s and a small torque step.
  The PD has no integral action, so the steady wind leaves an x offset.
plant: {kind: fmu, integrator: rk4}
initial_state: {x: 0.0, y: 1.0}
duration: 8.0
communication_step: 0.001
controller:
  type: pd
  sample_period: 0.001
setpoint: {x: 0.0, y: 1.0}
disturbances:
  - {signal: wind_fx, type: constant, value: 0.02}
  - {signal: wind_fx, type: gust, start: 2.0, end: 3.0, value: 0.15, shape: one_minus_cosine}
  - {signal: wind_fy, type: gust, start: 5.0, end: 5.5, value: 0.1}
  - {signal: torque_dist, type: step, time: 6.0, value: 1.0e-4}
metrics:
  wanted: [peak_abs_phi, control_effort, final_state, steady_state_error, recovery_time]
  recovery_tolerance: {x: 0.05, y: 0.02, phi: 0.02}
