"""The pydantic models of :class:`rl.fmu_env.FMUEnv`'s configuration (:mod:`rl.fmu_env_config` uses them,
imported on first use): unknown keys refused, numbers strict, every problem located by
:mod:`fmikit.validation`."""

from __future__ import annotations

import math
import numbers
from typing import Annotated, Any

from pydantic import AfterValidator, Field, field_validator, model_validator

from fmikit.validation import Flag, Num, StrictModel, invalid


def _not_nan(v: float) -> float:
    if math.isnan(v):
        raise invalid("must be a number, got nan")
    return v


#: a finite number; a bound (infinite allowed, NaN not); a variable name
Bound = Annotated[float, Field(strict=True), AfterValidator(_not_nan)]
VarName = Annotated[str, Field(strict=True, min_length=1)]


class _Variable(StrictModel):
    """A named variable with an interval: low below high."""

    name: VarName
    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self):
        if not self.low < self.high:
            raise invalid(f"low ({self.low!r}) must be below high ({self.high!r})")
        return self


class ActionSpec(_Variable):
    """An FMU input set from one action component: finite bounds."""

    low: Num
    high: Num
    normalized: Flag = False


class ObservationSpec(_Variable):
    """An FMU variable observed: bounds that may be infinite (not NaN)."""

    low: Bound = -math.inf
    high: Bound = math.inf


def _two_numbers(v):
    if len(v) != 2:
        raise invalid(f"expected two numbers, got {v!r}")
    return v


class Distribution(StrictModel):
    """A start value drawn per episode: exactly one of ``uniform: [low, high]``, ``normal: [mean, std]``,
    ``choice: [values]``."""

    uniform: Annotated[list[Num], AfterValidator(_two_numbers)] | None = None
    normal: Annotated[list[Num], AfterValidator(_two_numbers)] | None = None
    choice: Annotated[list[Any], Field(min_length=1)] | None = None

    @field_validator("choice")
    @classmethod
    def _finite_choices(cls, v):
        for i, a in enumerate(v or ()):
            if isinstance(a, numbers.Real) and not isinstance(a, bool) and not math.isfinite(float(a)):
                raise invalid(f"[{i}] must be a finite number, got {a!r}")
        return v

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in type(self).model_fields if getattr(self, k) is not None]
        if len(given) != 1:
            raise invalid(f"give exactly one of {', '.join(type(self).model_fields)}")
        if self.uniform is not None and not self.uniform[0] <= self.uniform[1]:
            raise invalid(f"uniform: low {self.uniform[0]!r} is above high {self.uniform[1]!r}")
        if self.normal is not None and self.normal[1] < 0:
            raise invalid(f"normal: standard deviation {self.normal[1]!r} is negative")
        return self


class Fixed(StrictModel):
    """A start value fixed for every episode: a finite number, a string or a boolean."""

    value: Any

    @field_validator("value")
    @classmethod
    def _plain(cls, v):
        if isinstance(v, (bool, str)):
            return v
        if isinstance(v, numbers.Real) and math.isfinite(float(v)):
            return float(v)
        raise invalid(f"must be a finite number, got {v!r}")


class ObservationTerm(StrictModel):
    target: Num = 0.0
    weight: Num


class RewardSpec(StrictModel):
    constant: Num = 0.0
    observations: dict[str, ObservationTerm] | None = None
    actions: dict[str, Num] | None = None


def _interval(v):
    lo, hi = v
    if not lo < hi:
        raise invalid(f"low {lo!r} must be below high {hi!r}")
    return v


class TerminationSpec(StrictModel):
    bounds: dict[str, Annotated[tuple[Bound, Bound], AfterValidator(_interval)]] | None = None
    penalty: Num = 0.0

