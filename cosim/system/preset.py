"""The quadrotor scenarios as systems: :func:`scenario_system` translates a scenario (the preset's file form,
:mod:`cosim.scenario`) into the general :class:`~cosim.system.model.System`.

The plant is an FMU component ``plant`` (the scenario's plant FMU, its parameters, initial state, integrator
and sub-step as FMU parameters) or, for ``plant.kind: linear``, the stepped block of the hover linearisation;
every block :func:`cosim.blocks.build_blocks` makes is a ``scenario_part`` block component named after it
(:mod:`cosim.system.blocks`), its variables the quadrotor's signal names; the connections are the name
routing of :class:`cosim.master.Master` (each signal from its one writer), the order its data-flow order
with the plant last, the record its default columns. :func:`run_scenario_system` runs it with
:func:`cosim.system.run.run_system` and names the columns as the scenario's run does (``x``, ``u1``, ...):
the same numbers as :func:`cosim.master.run_scenario`, bit for bit (tests/test_system_preset.py).

(:func:`cosim.master.run_scenario` itself still builds ``Master(plant, blocks)``, the engine's plant-and-blocks
form: the compiled stepping loop takes that form only, so far.)
"""

from __future__ import annotations

from pathlib import Path

from fmu_plant.runtime import plant_parameters

from ..master import COLUMN_ORDER, data_flow_order, plant_fmu_path
from ..result import Result
from ..scenario import Scenario, load_scenario
from ..scenario_checks import ratio
from .model import Component, Connection, System

PLANT = "plant"


def scenario_system(scenario, plant_fmu=None) -> System:
    """The :class:`System` of a quadrotor scenario (path, mapping or :class:`Scenario`); ``plant_fmu``
    overrides the plant FMU (default: the scenario's own, built on first use)."""
    from ..blocks import build_blocks
    from ..plants import LinearPlant

    sc: Scenario = load_scenario(scenario)
    h = sc.communication_step
    blocks = build_blocks(sc, plant_fmu=plant_fmu)
    if sc.plant.kind == "linear":
        plant_out, plant_in = LinearPlant.output_names, LinearPlant.input_names
    else:
        from fmu_plant.runtime import PLANT_INPUTS, PLANT_OUTPUTS

        plant_out, plant_in = PLANT_OUTPUTS, PLANT_INPUTS
    ordered, writer = data_flow_order(blocks, plant_out)
    config = {"scenario": sc.to_dict(), "base_dir": str(sc.base_dir),
              "plant_fmu": None if plant_fmu is None else str(plant_fmu)}
    comps = []
    for i, b in enumerate(blocks):
        k = 1 if b.sample_period is None else max(1, round(b.sample_period / h))
        comps.append(Component(b.name, "block", block="scenario_part", config={**config, "index": i},
                               step_multiple=k))
    if sc.plant.kind == "linear":
        comps.append(Component(PLANT, "block", block="scenario_part", config={**config, "index": "plant"}))
    else:
        path = Path(plant_fmu) if plant_fmu is not None else plant_fmu_path(sc.plant.fmu_kind)
        params = plant_parameters(sc.plant_params(), sc.initial_state.as_tuple(), sc.plant.integrator,
                                  sc.plant.max_substep)
        comps.append(Component(PLANT, "fmu", fmu=path.resolve(), fmi=sc.plant.fmi, parameters=params))
    conns = [Connection(writer[s], s, b.name, s) for b in blocks for s in b.inputs]
    conns += [Connection(writer[s], s, PLANT, s) for s in plant_in if s in writer]

    def signal(s):
        return f"{writer.get(s, PLANT)}.{s}"  # (an input nobody writes: the plant's own, at 0)

    names = list(plant_out)
    for b in ordered:
        names += [s for s in b.outputs if s not in names]
    names += [s for s in plant_in if s not in names]
    record = sc.output.signals
    if record is None:
        record = [n for n in COLUMN_ORDER if n in names] + [n for n in names if n not in COLUMN_ORDER]
    return System(sc.name, tuple(comps), tuple(conns), h, sc.n_steps * h, 0.0, "gauss-seidel",
                  tuple([b.name for b in ordered] + [PLANT]), tuple(signal(s) for s in record),
                  ratio(sc.output.record_interval, h) if sc.output.record_interval else 1, (),
                  sc.source, sc.description)


def run_scenario_system(scenario, plant_fmu=None) -> Result:
    """Run a quadrotor scenario as its system; the columns named as :func:`cosim.master.run_scenario` names
    them (the signal names, ``x``, ``u1``, ...)."""
    from .run import run_system

    system = scenario_system(scenario, plant_fmu)
    r = run_system(system)
    return Result(r.time, {n.partition(".")[2]: r[n] for n in r.names}, r.metadata)


__all__ = ["PLANT", "run_scenario_system", "scenario_system"]
