"""The one small interface every block of the co-simulation master implements.

A block reads named signals and writes named signals. The master calls ``reset`` once
before a run and ``step`` at every sample instant ``t = t0 + k * sample_period`` (an
integer multiple of the communication step); outputs are held between samples
(zero-order hold). Blocks never reach into the master or the plant.

Signal names used across the project:

* plant outputs (measurements): ``x, y, phi, vx, vy, omega``
* plant inputs: ``u1, u2, wind_fx, wind_fy, torque_dist``
* setpoints: ``x_des, y_des``
* controller commands before an actuator block: ``u1_cmd, u2_cmd``; motor thrusts ``F1, F2``
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence


class Block(ABC):
    """Base class of controller, source, actuator and policy blocks.

    Attributes:
        name: the block's name (unique in a run; used in error messages and results)
        inputs: names of the signals read, in the order ``step`` receives them
        outputs: names of the signals written, in the order ``step`` returns them
        sample_period: seconds between calls, or None for every communication step
    """

    name: str = "block"
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    sample_period: float | None = None

    def reset(self, t0: float = 0.0) -> None:  # noqa: B027 - optional hook
        """Return to the initial internal state before a run starting at ``t0``."""

    def run_warnings(self) -> list[str]:
        """What the user must be told about the run just ended that the result's columns alone hide (e.g. an
        MPC that kept falling back after its first solve); one sentence each, none by default. The master
        records them in the result's ``metadata["warnings"]`` and ``quadcosim run`` prints them."""
        return []

    @abstractmethod
    def step(self, t: float, u: Sequence[float]) -> Sequence[float]:
        """Compute the outputs at sample time ``t`` from the input values ``u``."""
