name: mpc_figure_eight
description: >-
  Track a figure eight (lemniscate of Gerono, half-width 1 m, one lap in 8 s) with the MPC and
  the reference's velocity as feed-forward (the MPC extrapolates the reference over its horizon).
initial_state: {x: 0.0, y: 1.0}
duration: 16.0
controller:
  type: mpc
  motor_limits: {f_max: 1.764}
setpoint:
  trajectory: {type: lemniscate, period: 8.0, size: 1.0, center: {x: 0.0, y: 1.0}, feed_forward: true}
