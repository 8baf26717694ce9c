"""The engine's blocks around FMUs and other blocks: :class:`FMUBlock` (a co-simulation FMU stepped as a
block) and :class:`OneStepDelay` (Jacobi exchange). Apart from :mod:`cosim.blocks` (which re-exports them)
so that running an SSP package or a system needs neither the scenario schema (pydantic) nor the
controllers' designs (scipy): start-up, docs/decisions.md "Start-up and sweep overhead".
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from controllers.base import Block
from fmikit.runtime import FMUInstance


class FMUBlock(Block):
    """A co-simulation FMU as a block: at each sample it sets its inputs, steps one
    sample period from ``t`` and returns its outputs (controller first, Gauss-Seidel).

    Args:
        fmu: the .fmu file
        name: block (instance) name
        inputs: {FMU input variable: signal name read}
        outputs: {FMU output variable: signal name written}
        parameters: start values
        sample_period: the step the FMU takes at each call
    """

    def __init__(self, fmu, name: str, inputs: Mapping[str, str], outputs: Mapping[str, str],
                 parameters: Mapping[str, object] | None, sample_period: float):
        self.name = name
        self.inputs = tuple(inputs.values())
        self.outputs = tuple(outputs.values())
        self.sample_period = float(sample_period)
        self.parameters = dict(parameters or {})
        self.fmu = FMUInstance(fmu, instance_name=name, inputs=tuple(inputs), outputs=tuple(outputs),
                               parameters=self.parameters)
        self._fresh = True

    def initial_outputs(self) -> list[float]:
        """The outputs before the first step (the FMU's start/initial values)."""
        return self.fmu.outputs()

    def reset(self, t0: float = 0.0) -> None:
        if not self._fresh:
            self.fmu.reset(self.parameters, t0)
        self._fresh = False

    def step(self, t, u):
        return self.fmu.step(u, t, self.sample_period)

    def close(self):
        self.fmu.close()


class OneStepDelay(Block):
    """``block`` with its outputs delayed by one of its samples (Jacobi exchange order).

    At each sample it returns what ``block`` computed at the previous sample (``initial``
    at the first) and then evaluates ``block`` on the current inputs: every block then sees
    only values of the previous step, as in libcosim's fixed-step algorithm.
    """

    def __init__(self, block: Block, initial: Sequence[float]):
        self.block = block
        self.name = block.name
        self.inputs = block.inputs
        self.outputs = block.outputs
        self.sample_period = block.sample_period
        self.initial = tuple(float(v) for v in initial)
        if len(self.initial) != len(self.outputs):
            raise ValueError(f"OneStepDelay({block.name}): {len(self.initial)} initial values for "
                             f"{len(self.outputs)} outputs")
        self._held = self.initial

    def reset(self, t0: float = 0.0) -> None:
        self.block.reset(t0)
        self._held = self.initial

    def step(self, t, u):
        out = self._held
        self._held = tuple(self.block.step(t, u))
        return out
