name: lqr_step_xy_fmu_model
description: >-
  lqr_step_xy with the LQR designed on A, B linearised from the plant FMU at hover (instead of the
  analytic Jacobians); the run's metadata records the model as controller_model. With the
  pythonfmu FMU the gain differs from the analytic one by about 3e-10 (relative).
duration: 5.0
controller:
  type: lqr
  model: {linearization: fmu}
  Q: [20.0, 30.0, 40.0, 3.0, 2.0, 0.04, 4.0, 10.0]
  R: [1.0, 2500.0]
  integral: true
  integral_radius: 0.2
  sample_period: 0.001
  motor_limits: {f_max: 1.764}
setpoint: {x: 1.0, y: 1.0}
