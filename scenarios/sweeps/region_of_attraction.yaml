name: region_of_attraction
description: >-
  Region of attraction of the paper's cascaded PD (accurate mode, no motor limits) over the
  initial tilt and tilt rate, starting at rest at the origin otherwise. Recovered = back within
  2 cm / 2 cm / 0.02 rad of the setpoint (0, 0) and staying there for at least the last 1 s.
  Large initial rates make the vehicle flip a full turn: the PD does not wrap the angle, so it
  then settles at phi = 2 pi with a spurious x offset of 2 pi / kp_x (not recovered).
base: ../paper/recover_phi_1.yaml
set:
  duration: 8.0
  plant.fmu: native
vary:
  initial_state.phi: {linspace: [-3.0, 3.0, 13]}
  initial_state.omega: {linspace: [-150.0, 150.0, 13]}
success:
  recovery_time: {max: 7.0}
plot:
  kind: region_of_attraction
  x: initial_state.phi
  y: initial_state.omega
  settling: recovery_time
  title: "PD region of attraction (recovery to within 2 cm / 0.02 rad)"
