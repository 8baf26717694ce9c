name: lqr_circle
description: >-
  Track a circle of radius 0.5 m around (0, 1), one lap in 4 s, with the LQR and velocity
  feed-forward; the quadrotor starts hovering at the circle's first point (0.5, 1).
initial_state: {x: 0.5, y: 1.0}
duration: 8.0
controller:
  type: lqr
  integral: true
  integral_radius: 0.2
  motor_limits: {f_max: 1.764}
setpoint:
  trajectory: {type: circle, period: 4.0, size: 0.5, center: {x: 0.0, y: 1.0}, feed_forward: true}
