"""Scenario -> blocks: sources, setpoints, disturbances, the controller and the actuator.

The controller-type -> factory table is open: another package registers its own type with
:func:`register_controller`. A factory takes ``(scenario, outputs, plant_fmu)`` where ``outputs``
are the names its (u1, u2) commands must be written to (``("u1", "u2")``, or
``("u1_cmd", "u2_cmd")`` when motor limits follow) and ``plant_fmu`` the plant FMU of the run (None:
the scenario's own, built on first use; the LQR and MPC linearise it with
``controller.model.linearization: fmu``), and returns a list of blocks.
"""

from __future__ import annotations

from collections.abc import Callable

from controllers.actuator import MotorLimits
from controllers.base import Block
from controllers.lqr import LQR, LQRError
from controllers.mpc import MPC, MPCError
from controllers.pd import CascadedPD
from controllers.pd_law import PDLaw
from controllers.pid import CascadedPID, PIDError
from controllers.policy import PolicyBlock, PolicyFormatError
from controllers.sources import (
    Constant,
    Gust,
    SetpointSteps,
    Sine,
    Source,
    Step,
    Sum,
    Table,
    Waypoints,
    table_file,
)
from controllers.trajectory import Trajectory
from fmikit.errors import ScenarioError
from fmu_plant.core.params import PlantParams

from .controller_kinds import KINDS, register_kind
from .controller_model import controller_model
from .engine_blocks import FMUBlock, OneStepDelay  # noqa: F401 (re-exported: the engine's blocks, without pydantic)
from .scenario import Scenario, rebuild_scenario_model
from .schema import ACTUATOR_SIGNALS, COMMAND_SIGNALS, SETPOINT_CONTROLLERS

ControllerFactory = Callable[[Scenario, tuple, object], list]


def register_controller(type_name: str, factory: ControllerFactory, config=None, *, reads_setpoint=None,
                        extra_outputs=None) -> None:
    """Register (or replace) the block factory of a controller kind: the one call that adds a kind.

    A new kind also gives its ``config`` model (a :class:`cosim.schema.StrictModel` with
    ``type: Literal[type_name]``); ``reads_setpoint`` [True] adds the setpoint block, ``extra_outputs``
    names the signals it writes besides the commands. The scenario model is rebuilt with the new kind in its
    ``controller`` union, so files may use it at once (:mod:`cosim.controller_kinds`)."""
    new = type_name not in KINDS or (config is not None and KINDS[type_name].config is not config)
    register_kind(type_name, config, reads_setpoint=reads_setpoint, extra_outputs=extra_outputs, factory=factory)
    if new:
        rebuild_scenario_model()


def controller_factory(type_name: str) -> ControllerFactory:
    kind = KINDS.get(type_name)
    if kind is None or kind.factory is None:
        raise ScenarioError([f"controller.type: no block factory registered for {type_name!r} "
                             f"(registered: {', '.join(sorted(k for k, v in KINDS.items() if v.factory))})"])
    return kind.factory


def make_source(cfg, output: str, scenario: Scenario, key: str) -> Source:
    """One source block from its validated config."""
    t = cfg.type
    if t == "constant":
        return Constant(output, cfg.value)
    if t == "hover":
        return Constant(output, scenario.plant_params().hover_thrust + cfg.offset, name=f"hover_{output}")
    if t == "step":
        return Step(output, cfg.time, cfg.value, cfg.before)
    if t == "sine":
        return Sine(output, cfg.amplitude, cfg.frequency, cfg.offset, cfg.phase, cfg.start)
    if t == "gust":
        return Gust(output, cfg.start, cfg.end, cfg.value, cfg.shape)
    if t == "table":
        try:
            return Table.from_csv(table_file(scenario.base_dir, cfg.file, key), cfg.column or output, output=output,
                                  time_column=cfg.time_column, interpolation=cfg.interpolation, key=key)
        except ScenarioError as e:
            raise ScenarioError(e.problems, scenario.source) from None
    raise ScenarioError([f"{key}.type: unknown source type {t!r}"], scenario.source)


def _pd_factory(scenario: Scenario, outputs: tuple, plant_fmu=None) -> list[Block]:
    c = scenario.controller
    p = scenario.plant_params()
    law = PDLaw(**c.gains.law_kwargs(), m=c.model.m if c.model.m is not None else p.m,
                g=c.model.g if c.model.g is not None else p.g, sample_period=scenario.sample_period,
                phidot_des=c.phidot_des, x_loop_sign=c.x_loop_sign)
    return [CascadedPD(law, outputs=outputs, first_sample=c.first_sample)]


def _open_loop_factory(scenario: Scenario, outputs: tuple, plant_fmu=None) -> list[Block]:
    blocks = []
    for sig, out in zip(COMMAND_SIGNALS, outputs):
        cfg = scenario.controller.inputs.get(sig)
        if cfg is None:
            blocks.append(Constant(out, 0.0))
        else:
            blocks.append(make_source(cfg, out, scenario, f"controller.inputs.{sig}"))
    return blocks


def _policy_factory(scenario: Scenario, outputs: tuple, plant_fmu=None) -> list[Block]:
    """``controller: {type: policy, policy: FOLDER}``: a policy in the pickle-free format
    (:mod:`controllers.policy`; a stable-baselines3 zip is refused, never opened)."""
    c = scenario.controller
    if c.options:
        raise ScenarioError([f"controller.options: the policy block takes no options, got "
                             f"{', '.join(sorted(c.options))}"], scenario.source)
    try:
        block = PolicyBlock(scenario.resolve(c.policy), outputs=outputs, feed_forward=_feed_forward(scenario))
    except PolicyFormatError as e:
        raise ScenarioError([f"controller.policy: {e}"], scenario.source) from None
    if c.sample_period is not None and abs(c.sample_period - block.sample_period) > 1e-12:
        raise ScenarioError([f"controller.sample_period: {c.sample_period!r} s differs from the policy's "
                             f"sample period {block.sample_period!r} s"], scenario.source)
    return [block]


def _model_params(scenario: Scenario) -> PlantParams:
    """The plant as the controller assumes it: controller.model's m, g, J, else the plant's."""
    p, mod = scenario.plant_params(), scenario.controller.model
    return PlantParams(m=p.m if mod.m is None else mod.m, g=p.g if mod.g is None else mod.g, L=p.L,
                       J=p.J if mod.J is None else mod.J)


def _feed_forward(scenario: Scenario) -> bool:
    sp = scenario.setpoint
    return bool(sp is not None and sp.trajectory is not None and sp.trajectory.feed_forward)


def _pid_factory(scenario: Scenario, outputs: tuple, plant_fmu=None) -> list[Block]:
    c = scenario.controller
    m = _model_params(scenario)
    lim = c.motor_limits
    try:
        law = PDLaw(**c.gains.law_kwargs(), m=m.m, g=m.g, sample_period=scenario.sample_period,
                    phidot_des=c.phidot_des)
        return [CascadedPID(law, c.ki_x, c.ki_y, c.i_max_x, c.i_max_y,
                            None if lim is None else (lim.f_min, lim.f_max, m.L), _feed_forward(scenario),
                            outputs=outputs, integral_radius=c.integral_radius)]
    except (PIDError, ValueError) as e:
        raise ScenarioError([f"controller: {e}"], scenario.source) from None


def _lqr_factory(scenario: Scenario, outputs: tuple, plant_fmu=None) -> list[Block]:
    c = scenario.controller
    n = 8 if c.integral else 6
    if c.Q is not None and len(c.Q) != n:
        raise ScenarioError([f"controller.Q: expected {n} weights (x, y, phi, vx, vy, omega"
                             f"{', I_x, I_y' if c.integral else ''}), got {len(c.Q)}"], scenario.source)
    A, B, info = controller_model(scenario, plant_fmu)
    try:
        return [LQR(_model_params(scenario), scenario.sample_period, c.Q, c.R, c.integral, _feed_forward(scenario),
                    outputs=outputs, A=A, B=B, integral_radius=c.integral_radius, model_info=info)]
    except (LQRError, ValueError, ArithmeticError) as e:
        raise ScenarioError([f"controller: LQR design failed: {e}"], scenario.source) from None


def _mpc_factory(scenario: Scenario, outputs: tuple, plant_fmu=None) -> list[Block]:
    c = scenario.controller
    A, B, info = controller_model(scenario, plant_fmu)
    lim = c.motor_limits
    try:
        return [MPC(_model_params(scenario), scenario.sample_period, c.horizon, c.Q, c.R, c.terminal,
                    None if lim is None else (lim.f_min, lim.f_max), dict(c.soft_limits), tuple(c.slack_weight),
                    _feed_forward(scenario), c.eps, c.max_iter, outputs=outputs, A=A, B=B, model_info=info,
                    offset_free=c.offset_free)]
    except (MPCError, ValueError, ArithmeticError) as e:
        raise ScenarioError([f"controller: MPC setup failed: {e}"], scenario.source) from None


register_controller("pd", _pd_factory)
register_controller("open_loop", _open_loop_factory)
register_controller("policy", _policy_factory)
register_controller("pid", _pid_factory)
register_controller("lqr", _lqr_factory)
register_controller("mpc", _mpc_factory)


def build_blocks(scenario: Scenario, plant_fmu=None) -> list[Block]:
    """Every block of a scenario, in evaluation order (sources, controller, actuator); ``plant_fmu``: the
    run's plant FMU if not the scenario's own (what an LQR or MPC with ``linearization: fmu`` linearises)."""
    blocks: list[Block] = []
    schedule, initial = scenario.setpoint_schedule()
    if scenario.setpoint is not None and scenario.setpoint.waypoints is not None:
        w = scenario.setpoint.waypoints
        blocks.append(Waypoints([(p.x, p.y) for p in w.points], w.tolerance, w.hold))
    elif scenario.setpoint is not None and scenario.setpoint.trajectory is not None:
        tr = scenario.setpoint.trajectory
        blocks.append(Trajectory(tr.type, tr.period, tr.size, (tr.center.x, tr.center.y), tr.start,
                                 tr.feed_forward))
    elif scenario.setpoint is not None or scenario.controller.type in SETPOINT_CONTROLLERS:
        blocks.append(SetpointSteps(schedule, initial))
    by_signal: dict[str, list[Source]] = {}
    for i, d in enumerate(scenario.disturbances):
        by_signal.setdefault(d.signal, []).append(make_source(d, d.signal, scenario, f"disturbances[{i}]"))
    for sig, parts in by_signal.items():
        blocks.append(parts[0] if len(parts) == 1 else Sum(sig, parts, name=f"disturbance_{sig}"))
    limits = getattr(scenario.controller, "motor_limits", None)
    outputs = ACTUATOR_SIGNALS[:2] if limits is not None else COMMAND_SIGNALS
    blocks += controller_factory(scenario.controller.type)(scenario, outputs, plant_fmu)
    if limits is not None:
        blocks.append(MotorLimits(scenario.plant_params().L, limits.f_max, limits.f_min, inputs=outputs))
    return blocks
