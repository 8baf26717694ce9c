name: region_of_attraction_fine
description: >-
  The region of attraction of the paper's cascaded PD (no motor limits) on a fine grid: 316 x 316 =
  99,856 initial tilts and tilt rates, the native plant FMU (every run in the compiled loop, the FMU
  instances reused), recovery to within 2 cm / 2 cm / 0.02 rad of the origin by 7 s and staying
  there. The 13 x 13 map (region_of_attraction) at 24 times the resolution per axis: the boundary
  between recovery and a full flip (phi settling at 2 pi) is a thin, curved band.
base: ../paper/recover_phi_1.yaml
set:
  duration: 8.0
  plant.fmu: native
  metrics: {wanted: [recovery_time, peak_abs_phi]}
vary:
  initial_state.phi: {linspace: [-3.0, 3.0, 316]}
  initial_state.omega: {linspace: [-150.0, 150.0, 316]}
success:
  recovery_time: {max: 7.0}
plot:
  kind: region_of_attraction
  x: initial_state.phi
  y: initial_state.omega
  settling: recovery_time
  title: "PD region of attraction, 316 x 316 initial states (native plant FMU)"
