name: step_xy_analytic_phidot
description: >-
  The (1, 1) step with phidot_des computed analytically from the measured velocity and the
  model acceleration (no finite-difference kick at the step), PD sampled every 5 ms.
plant: {kind: fmu, integrator: rk4}
duration: 10.0
communication_step: 0.001
controller:
  type: pd
  sample_period: 0.005
  phidot_des: analytic
setpoint: {x: 1.0, y: 1.0}
output: {record_interval: 0.005}
