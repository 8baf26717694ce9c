name: step_xy
description: >-
  Closed-loop step to (1, 1), nonlinear plant FMU, accurate mode.
plant:
  kind: fmu
  fmu: python
  integrator: rk4
  params: {m: 0.18, g: 9.8, L: 0.086, J: 2.5e-4}
duration: 10.0
communication_step: 0.001
controller:
  type: pd                      # the paper's gains (ERRATA item 4), corrected x-loop sign
  sample_period: 0.001          # PD sampled every 1 ms and held
  phidot_des: finite_difference # as the paper's code (one-sample kick at the step)
setpoint: {x: 1.0, y: 1.0}
