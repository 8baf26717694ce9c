name: gain_tuning
description: >-
  Grid search over the altitude (kp_y, kd_y) and horizontal (kp_x, kd_x) PD gains around the
  paper's values, attitude gains fixed (kp_phi 0.04, kd_phi 0.008), on the combined step to
  (1, 1) through the FMU. Unlike the paper's tuning, the overshoot of BOTH axes counts: the
  objectives are max(x, y overshoot) and max(x, y 2 % settling time), both minimised.
base: ../paper/step_xy.yaml
set:
  plant.fmu: native
  metrics: {wanted: [overshoot, settling_time_2pct, rise_time_10_90, peak_abs_phi, steady_state_error]}
vary:
  controller.gains.kp_y: {values: [4.0, 7.0, 10.0]}
  controller.gains.kd_y: {values: [0.8, 1.42, 2.0, 2.8]}
  controller.gains.kp_x: {values: [1.5, 2.5, 3.5, 4.5]}
  controller.gains.kd_x: {values: [0.3, 0.56, 0.8, 1.1]}
plot:
  kind: pareto
  x: [x.overshoot, y.overshoot]
  y: [x.settling_time_2pct, y.settling_time_2pct]
  x_label: "max overshoot of x and y (%)"
  y_label: "max 2 % settling time of x and y (s)"
  mark:
    controller.gains.kp_y: 7.0
    controller.gains.kd_y: 1.42
    controller.gains.kp_x: 2.5
    controller.gains.kd_x: 0.56
  title: "PD gain grid on the (1, 1) step: Pareto front"
