"""The quadrotor scenarios as systems: :func:`scenario_system` translates a scenario (the preset's file form,
:mod:`cosim.scenario`) into the general :class:`~cosim.system.model.System`, and :func:`run_preset` (what
:func:`cosim.master.run_scenario` runs) runs that system on the one engine, :meth:`cosim.master.Master.of_units`,
through :func:`cosim.system.run.system_units` as :func:`cosim.system.run.run_system` does.

The plant is an FMU component ``plant`` (the scenario's plant FMU, its parameters, initial state, integrator
and sub-step as FMU parameters) or, for ``plant.kind: linear``, the stepped block of the hover linearisation;
every block :func:`cosim.blocks.build_blocks` makes is a ``scenario_part`` block component named after it
(:mod:`cosim.system.blocks`), its variables the quadrotor's signal names; the connections are the name
routing (each signal from its one writer), the order the blocks' data-flow order with the plant last, the
record the default columns (the state, then the commands, then every other signal). Every name comes from the
blocks and the plant (the generated model's inputs and state); nothing here names a quadrotor variable.

The preset's run names its signals and columns by variable (``x``, ``u1``, ...; ``local_names``), its plant
``plant`` in messages, and writes the scenario's metadata (the scenario, the plant FMU and its checksum, the
blocks): the same numbers, columns and metadata as the scenario files have always given (the committed
results regenerate byte for byte; tests/test_system_preset.py compares with the engine's plant-and-blocks form).
"""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS, plant_parameters

from ..engine import COLUMN_ORDER, Master, data_flow_order, fmu_sha256, plant_fmu_path
from ..result import Result, package_versions
from ..scenario import Scenario, load_scenario
from ..scenario_checks import ratio
from ..sigint import deferred_sigint, interrupted_after_the_run
from .blocks import scenario_part_key
from .model import Component, Connection, System

PLANT = "plant"


def _translate(sc: Scenario, plant_fmu=None, resolve=plant_fmu_path, blocks=None):
    """(the System, the blocks it was built from, the plant FMU's path or None for the linear plant, the
    blocks' config); ``resolve(kind)``: the plant FMU of ``plant.fmu`` when ``plant_fmu`` is None; ``blocks``:
    the scenario's blocks if already built (:func:`cosim.blocks.build_blocks`, new ones, for one run)."""
    from ..blocks import build_blocks
    from ..plants import LinearPlant

    h = sc.communication_step
    blocks = build_blocks(sc, plant_fmu=plant_fmu) if blocks is None else blocks
    if sc.plant.kind == "linear":
        plant_out, plant_in = LinearPlant.output_names, LinearPlant.input_names
    else:
        plant_out, plant_in = PLANT_OUTPUTS, PLANT_INPUTS
    ordered, writer = data_flow_order(blocks, plant_out)
    config = {"scenario": sc.to_dict(), "base_dir": str(sc.base_dir),
              "plant_fmu": None if plant_fmu is None else str(plant_fmu)}
    comps = []
    for i, b in enumerate(blocks):
        k = 1 if b.sample_period is None else max(1, round(b.sample_period / h))
        comps.append(Component(b.name, "block", block="scenario_part", config={**config, "index": i},
                               step_multiple=k))
    path = None
    if sc.plant.kind == "linear":
        comps.append(Component(PLANT, "block", block="scenario_part", config={**config, "index": "plant"}))
    else:
        path = Path(plant_fmu) if plant_fmu is not None else resolve(sc.plant.fmu_kind)
        params = plant_parameters(sc.plant_params(), sc.initial_state.as_tuple(), sc.plant.integrator,
                                  sc.plant.max_substep)
        comps.append(Component(PLANT, "fmu", fmu=path, fmi=sc.plant.fmi, parameters=params))
    conns = [Connection(writer[s], s, b.name, s) for b in blocks for s in b.inputs]
    conns += [Connection(writer[s], s, PLANT, s) for s in plant_in if s in writer]

    def signal(s):
        return f"{writer.get(s, PLANT)}.{s}"  # (an input nobody writes: the plant's own, at its start value)

    names = list(plant_out)
    for b in ordered:
        names += [s for s in b.outputs if s not in names]
    names += [s for s in plant_in if s not in names]
    record = sc.output.signals
    if record is None:
        record = [n for n in COLUMN_ORDER if n in names] + [n for n in names if n not in COLUMN_ORDER]
    system = System(sc.name, tuple(comps), tuple(conns), h, sc.n_steps * h, 0.0, "gauss-seidel",
                    tuple([b.name for b in ordered] + [PLANT]), tuple(signal(s) for s in record),
                    ratio(sc.output.record_interval, h) if sc.output.record_interval else 1, (),
                    sc.source, sc.description)
    return system, blocks, path, config


def scenario_system(scenario, plant_fmu=None) -> System:
    """The :class:`System` of a quadrotor scenario (path, mapping or :class:`Scenario`); ``plant_fmu``
    overrides the plant FMU (default: the scenario's own, built on first use)."""
    return _translate(load_scenario(scenario), plant_fmu)[0]


def run_preset(scenario, fmu_path=None, plant_fmu=plant_fmu_path, blocks=None) -> Result:
    """Run a scenario (path, mapping or :class:`Scenario`) as its system and return its Result (columns
    ``x``, ``u1``, ...; the scenario's metadata). ``fmu_path`` overrides the plant FMU (default:
    ``plant_fmu(plant.fmu)``, the up-to-date FMU of that kind); ``blocks``: its blocks if already built (for
    this run). On a failure the :class:`SimulationError` carries the partial result (``.result``)."""
    sc: Scenario = load_scenario(scenario)
    system, blocks, path, config = _translate(sc, fmu_path, plant_fmu, blocks)
    params = sc.plant_params()
    meta = {
        "scenario_name": sc.name,
        "scenario_source": sc.source,
        "scenario": config["scenario"],  # sc.to_dict(), the keys given: load_scenario() of it gives the same scenario
        "scenario_resolved": sc.model_dump(mode="json"),  # with every default filled in
        "hover_thrust": params.hover_thrust,
        "versions": package_versions(),
        "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    models = {b.name: b.model_info for b in blocks if getattr(b, "model_info", None) is not None}
    if models:  # the LQR's / MPC's design model (cosim.controller_model)
        meta["controller_model"] = models
    if path is None:
        method = "exact" if sc.plant.linear_method == "exact" else sc.plant.integrator
        meta["plant"] = {"kind": "linear", "method": method, "about": "hover (phi = 0, u1 = m g)",
                         "source": "fmu_plant.dynamics.jacobians"}
    else:
        # (also: a missing FMU is the run's one-line message; a folder is left to the loader's own message)
        sha = None if path.is_dir() else fmu_sha256(path)
    from .run import system_units

    # Ctrl-C waits until no FMU call is in progress (instantiate, reset, step; see Master.run)
    with deferred_sigint() as intr:
        cache: dict = {}
        cache[scenario_part_key(config, cache)] = (sc, blocks)  # the blocks built above are the run's
        with system_units(system, sc.base_dir, local_names=True, labels={PLANT: "plant"}, cache=cache,
                          metadata=False) as \
                (units, initial, columns, _):
            if path is not None:
                md = units[-1].obj.md
                meta["plant"] = {"kind": "fmu", "fmu": sc.plant.fmu, "fmi": sc.plant.fmi, "path": str(path),
                                 "sha256": sha or fmu_sha256(path), "model_name": md.modelName, "guid": md.guid,
                                 "generation_tool": md.generationTool}
            master = Master.of_units(units, system.step, system.n_steps, t0=system.start_time,
                                     record_every=system.record_every, record=list(columns.values()),
                                     exchange=system.exchange, initial=initial)
            result = master.run(meta)
            warnings = [w for b in blocks for w in getattr(b, "run_warnings", list)()]
            if warnings:  # what the columns alone hide (an MPC that kept falling back): Block.run_warnings
                result.metadata["warnings"] = warnings
        return interrupted_after_the_run(intr, result, float(result.time[-1]))


def run_scenario_system(scenario, plant_fmu=None) -> Result:
    """Run a quadrotor scenario as its system (:func:`run_preset`)."""
    return run_preset(scenario, plant_fmu)


__all__ = ["PLANT", "run_preset", "run_scenario_system", "scenario_system"]
