"""Shared fixtures: FMUs are built once per test session into a temporary folder.

Test tiers (the markers of pyproject.toml; CONTRIBUTING.md's "Testing"): every test gets exactly one of
``unit``, ``e2e``, ``hardening``, ``slow``, from its own mark or else from its file (:data:`FILE_TIERS`);
``unit`` is the inner loop (``pytest -m unit``).
"""

from __future__ import annotations

import fnmatch
import time
from pathlib import Path

import pytest

TIERS = ("unit", "e2e", "hardening", "slow")
#: (file name pattern, tier) for the tests not marked with a tier themselves; first match wins, else unit
FILE_TIERS = (
    ("test_hardening_*.py", "hardening"),  # attack reproducers: subprocesses, signals, big inputs
    ("test_fuzz_*.py", "hardening"),  # generated bad input (hypothesis, thousands of files)
    ("test_security_*.py", "hardening"),
    # whole runs in subprocesses, foreign engines, cross-compilers, browsers, clusters, C hosts, venvs
    ("test_cross_*.py", "e2e"), ("test_engines_*.py", "e2e"), ("test_interop_*.py", "e2e"), ("test_ecos.py", "e2e"),
    ("test_sweep_cluster.py", "e2e"), ("test_sweep_external_cluster.py", "e2e"), ("test_view_*.py", "e2e"),
    ("test_animate.py", "e2e"), ("test_rl_train.py", "e2e"), ("test_native_loop.py", "e2e"),
    ("test_analysis_report.py", "e2e"), ("test_ssp_foreign.py", "e2e"), ("test_sweep.py", "e2e"),
    ("test_rl_vec_env.py", "e2e"), ("test_cosim_reproduction.py", "e2e"),
)


#: the work units that take longest, run first (patterns on ``file::test[params]``; earlier patterns first, the
#: rest keep their order): under pytest-xdist (scripts/test.sh: ``--dist loadgroup --no-loadscope-reorder``) the
#: first unit goes to one worker, the second to the other, so that neither ends the session on a long one.
#: README's blocks come first: they need the session's regenerations (tests/session_builds.py REGENERATED),
#: which the test makes while its blocks run, and which test_committed_results' units (from the other end of
#: the list) and test_wheel make on the other worker; the cross-compilers, which need no wheel, keep that
#: worker busy while the wheel is built.
LONG_FIRST = ("test_docs.py::*README.md*", "test_cross_platforms.py::*", "test_committed_results.py::*",
              "test_wheel.py::*", "test_docs.py::*", "test_fuzz_*.py::*", "test_sweep_external_cluster.py::*",
              "test_hardening_*.py::*", "test_sweep*.py::*", "test_interop_*.py::*", "test_ecos.py::*",
              "test_rl_*.py::*")


#: files whose tests are long each and independent: under pytest-xdist (scripts/test.sh, --dist loadgroup) each
#: test is its own work unit; every other file is one unit (its module fixtures built once, on one worker)
SPLIT = ("test_docs.py", "test_fuzz_scenario.py", "test_committed_results.py")


def _rank(item) -> int:
    where = f"{Path(str(item.fspath)).name}::{item.name}"
    return next((k for k, pattern in enumerate(LONG_FIRST) if fnmatch.fnmatch(where, pattern)), len(LONG_FIRST))


def pytest_collection_modifyitems(config, items):
    """Give every test without a tier mark the tier of its file (so new test files are tiered too); run the
    long units first (a stable sort: the order within a file is kept)."""
    for item in items:
        if any(item.get_closest_marker(t) for t in TIERS):
            continue
        name = Path(str(item.fspath)).name
        item.add_marker(next((t for pattern, t in FILE_TIERS if fnmatch.fnmatch(name, pattern)), "unit"))
    items.sort(key=_rank)
    if config.pluginmanager.hasplugin("xdist"):  # the work units of --dist loadgroup
        for item in items:
            name = Path(str(item.fspath)).name
            item.add_marker(pytest.mark.xdist_group(item.nodeid if name in SPLIT else name))


@pytest.fixture
def wait_until_fmu_loaded():
    """``wait(proc, timeout=120)``: return once the child process ``proc`` has an FMU's binary mapped (a
    library under an extracted ``binaries/`` folder: it is past its imports and instantiating or stepping the
    FMU), instead of sleeping a fixed time; fails when the process ends first or the time runs out."""
    def wait(proc, timeout: float = 120.0) -> None:
        maps = Path(f"/proc/{proc.pid}/maps")
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if proc.poll() is not None:
                out, err = proc.communicate()
                raise AssertionError(f"the process ended (exit {proc.returncode}) before it loaded an FMU: "
                                     f"{str(err)[-2000:]}")
            try:
                if "/binaries/linux64/" in maps.read_text():
                    return
            except OSError:  # not readable yet or gone: polled again
                pass
            time.sleep(0.02)
        raise AssertionError(f"no FMU binary loaded by PID {proc.pid} within {timeout} s")
    return wait


@pytest.fixture(scope="session")
def wheel_install(tmp_path_factory):
    """The wheel built from the working tree, installed in a fresh venv (tests/session_builds.py), once per
    session for all xdist workers: {"python", "script", "env", "base", "wheel", "build_stderr"}."""
    from session_builds import install_wheel, once

    return once(tmp_path_factory, "wheel", install_wheel)


@pytest.fixture(scope="session")
def regenerated(tmp_path_factory):
    """``regenerated(*names)``: {name: {"cwd", "out", "stderr"}} of the commands of tests/session_builds.py
    ``REGENERATED`` (README's paper, report, 100-episode evaluation and sweeps; all when no name is given), each
    run once per session from the installed wheel (built when first needed) in an empty folder; test_wheel,
    test_committed_results and test_docs share these runs, and two workers that need them make different ones
    at the same time (``once_each``)."""
    from session_builds import regenerations

    return lambda *names: regenerations(tmp_path_factory, names)


@pytest.fixture(scope="session")
def plant_fmu(tmp_path_factory):
    """Path of the pythonfmu plant FMU, freshly built and validated for this session."""
    from fmu_plant.python_build import build_fmu

    return build_fmu(tmp_path_factory.mktemp("fmu") / "PlanarQuadrotor.fmu")


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory):
    """Path of the native (C) plant FMU, freshly built and validated for this session."""
    from fmu_plant.native_build import build_native_fmu

    return build_native_fmu(tmp_path_factory.mktemp("native") / "PlanarQuadrotorNative.fmu")


@pytest.fixture(scope="session")
def pd_fmu(tmp_path_factory):
    """Path of the PD controller FMU (pythonfmu), freshly built and validated for this session."""
    from controllers.fmu_build import build_pd_fmu

    return build_pd_fmu(tmp_path_factory.mktemp("pdfmu") / "PDController.fmu")


@pytest.fixture(scope="session")
def test_fmu(tmp_path_factory):
    """``test_fmu(model, fmi=2)``: the project's C test FMU ``model`` (tests/fmus/testmodels.py MODELS),
    FMI 2.0 or 3.0 Co-Simulation, built once per session."""
    from tests.fmus.testmodels import build_test_fmu

    built = {}

    def get(model: str, fmi: int = 2):
        if (model, fmi) not in built:
            built[model, fmi] = build_test_fmu(model, tmp_path_factory.mktemp(f"testfmu_{model}_{fmi}"), fmi)
        return built[model, fmi]

    return get
