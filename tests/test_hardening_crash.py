"""The host never crashes (docs/decisions.md, "Hardening: input the project opens"): exit, hostile FMU states, endless steps, leaks, Ctrl-C.

Every crash case runs in a subprocess and asserts its exit code (a segfault is -11, a glibc
abort -6 / 134). The FMUs are the session's fresh builds (conftest).
"""

from __future__ import annotations

import json
import os
import re
import signal
import struct
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from fmikit.errors import SimulationError
from fmikit.runtime import FMUInstance
from fmu_plant.core import slave_support
from fmu_plant.core.integrators import MAX_SUBSTEPS, substeps
from fmu_plant.core.params import PlantParams
from fmu_plant.plant_fmu import PLANT_OUTPUTS, PlantFMU

ROOT = Path(__file__).resolve().parent.parent
P = PlantParams()
HOVER = [P.m * P.g, 0.0, 0.0, 0.0, 0.0]


def _env(**extra):
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONFAULTHANDLER="1", OMP_NUM_THREADS="1", MPLBACKEND="Agg")
    env.update(extra)
    return env


def _run(code, *args, timeout=120, **env):
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], cwd=ROOT,
                          env=_env(**env), capture_output=True, text=True, timeout=timeout)


# ------------------------------------------------------------------ 1. exit
#: Instantiates, steps and frees both plant FMUs and the PD FMU the ways the project does (the
#: run pool, a context manager, an instance left open for the exit hooks), then exits.
CYCLE = """
    import sys
    from cosim.plants import acquire_plant
    from fmikit.runtime import FMUInstance
    from fmu_plant.plant_fmu import PlantFMU

    py, nat, pd = sys.argv[1:4]
    for path in (py, nat):
        plant, release = acquire_plant(path, None, [0, 0, 0.1, 0, 0, 0], "rk4", 1e-3)
        for n in range(20):
            plant.step([1.764, 0, 0, 0, 0], n * 1e-3, 1e-3)
        release(plant, True)
        plant, release = acquire_plant(path, None, [0] * 6, "euler", 1e-3)  # reset, reused
        release(plant, True)
        with PlantFMU(path) as p:
            p.step([1.764, 0, 0, 0, 0], 0.0, 1e-2)
    c = FMUInstance(pd, instance_name="pd", inputs=("x_des",), outputs=("u1", "u2"))
    c.step([1.0], 0.0, 1e-3)
    left = PlantFMU(py, instance_name="left_open")  # freed by the exit hook
    print("cycle ok")
"""


def test_fifty_processes_instantiate_free_and_exit_without_an_abort(plant_fmu, native_fmu, pd_fmu):
    """pythonfmu's binary freed its static PyState twice in exit() (valgrind: an invalid read in
    finalizePythonInterpreter of a block freed by __run_exit_handlers): a heap corruption that
    aborted ~1 in 25 runs. 50 processes, two at a time, all exit 0."""
    with ThreadPoolExecutor(2) as pool:
        procs = list(pool.map(lambda _: _run(CYCLE, plant_fmu, native_fmu, pd_fmu), range(50)))
    codes = [p.returncode for p in procs]
    bad = [(p.returncode, p.stderr[-800:]) for p in procs if p.returncode != 0 or "cycle ok" not in p.stdout]
    assert not bad, bad[:2]
    assert codes == [0] * 50


def test_malloc_check_finds_no_invalid_free_at_exit(plant_fmu, native_fmu, pd_fmu):
    """glibc's checking allocator (MALLOC_CHECK_=3 aborts on any invalid free or corrupted chunk)."""
    debug = Path("/lib/x86_64-linux-gnu/libc_malloc_debug.so.0")
    env = {"MALLOC_CHECK_": "3", "MALLOC_PERTURB_": "165"}
    if debug.exists():  # glibc >= 2.34 honours MALLOC_CHECK_ only with its debug library preloaded
        env["LD_PRELOAD"] = str(debug)
    for _ in range(5):
        p = _run(CYCLE, plant_fmu, native_fmu, pd_fmu, **env)
        assert p.returncode == 0 and "cycle ok" in p.stdout, p.stderr[-1500:]
        assert "free()" not in p.stderr and "corrupted" not in p.stderr


def test_the_exit_release_finds_every_loaded_pythonfmu_binary(plant_fmu, pd_fmu):
    from fmikit.runtime_guard import release_pythonfmu_binaries

    p = _run("""
        import sys
        from fmikit.runtime import FMUInstance
        from fmikit.runtime_guard import release_pythonfmu_binaries
        a = FMUInstance(sys.argv[1], inputs=("u1",), outputs=("y",))
        b = FMUInstance(sys.argv[2], inputs=("x_des",), outputs=("u1",))
        print(release_pythonfmu_binaries())
        print(a.step([0.0], 0.0, 1e-3)[0] < 0)  # still usable afterwards, and again releasable
        print(release_pythonfmu_binaries())
    """, plant_fmu, pd_fmu)
    assert p.returncode == 0, p.stderr[-1500:]
    assert p.stdout.split() == ["2", "True", "2"]
    assert isinstance(release_pythonfmu_binaries(), int)


# ------------------------------------------------------- 2. hostile FMU states
def _fnv1a(data: bytes) -> int:
    h = 2166136261
    for b in data:
        h = ((h ^ b) * 16777619) & 0xFFFFFFFF
    return h


def test_bad_state_bytes_then_terminate_do_not_crash_the_pythonfmu_fmu(plant_fmu):
    """Two bad fmi2DeSerializeFMUstate calls, then fmi2SetFMUstate, fmi2Terminate, fmi2FreeInstance."""
    p = _run("""
        import sys
        from fmpy.fmi1 import FMICallException
        from fmu_plant.plant_fmu import PlantFMU
        f = PlantFMU(sys.argv[1])
        good = f.serialize_state(f.get_state())
        for blob in (b"garbage", bytes(good)[:-3], b"\\xff" * 64, bytes(good)[:20] + b"X" + bytes(good)[21:]):
            st = f.deserialize_state(blob)
            f.slave.setFMUstate(st)
        print("refused:", sum(1 for s, _, m in f.log if s == "ERROR" and "state refused" in m))
        try:
            f.step([1.764, 0, 0, 0, 0], 0.0, 1e-3)
        except Exception as e:
            print("step failed:", type(e).__name__)
        f.set_state(f.deserialize_state(good))  # a good state recovers the instance
        print("recovered:", f.step([0.0, 0, 0, 0, 0], 0.0, 1e-3)[1] < 0)
        f.slave.terminate()
        f.close()
        print("done")
    """, plant_fmu)
    assert p.returncode == 0, p.stderr[-1500:]
    assert p.stdout.split("\n")[:4] == ["refused: 4", "step failed: SimulationError", "recovered: True", "done"]


def _crafted_python_state(fmu, **changes):
    """The FMU's own serialized state with ``changes``, re-signed: only the contents are wrong."""
    data = bytes(fmu.serialize_state(fmu.get_state()))
    state = slave_support.state_from_bytes("PlanarQuadrotor", data)
    state.update(changes)
    return slave_support.state_to_bytes("PlanarQuadrotor", state)


@pytest.mark.parametrize("changes, reason", [
    ({"m": -1.0}, "m"), ({"J": 0.0}, "J"), ({"max_substep": 0.0}, "max_substep"),
    ({"integrator": "leapfrog"}, "integrator"), ({"m": "heavy"}, "expected a number"),
    ({"_time": None}, "_time"), ({"u1": True}, "expected a number"), ({"bogus": 1.0}, "unknown: bogus"),
])
def test_a_crafted_state_with_invalid_values_is_refused_whole_by_the_pythonfmu_fmu(plant_fmu, changes, reason):
    with PlantFMU(plant_fmu, params=P) as fmu:
        fmu.step(HOVER, 0.0, 1e-3)
        before = fmu.get(["m", "J", "max_substep", "y"])
        fmu.set_state(fmu.deserialize_state(_crafted_python_state(fmu, **changes, x=5.0)))
        err = [m for s, _, m in fmu.log if s == "ERROR"]
        assert err and "state refused, the instance is unchanged" in err[-1] and reason in err[-1], err
        assert fmu.get(["m", "J", "max_substep", "y"]) == before  # nothing of the state was applied
        assert fmu.get(["x"]) == [0.0]
        with pytest.raises(SimulationError, match="state refused"):
            fmu.step(HOVER, 1e-3, 1e-3)


#: the native FMUs' message buffer (fmu_plant/native/qc_base.h), part of their serialized state
QC_MSG_LEN = int(re.search(r"#define QC_MSG_LEN (\d+)", (Path(__file__).resolve().parents[1] / "fmu_plant" / "native"
                                                        / "qc_base.h").read_text()).group(1))


def _native_blob_with(fmu, name, value):
    blob = bytearray(fmu.serialize_state(fmu.get_state()))
    header = struct.calcsize("8s40sII")  # magic, GUID, size, checksum (qc_glue.c: qc_state_header)
    saved = struct.calcsize(f"iid{QC_MSG_LEN}s0d")  # the instance's phase, failed, time, fail_msg (qc_saved)
    off = header + saved + 8 * fmu.vr(name)  # then the model's Real variables by value reference
    blob[off:off + 8] = struct.pack("<d", value)
    struct.pack_into("<I", blob, header - 4, _fnv1a(bytes(blob[header:])))
    return bytes(blob)


def test_the_native_fmu_refuses_altered_bytes_and_invalid_parameters_in_a_state(native_fmu):
    with PlantFMU(native_fmu, params=P) as fmu:
        good = bytes(fmu.serialize_state(fmu.get_state()))
        flipped = bytearray(good)
        flipped[-100] ^= 1
        with pytest.raises(SimulationError, match="checksum mismatch"):
            fmu.deserialize_state(bytes(flipped))
        with pytest.raises(SimulationError, match=r"parameter m = -1.0, which must be > 0 kg"):
            fmu.deserialize_state(_native_blob_with(fmu, "m", -1.0))
        with pytest.raises(SimulationError, match=r"parameter J = 0.0, which must be > 0"):
            fmu.deserialize_state(_native_blob_with(fmu, "J", 0.0))
        with pytest.raises(SimulationError, match=r"y = nan is not finite"):
            fmu.deserialize_state(_native_blob_with(fmu, "y", float("nan")))
        ok = fmu.deserialize_state(_native_blob_with(fmu, "y", 2.0))  # a valid change, re-signed
    with PlantFMU(native_fmu, params=P) as fmu:
        fmu.set_state(fmu.deserialize_state(_native_blob_with(fmu, "y", 2.0)))
        assert fmu.get(["y", "m"]) == [2.0, P.m]
    assert ok is not None


def test_bad_state_bytes_do_not_crash_the_pd_fmu(pd_fmu):
    p = _run("""
        import sys
        from fmikit.runtime import FMUInstance
        c = FMUInstance(sys.argv[1], instance_name="pd", inputs=("x_des",), outputs=("u1", "u2"))
        for blob in (b"", b"{}", b"QCPYST01" + b"\\0" * 8):
            c.slave.setFMUstate(c.deserialize_state(blob))
        c.slave.terminate()
        c.close()
        print("done")
    """, pd_fmu)
    assert p.returncode == 0 and p.stdout.strip() == "done", p.stderr[-1500:]


def test_the_pd_fmu_refuses_a_state_with_an_invalid_gain(pd_fmu):
    with FMUInstance(pd_fmu, instance_name="pd", inputs=("x_des",), outputs=("u1", "u2")) as c:
        data = bytes(c.serialize_state(c.get_state()))
        state = slave_support.state_from_bytes("PDController", data)
        state["sample_period"] = -1.0
        c.set_state(c.deserialize_state(slave_support.state_to_bytes("PDController", state)))
        assert "sample_period" in c.last_message() and "state refused" in c.last_message()
        with pytest.raises(SimulationError, match="state refused"):
            c.step([1.0], 0.0, 1e-3)


def test_state_bytes_format_rejects_every_kind_of_damage():
    blob = slave_support.state_to_bytes("K", {"a": 1.0})
    assert slave_support.state_from_bytes("K", blob) == {"a": 1.0}
    for bad, msg in [(blob[:10], "too short"), (b"X" + blob[1:], "magic"), (blob + b" ", "header says"),
                     (blob[:-2] + b"0}", "checksum"), (slave_support.state_to_bytes("L", {}), "not a state of K")]:
        with pytest.raises(ValueError, match=msg):
            slave_support.state_from_bytes("K", bad)


# ------------------------------------------------------- 3. the sub-step cap
def test_one_sub_step_cap_in_the_core_and_the_native_header():
    header = (ROOT / "fmu_plant" / "native" / "plant_generated.h").read_text()
    assert re.search(r"#define QC_MAX_SUBSTEPS (\S+)", header).group(1) == f"{MAX_SUBSTEPS}.0"
    assert "QC_MAX_SUBSTEPS 1" not in (ROOT / "fmu_plant" / "native" / "planar_quadrotor.c").read_text()
    assert substeps(1.0, 1.0 / MAX_SUBSTEPS) == MAX_SUBSTEPS
    with pytest.raises(ValueError, match=f"needs more than {MAX_SUBSTEPS} sub-steps"):
        substeps(1.0, 0.5 / MAX_SUBSTEPS)
    with pytest.raises(ValueError, match="needs more than"):
        substeps(float("inf"), 1e-3)


@pytest.mark.parametrize("kind", ["python", "native"])
def test_a_step_needing_too_many_sub_steps_is_refused_quickly_by_both_fmus(plant_fmu, native_fmu, kind):
    p = _run("""
        import sys, time
        from fmu_plant.plant_fmu import PlantFMU
        t0 = time.perf_counter()
        msgs = []
        for kw, h in (({"max_substep": 1e-300}, 1e-3), ({}, 1e5)):
            with PlantFMU(sys.argv[1], **kw) as f:
                try:
                    f.step([1.764, 0, 0, 0, 0], 0.0, h)
                except Exception as e:
                    msgs.append(str(e))
        print(len(msgs), time.perf_counter() - t0)
        print("\\n".join(msgs))
    """, plant_fmu if kind == "python" else native_fmu, timeout=60)
    assert p.returncode == 0, p.stderr[-1500:]
    lines = p.stdout.strip().split("\n")
    n, secs = lines[0].split()
    assert n == "2" and float(secs) < 10
    assert f"a step of 0.001 s needs more than {MAX_SUBSTEPS} sub-steps of max_substep = 1e-300 s" in lines[1]
    assert f"a step of 100000.0 s needs more than {MAX_SUBSTEPS} sub-steps of max_substep = 0.001 s" in lines[2]


# ------------------------------------------------------------- 4. the leak
@pytest.mark.parametrize("which", ["plant", "pd"])
def test_instantiating_a_pythonfmu_fmu_reuses_its_class_and_keeps_sys_path(plant_fmu, pd_fmu, which):
    """pythonfmu re-runs the model script at each instantiation and keeps every class it defines
    (measured before: 37 KB and 35 objects per instance); now one class per process, one sys.path
    entry per folder, and the module dict's reference count (which the wrapper decrements each
    time) stays put."""
    fmu, module, cls, inp, out = {"plant": (plant_fmu, "quadcosim_planar_quadrotor", "PlanarQuadrotor", "u1", "y"),
                                  "pd": (pd_fmu, "quadcosim_pd_controller", "PDController", "x_des", "u1")}[which]
    p = _run("""
        import gc, json, sys, tempfile
        from fmpy import extract
        from fmikit.runtime import FMUInstance
        fmu, module, cls, inp, out = sys.argv[1:6]
        d = extract(fmu, unzipdir=tempfile.mkdtemp())
        def cycle():
            FMUInstance(d, inputs=(inp,), outputs=(out,)).close()
        cycle()
        mod = sys.modules[module]
        def rss():
            return int(open("/proc/self/statm").read().split()[1]) * 4096
        gc.collect()
        r0, c0, n0, o0 = rss(), sys.getrefcount(mod.__dict__), len(sys.path), len(gc.get_objects())
        for _ in range(400):
            cycle()
        gc.collect()
        classes = [o for o in gc.get_objects() if isinstance(o, type) and o.__name__ == cls]
        print(json.dumps({"rss_per_instance": (rss() - r0) / 400, "dict_refs": [c0, sys.getrefcount(mod.__dict__)],
                          "sys_path": [n0, len(sys.path)], "objects_per_instance": (len(gc.get_objects()) - o0) / 400,
                          "classes": len(classes), "same": getattr(mod, cls) is classes[0]}))
    """, fmu, module, cls, inp, out, timeout=300)
    assert p.returncode == 0, p.stderr[-1500:]
    r = json.loads(p.stdout)
    assert r["classes"] == 1 and r["same"]
    assert r["dict_refs"][0] == r["dict_refs"][1]
    assert r["sys_path"][0] == r["sys_path"][1]
    # what is left: pythonfmu's per-class repr strings and lists (measured ~12 objects, ~10 KB)
    assert r["objects_per_instance"] < 20
    assert r["rss_per_instance"] < 20_000


# ------------------------------------------------------------- 5. Ctrl-C
LONG = """\
name: long_run
plant: {{kind: fmu, fmu: {kind}, max_substep: {substep}}}
initial_state: {{phi: 0.3}}
duration: {duration}
communication_step: 0.001
controller: {{type: pd}}
setpoint: {{x: 1.0, y: 1.0}}
output: {{record_interval: {record}}}
"""
# long enough to be inside the stepping loop when the signal comes, on a loaded machine too: the native plant's
# compiled loop does 5 000 000 steps in ~2 s, so it takes the most steps a run may have (10^7) with 100 RK4
# substeps each (~100 s)
LONG_OF = {"python": {"duration": 5000.0, "record": 0.1, "substep": 0.001},
           "native": {"duration": 10000.0, "record": 1.0, "substep": 1e-5}}


@pytest.mark.parametrize("kind", ["python", "native"])
def test_ctrl_c_ends_quadcosim_run_cleanly_with_exit_130(tmp_path, plant_fmu, native_fmu, kind):
    sc = tmp_path / "long.yaml"
    sc.write_text(LONG.format(kind=kind, **LONG_OF[kind]))
    fmu = plant_fmu if kind == "python" else native_fmu
    proc = subprocess.Popen([sys.executable, "-m", "quadcosim.cli", "run", str(sc), "--out", str(tmp_path / "out"),
                             "--fmu", str(fmu), "--no-plot"], cwd=ROOT, env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(8)  # imports, instantiation, then well inside the steps
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == 130, err[-2000:]
    for crash in ("Segmentation", "Fatal", "fmi2Fatal", "core dumped", "Traceback"):
        assert crash not in err, err[-2000:]


def test_an_interrupted_run_stops_between_steps_and_carries_its_partial_result(plant_fmu):
    from controllers.base import Block
    from cosim.master import Master, RunInterrupted
    from cosim.plants import acquire_plant

    class CtrlC(Block):
        """Holds hover thrust and sends this process SIGINT at t = 0.05 s."""

        name = "ctrl_c"
        inputs = ("x",)
        outputs = ("u1", "u2")

        def step(self, t, u):
            if abs(t - 0.05) < 1e-9:
                os.kill(os.getpid(), signal.SIGINT)
            return (P.m * P.g, 0.0)

    plant, release = acquire_plant(plant_fmu, P, [0.0] * 6, "rk4", 1e-3)
    before = signal.getsignal(signal.SIGINT)  # (the runtime's SIGINT_GUARD once a pythonfmu FMU is open)
    try:
        with pytest.raises(RunInterrupted) as e:
            Master(plant, [CtrlC()], 1e-3, 1000).run({"scenario_name": "ctrl_c"})
    finally:
        release(plant, False)
    assert isinstance(e.value, KeyboardInterrupt)
    res = e.value.result
    meta = res.metadata
    assert meta["complete"] is False and meta["interrupted"] is True
    # the signal came in the step at n = 50: that step finished, the check before n = 51 stopped the run
    assert meta["steps_done"] == 51 and meta["steps"] == 1000
    assert "interrupted (SIGINT) at t = 0.051 s after 51 of 1000 steps" in meta["error"]
    assert len(res.time) == 51 and res.time[-1] == pytest.approx(0.05)
    assert signal.getsignal(signal.SIGINT) == before  # the previous handler is back
    plant, release = acquire_plant(plant_fmu, P, [0.0] * 6, "rk4", 1e-3)  # the pooled FMU still works
    try:
        assert plant.step(HOVER, 0.0, 1e-3)[PLANT_OUTPUTS.index("y")] == pytest.approx(0.0, abs=1e-12)
    finally:
        release(plant, True)


@pytest.mark.parametrize("kind", ["python", "native"])
def test_ctrl_c_in_a_plain_stepping_loop_never_crashes_the_host(plant_fmu, native_fmu, kind):
    """Without the master's deferral (a user's own fmpy loop) Ctrl-C may land inside the pythonfmu
    FMU's Python code: the guarded callback turns it into a failed step, never fmi2Fatal + SIGSEGV."""
    code = """
        import sys
        from fmu_plant.plant_fmu import PlantFMU
        f = PlantFMU(sys.argv[1])
        print("stepping", flush=True)
        n = 0
        while True:
            f.step([1.764, 0, 0, 0, 0], n * 1e-3, 1e-3)
            n += 1
    """
    for _ in range(3):
        proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(code), str(plant_fmu if kind == "python"
                                                                              else native_fmu)],
                                cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "stepping"
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode in (1, -signal.SIGINT, 130), (proc.returncode, err[-1500:])
        assert "Segmentation" not in err and "Fatal Python error" not in err and "fmi2Fatal" not in err
        assert "KeyboardInterrupt" in err  # raised in the loop, or the failed step names it
