"""Linear analysis of the plant and the paper report.

* :mod:`analysis.linearize`: A, B, C, D about hover from the generated Jacobians and from the
  FMU as a black box (the latter implemented once in :mod:`cosim.linearize`, where the LQR and
  MPC blocks use it too)
* :mod:`analysis.lti`: H(s), poles, zeros, controllability, observability, stability verdicts
* :mod:`analysis.closed_loop`: the cascaded PD closed around the linear plant (python-control)
* :mod:`analysis.compare`: FMU versus linear model on the recorded inputs of co-simulation results
* :mod:`analysis.report`: ``quadcosim report`` (REPORT.md, values.json, the paper's figures), a package:
  runs (which co-simulations), numbers (values from runs and linear models), figures, markdown
"""
