name: waypoints
description: >-
  Fly a square through four waypoints; the setpoint moves on after 0.5 s within 5 cm.
plant: {kind: fmu, integrator: rk4}
duration: 20.0
communication_step: 0.001
controller: {type: pd, sample_period: 0.002}
setpoint:
  waypoints:
    points: [{x: 0.0, y: 1.0}, {x: 1.0, y: 1.0}, {x: 1.0, y: 2.0}, {x: 0.0, y: 2.0}]
    tolerance: 0.05
    hold: 0.5
output: {record_interval: 0.01}
metrics:
  wanted: [peak_abs_phi, control_effort, final_state]
