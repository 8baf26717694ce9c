"""The paper's cascaded PD controller as a co-simulation block (wraps :mod:`controllers.pd_law`)."""

from __future__ import annotations

from collections.abc import Sequence

from .base import Block
from .pd_law import PDLaw

PD_INPUTS = ("x_des", "y_des", "x", "y", "phi", "vx", "vy", "omega")
FIRST_SAMPLE_MODES = ("compute", "zero")


class CascadedPD(Block):
    """Cascaded PD: thrust from the y error, tilt from the x error, moment from the tilt error.

    Args:
        law: the :class:`PDLaw` (gains, m, g, sample period, phidot_des mode, x-loop sign)
        name: block name
        outputs: names of the (u1, u2) outputs; ``("u1_cmd", "u2_cmd")`` in front of an
            actuator block
        first_sample: ``"compute"`` (default) evaluates the law at t0; ``"zero"`` outputs
            (0, 0) at t0 and starts the law at the next sample (the paper's code applied
            the control computed after each step during the next one, so its first step
            had zero input)
    """

    inputs = PD_INPUTS

    def __init__(self, law: PDLaw, name: str = "pd", outputs: Sequence[str] = ("u1", "u2"),
                 first_sample: str = "compute"):
        if first_sample not in FIRST_SAMPLE_MODES:
            raise ValueError(f"first_sample: expected one of {', '.join(FIRST_SAMPLE_MODES)}, "
                             f"got {first_sample!r}")
        if len(outputs) != 2:
            raise ValueError(f"outputs: expected 2 names (u1, u2), got {tuple(outputs)!r}")
        self.law = law
        self.name = name
        self.outputs = tuple(outputs)
        self.sample_period = law.sample_period
        self.first_sample = first_sample
        self._skip = False
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        self.law.reset()
        self._skip = self.first_sample == "zero"

    def step(self, t, u):
        if self._skip:
            self._skip = False
            return (0.0, 0.0)
        return self.law(*u)
