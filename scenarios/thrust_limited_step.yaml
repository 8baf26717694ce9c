name: thrust_limited_step
description: >-
  The (1, 1) step with per-motor thrust limits F1, F2 in [0, 1.2] N (hover needs 0.88 N per
  motor): the actuator block saturates the PD commands, the plant sees the achieved thrusts.
plant: {kind: fmu, integrator: rk4}
duration: 10.0
communication_step: 0.001
controller:
  type: pd
  sample_period: 0.001
  motor_limits: {f_max: 1.2, f_min: 0.0}
setpoint: {x: 1.0, y: 1.0}
