name: table3_xy_nonlinear
description: >-
  Table III: nonlinear plant FMU, combined step to (1, 1) (ERRATA item 7). Published: x 20.83 % / 0.289 s, y 3.16 % / 0.400 s.
  Paper mode (ERRATA "How the published tables were produced"): explicit Euler, 1 ms, 10 s,
  g = 9.81, the control computed from the state after each step and applied during the next
  one (the first step has zero input), finite-difference phidot_des.
plant:
  kind: fmu
  integrator: euler
  max_substep: 0.001
  params: {m: 0.18, g: 9.81, L: 0.086, J: 2.5e-4}
duration: 10.0
communication_step: 0.001
controller:
  type: pd
  sample_period: 0.001
  phidot_des: finite_difference
  first_sample: zero            # the paper's first step had zero input (u1 = u2 = 0)
setpoint: {x: 1.0, y: 1.0}
metrics:
  wanted: [overshoot, rise_time_paper, rise_time_10_90, settling_time_2pct, steady_state_error, peak_abs_phi]
