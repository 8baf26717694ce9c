"""The pythonfmu slaves' guard on their per-step callbacks (fmu_plant/core/slave_support.py).

set_real, do_step and get_real guard themselves (their try/except is the guard the metaclass would wrap around
them, one Python call less per FMI call: benchmarks/fmu_step.py); whatever leaves them, KeyboardInterrupt
included, must still become a logged error, a failed instance and the fallback value, and the fast paths of the
per-step exchange must do exactly what the general per-variable path does. The slave class runs in a subprocess
with the source tree's core as its ``quadcosim_plantcore`` (as inside the FMU), so that no FMU loaded by another
test in this process finds these modules cached under the FMU's own names.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

PRELUDE = textwrap.dedent(f"""
    import importlib, json, math, sys
    sys.path.insert(0, {str(ROOT)!r})
    import fmu_plant.core as core
    sys.modules["quadcosim_plantcore"] = core
    for sub in ("params", "slave_support", "integrators", "_generated"):
        sys.modules["quadcosim_plantcore." + sub] = importlib.import_module("fmu_plant.core." + sub)
    # (inside the FMU the core carries fmikit/errors.py as its own errors.py: fmu_plant/python_build.py)
    sys.modules["quadcosim_plantcore.errors"] = importlib.import_module("fmikit.errors")
    sys.path.insert(0, {str(ROOT / "fmu_plant" / "fmu")!r})
    import quadcosim_planar_quadrotor as M

    def fresh():
        s = M.PlanarQuadrotor(instance_name="t", resources=None, visible=False, logger=None)
        s.setup_experiment(0.0, None, None)
        s.enter_initialization_mode()
        s.exit_initialization_mode()
        s.logged = []
        s.log = lambda msg, status=None, *a, **k: s.logged.append(msg)
        s._echo_errors = False
        return s

    s0 = fresh()
    VR = {{v.name: vr for vr, v in s0.vars.items()}}
    VIN = [VR[n] for n in M.INPUTS]
    VOUT = [VR[n] for n in M.STATES]
    out = {{}}
""")


def _run(body: str) -> dict:
    p = subprocess.run([sys.executable, "-c", PRELUDE + textwrap.dedent(body) + "\nprint(json.dumps(out))"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_every_callback_of_the_plant_slave_is_guarded():
    out = _run("""
        from fmu_plant.core.slave_support import _CALLBACKS
        out["unguarded"] = [n for n in _CALLBACKS if getattr(M.PlanarQuadrotor, n, None) is not None
                            and not getattr(getattr(M.PlanarQuadrotor, n), "_quadcosim_guarded", False)]
    """)
    assert out["unguarded"] == []


@pytest.mark.parametrize("case", ["set_real", "do_step", "get_real"])
def test_an_exception_leaving_a_self_guarded_callback_fails_the_instance_not_the_host(case):
    """KeyboardInterrupt (what a Ctrl-C raises at any instruction) out of the body of each per-step callback:
    the fallback is returned, the error is logged naming the callback, and the next step fails."""
    out = _run(f"""
        s = fresh()
        case = {case!r}
        def boom(*a, **k):
            raise KeyboardInterrupt("ctrl-c")
        if case == "set_real":
            class Bad(float):
                def __radd__(self, other):  # sum() of the values raises
                    raise KeyboardInterrupt("ctrl-c")
            out["ret"] = s.set_real(VIN, [1.0, 0.0, 0.0, 0.0, Bad(0.0)])
        elif case == "do_step":
            M.integrate = boom
            out["ret"] = s.do_step(0.0, 1e-3)
        else:
            s._get_outputs = boom
            out["ret"] = [repr(v) for v in s.get_real(VOUT)]
        out["failed"] = s._failed
        out["logged"] = s.logged
        M.integrate = core.integrate
        out["next_step"] = s.do_step(0.0, 1e-3)
    """)
    expected = {"set_real": None, "do_step": False, "get_real": ["nan"] * 6}[case]
    assert out["ret"] == expected
    assert out["failed"] is True
    assert any(m.startswith(f"{case} failed: KeyboardInterrupt: ctrl-c") for m in out["logged"]), out["logged"]
    assert out["next_step"] is False  # the instance stays failed until fmi2Reset or fmi2SetFMUstate


def test_the_per_step_exchange_equals_the_per_variable_path():
    """All inputs at once in order (the fast path) and any other call (one by one) set the same values; a
    non-finite value among them is refused by name while the finite ones are set, as one by one; all outputs
    in order and any subset or order give the attributes' values."""
    out = _run("""
        u = [1.7, -2e-5, 0.01, -0.02, 3e-6]
        a, b = fresh(), fresh()
        a.set_real(VIN, u)  # fast path
        for vr, v in zip(VIN, u):
            b.set_real([vr], [v])  # one by one
        out["same_inputs"] = [getattr(a, n) for n in M.INPUTS] == [getattr(b, n) for n in M.INPUTS] == u
        a.do_step(0.0, 1e-3); b.do_step(0.0, 1e-3)
        out["outputs"] = a.get_real(VOUT)
        out["outputs_one_by_one"] = [b.get_real([vr])[0] for vr in VOUT]
        out["reversed"] = a.get_real(VOUT[::-1])
        out["attrs"] = [getattr(a, n) for n in M.STATES]
        c = fresh()
        c.set_real(VIN, [1.5, 0.0, float("nan"), 0.5, 0.0])
        out["nan_case"] = [c._failed, [getattr(c, n) for n in ("u1", "wind_fy")], c.logged]
        d = fresh()
        d.set_real(VIN, [1e308, 1e308, 0.0, 0.0, 0.0])  # finite values whose sum overflows: still set
        out["overflow_case"] = [d._failed, d.u1, d.u2]
        e = fresh()
        e.set_real([VR["x"]], [1.0])  # an output: refused by the general path
        out["output_set"] = [e._failed, e.x, e.logged]
    """)
    assert out["same_inputs"] is True
    assert out["outputs"] == out["outputs_one_by_one"] == out["attrs"]
    assert out["reversed"] == out["attrs"][::-1]
    failed, (u1, fy), logged = out["nan_case"]
    assert failed and u1 == 1.5 and fy == 0.5 and any("input wind_fx = nan is not finite" in m for m in logged)
    assert out["overflow_case"] == [False, 1e308, 1e308]
    failed, x, logged = out["output_set"]
    assert failed and x == 0.0 and any("output x cannot be set" in m for m in logged)


def test_the_slaves_interface_comes_from_the_symbolic_model(plant_fmu):
    """The pythonfmu plant's inputs, outputs, their descriptions and every unit of its modelDescription are
    fmu_plant/symbolic.py's (through the generated code): nothing of them is typed twice."""
    import xml.etree.ElementTree as ET
    import zipfile

    from fmu_plant import symbolic

    out = _run("""
        out["inputs"], out["states"] = list(M.INPUTS), list(M.STATES)
        out["descriptions"] = dict(zip(M.INPUTS + M.STATES, M.INPUT_DESCRIPTIONS + M.STATE_DESCRIPTIONS))
    """)
    assert out["inputs"] == list(symbolic.INPUT_NAMES) and out["states"] == list(symbolic.STATE_NAMES)
    assert out["descriptions"] == symbolic.SIGNAL_DESCRIPTIONS
    md = ET.fromstring(zipfile.ZipFile(plant_fmu).read("modelDescription.xml"))
    svs = {sv.get("name"): sv for sv in md.iter("ScalarVariable")}
    assert [n for n, sv in svs.items() if sv.get("causality") == "input"] == list(symbolic.INPUT_NAMES)
    for name, unit in symbolic.UNITS.items():
        assert svs[name].find("Real").get("unit") == unit, name
    for name in symbolic.STATE_NAMES:  # the initial states carry their state's unit
        assert svs[name + "0"].find("Real").get("unit") == symbolic.UNITS[name]
    for name, text in symbolic.SIGNAL_DESCRIPTIONS.items():
        assert svs[name].get("description") == text
