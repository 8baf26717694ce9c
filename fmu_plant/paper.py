"""The paper's constants, in one place: Table I, the paper-mode conventions, Tables II/III.

Everything that reproduces or compares with the paper imports these (the scenario schema,
``quadcosim paper``, the report); tests keep their own literal copies so that they stay
independent. The PD gains are :data:`controllers.pd_law.PAPER_GAINS` (that module must stay
dependency-free: it is shipped inside the PD FMU). See docs/errata.md for the corrections.
"""

from __future__ import annotations

# Table I (PAPER_VALUES) and the paper-mode gravity (PAPER_MODE_G = 9.81, not the 9.8 the
# paper states) live in the dependency-free plant core, which the FMU ships.
from .core.params import PAPER_MODE_G, PAPER_VALUES

__all__ = ["LINEAR_PAPER", "PAPER_MODE", "PAPER_MODE_G", "PAPER_MODE_PD", "PAPER_VALUES", "PUBLISHED",
           "TABLE_SCENARIOS"]

#: Scenario changes (key paths) that turn an accurate scenario into the paper's conventions
#: ("How the published tables were produced"): explicit Euler at 1 ms, g = 9.81 ...
PAPER_MODE = {"plant.params.g": PAPER_MODE_G, "plant.integrator": "euler", "plant.max_substep": 1e-3}
#: ... the control from the state after each step applied during the next (zero first input),
#: phidot_des by finite difference
PAPER_MODE_PD = {"controller.first_sample": "zero", "controller.phidot_des": "finite_difference"}
#: ... and the linear plant integrated by the same explicit Euler
LINEAR_PAPER = {"plant.linear_method": "integrator"}

#: Tables II (linear, separate x and y steps) and III (nonlinear, the combined step to (1, 1)):
#: (plant, axis) -> overshoot %, rise time in seconds (the paper's definition; its "ms" digits
#: are hundredths of a second), the rise time as printed.
PUBLISHED = {
    ("linear", "x"): {"overshoot": 11.78, "rise_time_paper": 0.315, "printed_rise": "31.5 ms"},
    ("linear", "y"): {"overshoot": 7.78, "rise_time_paper": 0.321, "printed_rise": "32 ms (caption: 32.1 ms)"},
    ("nonlinear", "x"): {"overshoot": 20.83, "rise_time_paper": 0.289, "printed_rise": "28 ms"},
    ("nonlinear", "y"): {"overshoot": 3.16, "rise_time_paper": 0.400, "printed_rise": "40 ms"},
}

#: The scenario files (under scenarios/paper/) behind each published number:
#: (plant, axis) -> (paper-mode scenario, accurate-mode scenario).
TABLE_SCENARIOS = {
    ("linear", "x"): ("table2_x_linear", "step_x_linear"),
    ("linear", "y"): ("table2_y_linear", "step_y_linear"),
    ("nonlinear", "x"): ("table3_xy_nonlinear", "step_xy"),
    ("nonlinear", "y"): ("table3_xy_nonlinear", "step_xy"),
}
