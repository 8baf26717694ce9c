name: mpc_step_xy
description: >-
  Step to (1, 1) with the constrained linear MPC at 50 Hz (OSQP, horizon 20 = 0.4 s, terminal
  cost from the Riccati equation): the per-motor thrust limits 0..1.764 N are hard constraints,
  |phi| <= 0.6 rad a soft one.
duration: 5.0
controller:
  type: mpc
  sample_period: 0.02
  horizon: 20
  Q: [20.0, 30.0, 40.0, 3.0, 2.0, 0.04]
  R: [1.0, 2500.0]
  soft_limits: {phi: 0.6}
  motor_limits: {f_max: 1.764}
setpoint: {x: 1.0, y: 1.0}
