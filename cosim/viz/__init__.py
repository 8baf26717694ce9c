"""Pictures of runs: the quadrotor drawing, the run plot and flight animations.

- :mod:`cosim.viz.drawing` -- :func:`~cosim.viz.drawing.draw_quadrotor`, one frame drawn to scale in world
  coordinates (body of span L, rotors, thrust arrows, goal, trail). Needs only numpy and Pillow; the RL
  environment's ``rgb_array`` render and the animations both use it.
- :mod:`cosim.viz.plotting` -- :func:`~cosim.viz.plotting.plot_result`, the standard plot of a run
  (``plot.png`` in every run folder): positions with setpoints, the angle, the inputs.
- :mod:`cosim.viz.animate` -- GIF (or MP4) animations of recorded runs, several flights overlaid.
- :mod:`cosim.viz.cli` -- the ``quadcosim animate`` subcommand.

Nothing here imports matplotlib, Pillow or imageio at import time: the optional libraries are imported by the
functions that need them.
"""
