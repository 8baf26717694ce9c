"""The scenario schema: pydantic models of every section of a scenario file.

Structural rules only (unknown keys forbidden, numbers strict and finite, ranges); the
top-level :class:`~cosim.scenario.Scenario`, the loader and the cross-key checks are in
:mod:`cosim.scenario` and :mod:`cosim.scenario_checks`. Defaults come from the paper's
constants: plant parameters from :data:`fmu_plant.paper.PAPER_VALUES`, PD gains from
:data:`controllers.pd_law.PAPER_GAINS` (mapped to the schema's keys by :data:`GAIN_KEYS`).
"""

from __future__ import annotations

import typing
from typing import Annotated, Any, Literal

from pydantic import Field, create_model, field_validator

from controllers.actuator import MotorLimits
from controllers.pd_law import PAPER_GAINS
from controllers.sources import SetpointSteps
from fmikit.validation import (  # the shared types of every file format
    Flag,
    NonNeg,
    Num,
    Pos,
    StrictModel,
    Text,
)
from fmu_plant.dynamics import INPUT_NAMES, STATE_NAMES
from fmu_plant.paper import PAPER_VALUES

from .controller_kinds import controller_union, register_kind, setpoint_kinds

#: the plant's state (its outputs) and inputs as the generated code names them (fmu_plant/symbolic.py, the one
#: source: a plant input added there appears here, as a disturbance a scenario can drive)
STATE_SIGNALS = STATE_NAMES
PLANT_INPUT_SIGNALS = INPUT_NAMES
#: the commands a controller writes: the model's first two inputs (thrust u1, moment u2); the others are disturbances
COMMAND_SIGNALS = PLANT_INPUT_SIGNALS[:2]
DISTURBANCE_SIGNALS = PLANT_INPUT_SIGNALS[2:]
#: what the setpoint blocks write (controllers.sources.SetpointSteps)
SETPOINT_SIGNALS = SetpointSteps.outputs
#: the commands before the actuator block (``<command>_cmd``) and the motor thrusts it writes besides the commands
ACTUATOR_SIGNALS = (*(f"{c}_cmd" for c in COMMAND_SIGNALS), *(s for s in MotorLimits.outputs if s not in COMMAND_SIGNALS))

#: metric names a scenario may ask for (see :mod:`cosim.metrics`)
METRIC_NAMES = (
    "overshoot", "rise_time_10_90", "rise_time_paper", "settling_time_2pct", "steady_state_error",
    "peak_abs_phi", "control_effort", "recovery_time", "final_state",
)

Name = Annotated[str, Field(strict=True, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$", max_length=120)]


# ------------------------------------------------------------------ plant
class ParamsConfig(StrictModel):
    m: Pos = PAPER_VALUES["m"]
    g: NonNeg = PAPER_VALUES["g"]
    L: Pos = PAPER_VALUES["L"]
    J: Pos = PAPER_VALUES["J"]


class PlantConfig(StrictModel):
    kind: Literal["fmu", "linear"] = "fmu"
    fmu: Literal["python", "native"] = "python"
    #: FMI version of the plant FMU: 3 is the native FMI 3.0 FMU (same trajectories bit for bit)
    fmi: Literal[2, 3] = 2
    params: ParamsConfig = ParamsConfig()
    integrator: Literal["rk4", "euler"] = "rk4"
    max_substep: Pos = 1e-3
    linear_method: Literal["exact", "integrator"] = "exact"

    @property
    def fmu_kind(self) -> str:
        """The plant FMU as :func:`fmu_plant.build.ensure_fmu` names it: python, native or native-fmi3."""
        return self.fmu if self.fmi == 2 else f"{self.fmu}-fmi3"

    @field_validator("fmi")
    @classmethod
    def _fmi3_is_native(cls, v, info):
        if v == 3 and info.data.get("fmu") != "native":
            raise ValueError("FMI 3.0 is offered by the native FMU only: set plant.fmu: native")
        return v


class _State(StrictModel):
    def as_tuple(self):
        return tuple(getattr(self, n) for n in STATE_SIGNALS)


StateConfig = create_model("StateConfig", __base__=_State, __module__=__name__,
                           __doc__="The initial state, by the generated model's state names (default 0).",
                           **{name: (Num, 0.0) for name in STATE_SIGNALS})


# ---------------------------------------------------------------- sources
class _Source(StrictModel):
    #: the signal written; required in ``disturbances``, not allowed in ``controller.inputs``
    signal: Literal[DISTURBANCE_SIGNALS] | None = None  # type: ignore[valid-type]


class ConstantSource(_Source):
    type: Literal["constant"]
    value: Num


class HoverSource(_Source):
    """The hover thrust m g of the plant plus ``offset``."""

    type: Literal["hover"]
    offset: Num = 0.0


class StepSource(_Source):
    type: Literal["step"]
    time: NonNeg
    value: Num
    before: Num = 0.0


class SineSource(_Source):
    type: Literal["sine"]
    amplitude: Num
    frequency: Pos
    offset: Num = 0.0
    phase: Num = 0.0
    start: NonNeg = 0.0


class TableSource(_Source):
    """Values from a CSV file (relative paths from the scenario's folder)."""

    type: Literal["table"]
    file: Text
    column: Text | None = None  # default: the signal's name
    time_column: Text = "time"
    interpolation: Literal["linear", "previous"] = "linear"


class GustSource(_Source):
    type: Literal["gust"]
    start: NonNeg
    end: Pos
    value: Num
    shape: Literal["rect", "one_minus_cosine"] = "rect"


SourceConfig = Annotated[
    ConstantSource | HoverSource | StepSource | SineSource | TableSource | GustSource,
    Field(discriminator="type"),
]


# ------------------------------------------------------------- controller
#: the schema's gain keys -> the PD law's (the paper's Kp1/Kd1 = y, Kp2/Kd2 = x, Kp3/Kd3 = phi);
#: defaults are :data:`controllers.pd_law.PAPER_GAINS`
GAIN_KEYS = {"kp_y": "kp1", "kd_y": "kd1", "kp_x": "kp2", "kd_x": "kd2", "kp_phi": "kp3", "kd_phi": "kd3"}


class _Gains(StrictModel):
    def law_kwargs(self) -> dict:
        """The gains under the PD law's names (``kp1`` ... ``kd3``)."""
        return {law: getattr(self, key) for key, law in GAIN_KEYS.items()}


GainsConfig = create_model(
    "GainsConfig", __base__=_Gains, __module__=__name__,
    __doc__="Gains of the cascaded PD (the paper's Kp1/Kd1 = y, Kp2/Kd2 = x, Kp3/Kd3 = phi).",
    **{key: (Num, PAPER_GAINS[law]) for key, law in GAIN_KEYS.items()},
)


class ControllerModelConfig(StrictModel):
    """The mass and gravity the controller assumes for its hover feed-forward (default: the plant's);
    ``J`` the inertia the model-based controllers (LQR, MPC) design with (default: the plant's)."""

    m: Pos | None = None
    g: NonNeg | None = None
    J: Pos | None = None


class DesignModelConfig(ControllerModelConfig):
    """The model of the LQR and MPC: ``m``, ``g``, ``J`` as above and where A, B come from,
    ``linearization``: ``analytic`` (the generated Jacobians at hover) or ``fmu`` (the plant FMU
    linearised at hover at the plant's parameters, :mod:`cosim.controller_model`)."""

    linearization: Literal["analytic", "fmu"] = "analytic"


class MotorLimitsConfig(StrictModel):
    f_max: Pos
    f_min: NonNeg = 0.0


class PDController(StrictModel):
    type: Literal["pd"]
    gains: GainsConfig = GainsConfig()
    sample_period: Pos | None = None  # default: the communication step
    phidot_des: Literal["finite_difference", "analytic"] = "finite_difference"
    x_loop_sign: Literal["corrected", "printed"] = "corrected"
    first_sample: Literal["compute", "zero"] = "compute"
    model: ControllerModelConfig = ControllerModelConfig()
    motor_limits: MotorLimitsConfig | None = None


class OpenLoopController(StrictModel):
    type: Literal["open_loop"]
    inputs: dict[Literal[COMMAND_SIGNALS], SourceConfig] = {}  # type: ignore[valid-type]
    motor_limits: MotorLimitsConfig | None = None


class PolicyController(StrictModel):
    """A trained policy in the pickle-free format (a folder with policy.json and weights.npz, see
    :mod:`controllers.policy`), run deterministically; a stable-baselines3 zip is refused."""

    type: Literal["policy"]
    policy: Text
    sample_period: Pos | None = None
    options: dict[str, Any] = {}
    motor_limits: MotorLimitsConfig | None = None


class PIDController(StrictModel):
    """The cascaded PD plus integral action on x and y (:mod:`controllers.pid`); anti-windup by
    clamping against ``motor_limits`` and the bounds ``i_max_x``, ``i_max_y`` (m s)."""

    type: Literal["pid"]
    gains: GainsConfig = GainsConfig()
    ki_x: Num = 0.6
    ki_y: Num = 6.0
    i_max_x: Pos | None = 0.5
    i_max_y: Pos | None = 0.5
    integral_radius: Pos | None = None
    sample_period: Pos | None = None
    phidot_des: Literal["finite_difference", "analytic"] = "finite_difference"
    model: ControllerModelConfig = ControllerModelConfig()
    motor_limits: MotorLimitsConfig | None = None


Weights6 = Annotated[list[NonNeg], Field(min_length=6, max_length=8)]
Weights2 = Annotated[list[Pos], Field(min_length=2, max_length=2)]


class LQRController(StrictModel):
    """Discrete LQR on the hover linearisation (:mod:`controllers.lqr`): diagonal ``Q`` (x, y, phi,
    vx, vy, omega [, I_x, I_y]) and ``R`` (u1, u2); default weights in :data:`controllers.lqr.DEFAULT_Q`."""

    type: Literal["lqr"]
    Q: Weights6 | None = None
    R: Weights2 | None = None
    integral: Flag = False
    integral_radius: Pos | None = None
    sample_period: Pos | None = None
    model: DesignModelConfig = DesignModelConfig()
    motor_limits: MotorLimitsConfig | None = None


class MPCController(StrictModel):
    """Constrained linear MPC solved with OSQP (:mod:`controllers.mpc`): the motor limits are hard
    constraints, ``soft_limits`` ({state: bound}) soft ones."""

    type: Literal["mpc"]
    horizon: Annotated[int, Field(strict=True, ge=1, le=200)] = 20
    Q: Annotated[list[NonNeg], Field(min_length=6, max_length=6)] | None = None
    R: Weights2 | None = None
    terminal: Literal["dare", "q"] = "dare"
    soft_limits: dict[Literal[STATE_SIGNALS], Pos] = {"phi": 0.6}  # type: ignore[valid-type]
    slack_weight: Annotated[list[NonNeg], Field(min_length=2, max_length=2)] = [1e4, 1e3]
    eps: Annotated[float, Field(strict=True, gt=0.0, lt=1.0)] = 1e-4
    max_iter: Annotated[int, Field(strict=True, ge=1, le=100000)] = 4000
    sample_period: Pos | None = 0.02
    model: DesignModelConfig = DesignModelConfig()
    motor_limits: MotorLimitsConfig | None = None
    #: the disturbance observer of controllers.mpc (no steady offset under a constant disturbance)
    offset_free: Flag = True


for _model, _reads in ((PDController, True), (OpenLoopController, False), (PolicyController, True),
                       (PIDController, True), (LQRController, True), (MPCController, True)):
    register_kind(typing.get_args(_model.model_fields["type"].annotation)[0], _model, reads_setpoint=_reads)
register_kind("mpc", extra_outputs="controllers.mpc:MPC_OUTPUTS")  # (read when asked: scipy is not imported here)

#: the scenario's controller: the union of the registered kinds (cosim.controller_kinds; a kind registered
#: later is added to the scenario model by cosim.blocks.register_controller)
ControllerConfig = controller_union()

#: controller types that read the setpoint (x_des, y_des), from the registry
SETPOINT_CONTROLLERS = setpoint_kinds()


# --------------------------------------------------------------- setpoint
class SetpointStepConfig(StrictModel):
    time: NonNeg
    x: Num
    y: Num


class PointConfig(StrictModel):
    x: Num
    y: Num


class WaypointsConfig(StrictModel):
    points: list[PointConfig] = Field(min_length=1)
    tolerance: Pos = 0.05
    hold: NonNeg = 0.0


class TrajectoryConfig(StrictModel):
    """A periodic reference (:mod:`controllers.trajectory`): a circle of radius ``size`` or a figure
    eight (lemniscate of Gerono) of half-width ``size`` around ``center``, one lap per ``period``
    from ``start``; ``feed_forward`` also writes its velocity (vx_des, vy_des) for PID, LQR and MPC."""

    type: Literal["circle", "lemniscate"]
    period: Pos
    size: Pos
    center: PointConfig = PointConfig(x=0.0, y=0.0)
    start: NonNeg = 0.0
    feed_forward: Flag = False


class SetpointConfig(StrictModel):
    x: Num | None = None
    y: Num | None = None
    steps: list[SetpointStepConfig] | None = None
    waypoints: WaypointsConfig | None = None
    trajectory: TrajectoryConfig | None = None
    initial: PointConfig | None = None


# ---------------------------------------------------------- output/metrics
class OutputConfig(StrictModel):
    record_interval: Pos | None = None  # default: the communication step
    signals: list[Text] | None = None  # default: every signal


class ToleranceConfig(StrictModel):
    x: Pos = 0.02
    y: Pos = 0.02
    phi: Pos = 0.02


class MetricsConfig(StrictModel):
    signals: list[Text] | None = None  # step metrics of these signals (default: those with a setpoint)
    wanted: list[Literal[METRIC_NAMES]] | None = None  # type: ignore[valid-type]
    recovery_tolerance: ToleranceConfig = ToleranceConfig()
