name: region_of_attraction_motor_limits
description: >-
  The region of attraction of the paper's PD again, now with realistic motors: each rotor's
  thrust limited to [0, 1.8] N (about twice the 0.88 N a rotor needs to hover) by the actuator
  block. Saturated moments cannot stop a fast rotation in time and the vehicle falls away: the
  region shrinks to small angles and rates.
base: ../paper/recover_phi_1.yaml
set:
  duration: 8.0
  plant.fmu: native
  controller.motor_limits: {f_max: 1.8, f_min: 0.0}
vary:
  initial_state.phi: {linspace: [-3.0, 3.0, 13]}
  initial_state.omega: {linspace: [-60.0, 60.0, 13]}
success:
  recovery_time: {max: 7.0}
plot:
  kind: region_of_attraction
  x: initial_state.phi
  y: initial_state.omega
  settling: recovery_time
  title: "PD region of attraction with F1, F2 in [0, 1.8] N"
