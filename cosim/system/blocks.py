"""The project's blocks as system components: ``components: {NAME: {block: TYPE, config: {...}}}``.

Every block type has one entry in :data:`BLOCK_TYPES`, built from the registries that already exist, so a
kind is added in one place:

* sources (``constant``, ``step``, ``sine``, ``gust``, ``table``): no inputs, one output ``y``; the config is
  the scenario's source config (:mod:`cosim.schema`) without ``type`` and ``signal``; a table file is read
  from the system file's folder;
* controllers: every kind registered with :func:`cosim.blocks.register_controller` that reads signals
  (``pd``, ``pid``, ``lqr``, ``mpc``, ``policy``; not ``open_loop``, whose inputs are sources here): the
  config is the scenario's ``controller`` section without ``type`` and ``sample_period`` (the component's
  ``step`` is its sample period) plus ``plant`` (the plant parameters m, g, L, J the controller assumes;
  default the paper's). Its variables are the block's own signal names (inputs such as the state and
  setpoint it reads, outputs ``u1``, ``u2``);
* ``actuator``: the motor limits (:class:`controllers.actuator.MotorLimits`), config ``f_max``, ``f_min``
  [0], ``L`` [the paper's]; inputs ``u1_cmd``, ``u2_cmd``, outputs ``u1``, ``u2``, ``F1``, ``F2``.

:func:`block_interface` validates a config (every problem at once, key paths below
``components.NAME.config``) and gives the block's inputs and outputs; :func:`build_block` makes the block
for a run. Blocks have direct feedthrough (their outputs at t depend on their inputs at t) unless they have
no inputs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from controllers.actuator import MotorLimits
from controllers.base import Block
from controllers.sources import Constant, Gust, Sine, Step, Table, table_file
from fmikit.errors import ScenarioError
from fmikit.keypath import fmt
from fmikit.validation import _tagged_member, message
from fmu_plant.paper import PAPER_VALUES

from ..schema import COMMAND_SIGNALS, MotorLimitsConfig, Pos, SourceConfig, StrictModel

#: the output variable of a source block
SOURCE_OUTPUT = "y"


@dataclass(frozen=True)
class BlockContext:
    """What building a block needs besides its config: its component name, its step (s), the folder
    relative files are read from, the run's length and a cache shared by the blocks of one run."""

    name: str
    step: float
    base_dir: Path
    duration: float
    cache: dict | None = None


@dataclass(frozen=True)
class BlockType:
    """One block type: ``build(config, ctx)`` validates and makes the block (a :class:`ScenarioError`
    listing every problem, key paths relative to the config)."""

    name: str
    summary: str
    build: Callable[[Mapping, BlockContext], Block]


def _problems(e: ValidationError, raw, root, drop=("type",)) -> list[str]:
    out = []
    for err in e.errors():
        text = message(err, raw, root)
        if any(text.startswith(f"{k}:") for k in drop):
            continue
        out.append(text)
    return out


# ----------------------------------------------------------------- sources
def _source_builder(kind: str):
    model = _tagged_member(SourceConfig.__origin__ if hasattr(SourceConfig, "__origin__") else SourceConfig, kind)

    def build(config: Mapping, ctx: BlockContext) -> Block:
        raw = {"type": kind, **dict(config)}
        if "signal" in config:
            raise ScenarioError([f"signal: not allowed here (a source block writes its output {SOURCE_OUTPUT!r})"])
        try:
            cfg = model.model_validate(raw)
        except ValidationError as e:
            raise ScenarioError(_problems(e, raw, model)) from None
        out = SOURCE_OUTPUT
        if kind == "constant":
            return Constant(out, cfg.value, name=ctx.name)
        if kind == "step":
            return Step(out, cfg.time, cfg.value, cfg.before, name=ctx.name)
        if kind == "sine":
            return Sine(out, cfg.amplitude, cfg.frequency, cfg.offset, cfg.phase, cfg.start, name=ctx.name)
        if kind == "gust":
            if not cfg.end > cfg.start:
                raise ScenarioError([f"end: {cfg.end!r} s must be after start {cfg.start!r} s"])
            return Gust(out, cfg.start, cfg.end, cfg.value, cfg.shape, name=ctx.name)
        if cfg.column is None:
            raise ScenarioError(["column: required key missing (the CSV column to read)"])
        return Table.from_csv(table_file(ctx.base_dir, cfg.file, "table"), cfg.column, output=out,
                              time_column=cfg.time_column, interpolation=cfg.interpolation, key="table")

    return build


# ------------------------------------------------------------- controllers
class _PlantAssumed(StrictModel):
    m: Pos = PAPER_VALUES["m"]
    g: Pos = PAPER_VALUES["g"]
    L: Pos = PAPER_VALUES["L"]
    J: Pos = PAPER_VALUES["J"]


def _controller_builder(kind: str):
    def build(config: Mapping, ctx: BlockContext) -> Block:
        from ..blocks import KINDS, controller_factory
        from ..scenario import load_scenario

        config = dict(config)
        problems = []
        for key in ("type", "sample_period", "motor_limits"):
            if key in config:
                why = {"type": "the component's block names it", "sample_period": "the component's step is its "
                       "sample period", "motor_limits": "use an actuator block component"}[key]
                problems.append(f"{key}: not allowed here ({why})")
                config.pop(key)
        plant = config.pop("plant", {})
        try:
            params = _PlantAssumed.model_validate(plant)
        except ValidationError as e:
            problems += [f"plant.{p}" for p in _problems(e, plant, _PlantAssumed, ())]
            params = _PlantAssumed()
        controller = {"type": kind, **config}
        if "sample_period" in KINDS[kind].config.model_fields:
            controller["sample_period"] = ctx.step
        raw = {"name": "block", "duration": ctx.step, "communication_step": ctx.step, "controller": controller,
               "plant": {"params": params.model_dump()}}
        try:
            sc = load_scenario(raw, base_dir=ctx.base_dir)
        except ScenarioError as e:
            problems += [p.removeprefix("controller.") for p in e.problems]
        if problems:
            raise ScenarioError(problems)
        blocks = controller_factory(kind)(sc, COMMAND_SIGNALS, None)  # (the generated model's commands)
        if len(blocks) != 1:
            raise ScenarioError([f"(top level): controller kind {kind!r} makes {len(blocks)} blocks, a component "
                                 "is one"])
        block = blocks[0]
        block.name = ctx.name
        return block

    return build


# ----------------------------------------------------------------- actuator
class _ActuatorConfig(MotorLimitsConfig):
    L: Pos = PAPER_VALUES["L"]


def _actuator(config: Mapping, ctx: BlockContext) -> Block:
    raw = dict(config)
    try:
        cfg = _ActuatorConfig.model_validate(raw)
    except ValidationError as e:
        raise ScenarioError(_problems(e, raw, _ActuatorConfig, ())) from None
    if not cfg.f_min < cfg.f_max:
        raise ScenarioError([f"f_min: {cfg.f_min!r} must be below f_max {cfg.f_max!r}"])
    return MotorLimits(cfg.L, cfg.f_max, cfg.f_min, name=ctx.name)


# ------------------------------------------------------- the quadrotor preset
def scenario_part_key(config: Mapping, cache: dict | None = None) -> str:
    """The key of a ``scenario_part`` config's (scenario, blocks) in a run's block cache (the same for every
    part of one scenario; :mod:`cosim.system.preset` puts the blocks it built under it). With the run's
    ``cache``, computed once per run for the parts sharing one scenario mapping."""
    import json

    short = ("scenario_part", id(config["scenario"]), config.get("base_dir"), config.get("plant_fmu"))
    if cache is not None and short in cache:  # (the mapping is alive while the run's cache is)
        return cache[short][1]
    key = json.dumps(["scenario_part", config["scenario"], config.get("base_dir"), config.get("plant_fmu")],
                     sort_keys=True)
    if cache is not None:
        cache[short] = (config["scenario"], key)
    return key


def _scenario_part(config: Mapping, ctx: BlockContext):
    """One block of a quadrotor scenario (:mod:`cosim.system.preset`): config ``scenario`` (its keys),
    ``base_dir``, ``plant_fmu`` and ``index`` (the block's place in :func:`cosim.blocks.build_blocks`, or
    ``"plant"``: the linear plant, a stepped component). The scenario's blocks are built once per run."""
    from ..blocks import build_blocks
    from ..scenario import load_scenario

    cache = ctx.cache if ctx.cache is not None else {}
    key = scenario_part_key(config, cache)
    if key not in cache:
        sc = load_scenario(config["scenario"], base_dir=config.get("base_dir"))
        cache[key] = (sc, build_blocks(sc, plant_fmu=config.get("plant_fmu")))
    sc, blocks = cache[key]
    if config["index"] == "plant":
        from ..plants import LinearPlant

        method = "exact" if sc.plant.linear_method == "exact" else sc.plant.integrator
        return LinearPlant(sc.plant_params(), sc.initial_state.as_tuple(), method=method,
                           max_substep=sc.plant.max_substep)
    return blocks[config["index"]]


def _registry() -> dict[str, BlockType]:
    from ..blocks import KINDS  # (imports every controller: not at import time)

    types = {k: BlockType(k, f"source: {k}, output {SOURCE_OUTPUT!r}", _source_builder(k))
             for k in ("constant", "step", "sine", "gust", "table")}
    for kind in sorted(KINDS):
        if KINDS[kind].reads_setpoint and KINDS[kind].factory is not None:  # (open_loop's inputs are sources here)
            types[kind] = BlockType(kind, f"controller: {kind}", _controller_builder(kind))
    types["actuator"] = BlockType("actuator", "motor limits: u1_cmd, u2_cmd -> u1, u2, F1, F2", _actuator)
    types["scenario_part"] = BlockType("scenario_part", "a block of a quadrotor scenario (cosim.system.preset)",
                                       _scenario_part)
    return types


_TYPES: list = [None, None]  # (the controller registry's entries, the block types built from them)


def block_types() -> dict[str, BlockType]:
    """Every block type a system may use, by name (from the controller registry as it is now: built again
    whenever a kind was registered or changed since the last call)."""
    from ..blocks import KINDS

    kinds = tuple(KINDS.items())
    if _TYPES[0] != kinds:
        _TYPES[:] = [kinds, _registry()]
    return _TYPES[1]


def build_block(block: str, config: Mapping, ctx: BlockContext) -> Block:
    """The block of type ``block`` (a :class:`ScenarioError` with problems relative to ``config``)."""
    types = block_types()
    if block not in types:
        raise ScenarioError([f"(block): unknown block type {block!r} (known: {', '.join(types)})"])
    return types[block].build(config, ctx)


def block_interface(block: str, config: Mapping, ctx: BlockContext, key: str):
    """(inputs, outputs, problems) of a block component, its problems prefixed with ``key``
    (``components.NAME.config``)."""
    try:
        b = build_block(block, config, ctx)
    except ScenarioError as e:
        out = []
        for p in e.problems:
            if p.startswith("(block): "):
                out.append(f"{key.rsplit('.', 1)[0]}.block: {p.removeprefix('(block): ')}")
            elif p.startswith("(top level): "):
                out.append(f"{key}: {p.removeprefix('(top level): ')}")
            else:
                out.append(f"{key}.{p}")
        return (), (), out
    return tuple(b.inputs), tuple(b.outputs), []


__all__ = ["SOURCE_OUTPUT", "BlockContext", "BlockType", "block_interface", "block_types", "build_block", "fmt",
           "scenario_part_key"]
