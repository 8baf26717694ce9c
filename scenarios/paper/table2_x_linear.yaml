name: table2_x_linear
description: >-
  Table II, x: linear plant, step to (1, 0). Published: overshoot 11.78 %, rise time 0.315 s (paper definition).
  Paper mode (ERRATA "How the published tables were produced"): explicit Euler, 1 ms, 10 s,
  g = 9.81, the control computed from the state after each step and applied during the next
  one (the first step has zero input), finite-difference phidot_des.
plant:
  kind: linear
  linear_method: integrator     # the same explicit Euler on the linearised plant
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
setpoint: {x: 1.0, y: 0.0}
metrics:
  wanted: [overshoot, rise_time_paper, rise_time_10_90, settling_time_2pct, steady_state_error, peak_abs_phi]
