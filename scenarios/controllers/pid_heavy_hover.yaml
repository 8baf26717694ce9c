name: pid_heavy_hover
description: >-
  Hover at (0, 1) with a quadrotor 30 % heavier than the controller assumes. The cascaded PID
  (the paper's PD plus integral action on x and y) removes the altitude offset that the PD keeps
  (dm g / kp_y = 7.6 cm); anti-windup by clamping against the motor limits.
initial_state: {x: 0.0, y: 1.0}
plant: {params: {m: 0.234}}
duration: 10.0
controller:
  type: pid
  ki_x: 0.6
  ki_y: 6.0
  model: {m: 0.18, g: 9.8}
  motor_limits: {f_max: 1.764}
setpoint: {x: 0.0, y: 1.0}
