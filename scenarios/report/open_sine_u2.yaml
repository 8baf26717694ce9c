name: open_sine_u2
description: "Small sinusoidal moment at hover thrust, u2 = 1e-4 N m sin(2 pi t): the tilt stays below 0.15 rad and H(s) tracks the FMU"
duration: 2.0
controller:
  type: open_loop
  inputs:
    u1: {type: hover}
    u2: {type: sine, amplitude: 1.0e-4, frequency: 1.0}
