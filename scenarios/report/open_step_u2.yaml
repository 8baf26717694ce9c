name: open_step_u2
description: "Paper Figs. 4, 5, 7, 8: open-loop step of the moment u2 = 1 N m at hover thrust u1 = m g (the linear model fails within 0.04 s)"
duration: 0.1
controller:
  type: open_loop
  inputs:
    u1: {type: hover}
    u2: {type: constant, value: 1.0}
