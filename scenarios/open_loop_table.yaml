name: open_loop_table
description: >-
  Open-loop inputs from a CSV table (data/thrust_profile.csv): a thrust pulse linearly
  interpolated, then a moment doublet held sample by sample.
plant: {kind: fmu, integrator: rk4}
duration: 3.0
controller:
  type: open_loop
  inputs:
    u1: {type: table, file: data/thrust_profile.csv, column: u1}
    u2: {type: table, file: data/thrust_profile.csv, column: u2, interpolation: previous}
