"""Which co-simulations the report runs, and running them (cached).

Every run is a scenario of ``scenarios/`` (name relative to it, without ``.yaml``), either
as written (``variant=None``) or turned into the paper's conventions (``variant="paper"``)
by the overrides of :mod:`fmu_plant.paper`, plus optional extra key-path changes.
"""

from __future__ import annotations

from pathlib import Path

from cosim.master import run_scenario
from cosim.resources import scenario_root
from cosim.scenario import load_scenario, read_yaml
from fmikit.keypath import apply_values
from fmu_plant.paper import LINEAR_PAPER, PAPER_MODE, PAPER_MODE_PD

from ..errors import AnalysisError

ROOT = Path(__file__).resolve().parents[2]
SCENARIO_ROOT = scenario_root()  # the checkout's scenarios/ or the wheel's copy (cosim.resources)

#: the open-loop runs (Section 2): (scenario, figure title, figure caption)
OPEN_LOOP_RUNS = (
    ("paper/open_loop_thrust_sine", "u1 = sin(2 pi t) N (the paper's inputs, u1 = 0 mean)",
     "Paper Fig. 2: sinusoidal response, thrust input"),
    ("report/open_sine_u2", "u2 = 1e-4 sin(2 pi t) N m, u1 = m g",
     "Sinusoidal response, moment input at hover thrust (small amplitude)"),
    ("paper/open_loop_thrust_step", "Step u = (1 N, 0) (the paper's inputs)",
     "Paper Figs. 3 and 6: open-loop step of the thrust, FMU and H(s)"),
    ("paper/open_loop_moment_step", "Step u2 = 1 N m with u1 = 0 (the paper's inputs)",
     "Paper Figs. 4 and 5: open-loop step of the moment as the paper ran it (u1 = 0, erratum 8)"),
    ("open_loop_hover_moment_step", "Step u2 = 1e-5 N m at 0.5 s, u1 = m g",
     "Open-loop step of the moment about hover, small amplitude: FMU and H(s) agree"),
    ("report/open_step_u2", "Step u2 = 1 N m at u1 = m g",
     "Open-loop step of the moment about hover, u2 = 1 N m: H(s) fails within 0.04 s"),
)
#: the moment step from hover where the linear model fails (Section 3) and its amplitude sweep
FAILURE_RUN = "report/open_step_u2"
SWEEP_AMPLITUDES = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0)

#: the runs behind Tables II and III: (plant, axis) -> {"paper_mode": (file, variant), "accurate": ...}
#: (Table III from the combined step, erratum 7)
TABLE_RUNS = {
    ("linear", "x"): {"paper_mode": ("paper/table2_x_linear", None), "accurate": ("paper/step_x_linear", None)},
    ("linear", "y"): {"paper_mode": ("paper/table2_y_linear", None), "accurate": ("paper/step_y_linear", None)},
    ("nonlinear", "x"): {"paper_mode": ("paper/table3_xy_nonlinear", None), "accurate": ("paper/step_xy", None)},
    ("nonlinear", "y"): {"paper_mode": ("paper/table3_xy_nonlinear", None), "accurate": ("paper/step_xy", None)},
}
#: the closed-loop figures: name -> {(plant, mode): (file, variant)}
FIGURE_RUNS = {
    "closed_step_x": {("linear", "accurate"): ("paper/step_x_linear", None),
                      ("linear", "paper"): ("paper/table2_x_linear", None),
                      ("fmu", "accurate"): ("paper/step_x", None), ("fmu", "paper"): ("paper/step_x", "paper")},
    "closed_step_y": {("linear", "accurate"): ("paper/step_y_linear", None),
                      ("linear", "paper"): ("paper/table2_y_linear", None),
                      ("fmu", "accurate"): ("paper/step_y", None), ("fmu", "paper"): ("paper/step_y", "paper")},
    "closed_step_xy": {("linear", "accurate"): ("paper/step_xy_linear", None),
                       ("linear", "paper"): ("paper/step_xy_linear", "paper"),
                       ("fmu", "accurate"): ("paper/step_xy", None),
                       ("fmu", "paper"): ("paper/table3_xy_nonlinear", None)},
}
#: the recoveries from a tilt (Section 6): (scenario, phi_0, paper figure)
RECOVERY_RUNS = (("paper/recover_phi_-0.5", -0.5, 15), ("paper/recover_phi_1", 1.0, 16))


def scenario_path(name):
    """``name`` relative to scenarios/, without .yaml (e.g. 'paper/step_x')."""
    return SCENARIO_ROOT / f"{name}.yaml"


def variant_mapping(name, variant=None, extra=None):
    """The scenario ``name`` as a mapping, turned to paper mode if ``variant == 'paper'``."""
    base = read_yaml(scenario_path(name))
    over = {}
    if variant == "paper":
        over.update(PAPER_MODE)
        if base["controller"]["type"] == "pd":
            over.update(PAPER_MODE_PD)
        if base.get("plant", {}).get("kind") == "linear":
            over.update(LINEAR_PAPER)
    elif variant is not None:
        raise AnalysisError(f"variant: expected None or 'paper', got {variant!r}")
    over.update(extra or {})
    return apply_values(base, over)


def default_fmu():
    """The plant FMU in the default build folder (rebuilt if stale)."""
    from fmu_plant.build import ensure_fmu

    return ensure_fmu("python")


class Runs:
    """The report's co-simulations: each run once through the master, cached by key."""

    def __init__(self, fmu_path):
        self.fmu_path = Path(fmu_path)
        self.results = {}  # key -> (Scenario, Result)

    def __len__(self):
        return len(self.results)

    def run(self, name, variant=None, extra=None, key=None):
        """(scenario, result) of scenario ``name`` (variant, extra changes), run on first use."""
        key = key or (name, variant)
        if key not in self.results:
            path = scenario_path(name)
            sc = load_scenario(variant_mapping(name, variant, extra), base_dir=path.parent, source=str(path))
            self.results[key] = (sc, run_scenario(sc, fmu_path=self.fmu_path))
        return self.results[key]
