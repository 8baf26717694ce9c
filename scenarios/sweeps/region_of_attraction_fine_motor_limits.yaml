name: region_of_attraction_fine_motor_limits
description: >-
  The region of attraction with realistic motors (each rotor's thrust in [0, 1.8] N, the actuator
  block) on a fine grid: 316 x 316 = 99,856 initial tilts and tilt rates, native plant FMU, compiled
  loop. Saturated moments cannot stop a fast rotation in time: the region shrinks to small angles and
  rates, and its edge shows where saturation sets in.
base: ../paper/recover_phi_1.yaml
set:
  duration: 8.0
  plant.fmu: native
  controller.motor_limits: {f_max: 1.8, f_min: 0.0}
  metrics: {wanted: [recovery_time, peak_abs_phi]}
vary:
  initial_state.phi: {linspace: [-3.0, 3.0, 316]}
  initial_state.omega: {linspace: [-60.0, 60.0, 316]}
success:
  recovery_time: {max: 7.0}
plot:
  kind: region_of_attraction
  x: initial_state.phi
  y: initial_state.omega
  settling: recovery_time
  title: "PD region of attraction with F1, F2 in [0, 1.8] N, 316 x 316 initial states"
