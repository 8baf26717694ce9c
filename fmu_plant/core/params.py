"""Plant parameters: one frozen, validated dataclass."""

import math
from dataclasses import asdict, dataclass, fields, replace

from fmikit.errors import PlantParameterError

#: Parameter values of the paper (Table I; g = 9.8 m/s^2, its unit misprinted there).
PAPER_VALUES = {"m": 0.18, "g": 9.8, "L": 0.086, "J": 2.5e-4}
#: The gravity the paper's published tables were computed with (fmu_plant.paper has the rest).
PAPER_MODE_G = 9.81

#: Units of the parameters (FMI unit names).
UNITS = {"m": "kg", "g": "m/s2", "L": "m", "J": "kg.m2"}

DESCRIPTIONS = {
    "m": "Quadrotor mass",
    "g": "Gravitational acceleration",
    "L": "Quadrotor span (distance between the two rotors)",
    "J": "Moment of inertia about the out-of-plane axis",
}


def dataclass_from_mapping(cls, mapping, error=PlantParameterError, what="plant parameter"):
    """``cls(**mapping)`` for a frozen dataclass; unknown keys raise ``error`` naming them."""
    if isinstance(mapping, cls):
        return mapping
    mapping = dict(mapping or {})
    unknown = sorted(set(mapping) - {f.name for f in fields(cls)})
    if unknown:
        raise error(f"unknown {what}(s): {', '.join(unknown)}")
    return cls(**mapping)


def check_value(name, value):
    """Validate one parameter value; return it as float or raise PlantParameterError."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PlantParameterError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise PlantParameterError(f"{name}: must be finite, got {v!r}")
    if name == "g":
        if v < 0.0:
            raise PlantParameterError(f"g: must be >= 0 m/s2, got {v!r}")
    elif v <= 0.0:
        raise PlantParameterError(f"{name}: must be > 0 {UNITS[name]}, got {v!r}")
    return v


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the planar quadrotor.

    Attributes:
        m: mass in kg (> 0)
        g: gravitational acceleration in m/s^2 (>= 0)
        L: span between the two rotors in m (> 0); used by the actuator mapping
           u2 = L/2 (F1 - F2), not by the rigid-body equations
        J: moment of inertia in kg m^2 (> 0)
    """

    m: float = PAPER_VALUES["m"]
    g: float = PAPER_VALUES["g"]
    L: float = PAPER_VALUES["L"]
    J: float = PAPER_VALUES["J"]

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, check_value(f.name, getattr(self, f.name)))

    @classmethod
    def paper_mode(cls):
        """Parameters used to produce the paper's published tables (g = 9.81)."""
        return cls(g=PAPER_MODE_G)

    @classmethod
    def from_mapping(cls, mapping):
        """Build from a mapping (e.g. python-control's ``params`` dict); unknown keys are errors."""
        return dataclass_from_mapping(cls, mapping)

    def as_tuple(self):
        """(m, g, L, J), the order the generated functions take."""
        return (self.m, self.g, self.L, self.J)

    def as_dict(self):
        return asdict(self)

    def replace(self, **changes):
        return replace(self, **changes)

    @property
    def hover_thrust(self):
        """Total thrust u1 = m g that holds the quadrotor at hover."""
        return self.m * self.g
