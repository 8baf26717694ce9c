name: lqr_step_xy
description: >-
  Step to (1, 1) with the discrete LQR (hover linearisation, zero-order hold at 1 ms, Q and R
  below, integral states on x and y integrated within 0.2 m of the goal), motors limited to
  0..1.764 N per rotor.
duration: 5.0
controller:
  type: lqr
  Q: [20.0, 30.0, 40.0, 3.0, 2.0, 0.04, 4.0, 10.0]
  R: [1.0, 2500.0]
  integral: true
  integral_radius: 0.2
  sample_period: 0.001
  motor_limits: {f_max: 1.764}
setpoint: {x: 1.0, y: 1.0}
