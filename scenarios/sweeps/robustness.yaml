name: robustness
description: >-
  Robustness of the paper's PD to model error and wind: the plant's mass and inertia drawn
  uniformly within +-30 % of nominal while the controller keeps the nominal mass for its hover
  feed-forward, and the amplitude of the x gust (1 - cos, 2-3 s) drawn in [0, 0.4] N, on top of
  the hover-under-wind scenario. Success = recovered (within 5 cm / 2 cm / 0.02 rad) by 7.5 s
  and staying there. The PD has no integral action: a mass error dm leaves an altitude offset
  of dm g / kp_y (7.6 cm at +30 %), so only mass errors within about +-8 % meet the 2 cm
  altitude tolerance; no run loses stability.
base: ../wind_gust_hover.yaml
set:
  plant.fmu: native
  controller.model: {m: 0.18, g: 9.8}
vary:
  plant.params.m: {uniform: [0.7, 1.3], relative: true}
  plant.params.J: {uniform: [0.7, 1.3], relative: true}
  disturbances[1].value: {uniform: [0.0, 0.4]}
samples: 120
seed: 20261212
success:
  recovery_time: {max: 7.5}
plot:
  kind: robustness
  x: plant.params.m
  y: plant.params.J
  worst: peak_abs_phi
  title: "PD robustness: mass and inertia +-30 %, x gust 0-0.4 N"
