name: recover_phi_-0.5
description: >-
  Stability check of the paper: nonlinear plant FMU starting at rest at the origin tilted by
  phi = -0.5 rad, PD holding the setpoint (0, 0); accurate mode. Must return to the origin
  (|x|, |y| < 2 cm, |phi| < 0.02 rad) and stay there.
plant:
  kind: fmu
  integrator: rk4
  params: {m: 0.18, g: 9.8, L: 0.086, J: 2.5e-4}
initial_state: {x: 0.0, y: 0.0, phi: -0.5}
duration: 10.0
communication_step: 0.001
controller:
  type: pd
  sample_period: 0.001
setpoint: {x: 0.0, y: 0.0}
metrics:
  wanted: [recovery_time, peak_abs_phi, control_effort, final_state, steady_state_error]
  recovery_tolerance: {x: 0.02, y: 0.02, phi: 0.02}
