"""Shared fixtures: FMUs are built once per test session into a temporary folder.

Test tiers (the markers of pyproject.toml; CONTRIBUTING.md's "Testing"): every test gets exactly one of
``unit``, ``e2e``, ``hardening``, ``slow``, from its own mark or else from :data:`TEST_TIERS` or its file
(:data:`FILE_TIERS`); ``unit`` is the inner loop (``pytest -m unit``), which imports no file without a unit test.
"""

from __future__ import annotations

import fnmatch
import re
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
    # in-process but seconds of C compiling each (native plant, test FMUs, the compiled loop, FMI 3.0 builds),
    # of MPC solves, of scanning the whole tree for imports, of deep documents for the scanner's cost
    ("test_native.py", "e2e"), ("test_native_cosim.py", "e2e"), ("test_native_stepping_loop.py", "e2e"),
    ("test_fmi3.py", "e2e"), ("test_testfmus.py", "e2e"), ("test_system_engine.py", "e2e"),
    ("test_system_errors.py", "e2e"), ("test_controllers_mpc_offset_free.py", "e2e"), ("test_layering.py", "e2e"),
    ("test_controllers_benchmark_twins.py", "e2e"), ("test_native_me.py", "e2e"),
    ("test_cli_startup.py", "e2e"),  # a python process per check of what start-up imports
    ("test_safe_yaml_linear.py", "hardening"),
)
#: (``file::test`` pattern, tier) for single tests of a file of another tier, not marked themselves: the unit
#: files' tests that took a second or more of CPU each (measured with their session builds: ``pytest -m unit``
#: under load 12, benchmarks/RESULTS.md "The test loop"); first match wins, before :data:`FILE_TIERS`
TEST_TIERS = (
    ("test_rl_env.py::test_thousands_of_resets_do_not_grow_memory", "e2e"),
    ("test_rl_fmu_env.py::test_thousands_of_resets_do_not_grow_memory", "e2e"),
    ("test_rl_env.py::test_native_fmu_env_gives_the_same_episode", "e2e"),
    ("test_rl_fmu_env.py::test_committed_policy_scores_the_same", "e2e"),
    ("test_rl_policy_fmu_tracking.py::test_policy_fmu_equals_the_block_on_goals_and_trajectories", "e2e"),
    ("test_rl_tracking.py::test_warm_start_acts_as_the_saved_policy", "e2e"),
    ("test_stamp.py::test_concurrent_archive_writes_do_not_mix", "e2e"),
    ("test_cosim_master.py::test_cli_run_writes_result_folder", "e2e"),
    ("test_controllers_advanced.py::test_pid_removes_the_altitude_offset_the_pd_keeps", "e2e"),
    ("test_analysis_linear.py::test_printed_sign_and_zero_phidot_are_unstable", "e2e"),
    ("test_ssp.py::test_ssp_loads_and_runs_in_libcosim", "e2e"),
    # the next: >= 7 s wall each at load 15-18 (about a second of CPU or more), or SB3 (torch) imported
    ("test_rl_env.py::test_gymnasium_and_sb3_env_checkers", "e2e"),
    ("test_rl_fmu_env.py::test_gymnasium_and_sb3_checkers_pass_on_both_fmus", "e2e"),
    ("test_rl_fmu_env.py::test_quadrotor_task_is_bit_equal_to_the_pre_split_env", "e2e"),
    ("test_rl_tracking.py::test_warm_start_with_velocity_error_acts_on_the_velocity_error", "e2e"),
    ("test_cosim_master.py::test_native_fmu_gives_the_same_run", "e2e"),
    ("test_cosim_master.py::test_waypoints_scenario_visits_every_point", "e2e"),
    ("test_cosim_master.py::test_thrust_limited_step_respects_motor_limits", "e2e"),
    ("test_analysis_linear.py::test_closed_loop_on_the_fmu_linearisation", "e2e"),
    ("test_analysis_linear.py::test_closed_loop_with_paper_gains_is_stable_and_meets_spec", "e2e"),
    ("test_analysis_compare.py::test_closed_loop_linear_and_fmu_from_the_same_scenario", "e2e"),
    ("test_sweep_reuse.py::test_records_equal_those_of_fresh_runs_for_values_structures_and_bad_points", "e2e"),
    ("test_system_preset.py::test_a_scenario_runs_as_its_system_with_the_numbers_of_the_plant_and_blocks_form", "e2e"),
    ("test_system_quadrotor.py::test_the_example_system_flies_the_scenario_trajectory", "e2e"),
    ("test_system_registry.py::test_a_new_controller_kind_is_one_call", "e2e"),
    ("test_committed_results.py::test_committed_results_record_the_fmu_the_sources_build", "e2e"),
    ("test_api.py::test_three_lines_run_a_scenario_and_give_its_metrics", "e2e"),
    ("test_api.py::test_import_is_lazy_and_env_id_registers_the_environment", "e2e"),
    ("test_fmu_model_controllers.py::test_step_xy_with_the_fmu_model_matches_the_analytic_run", "e2e"),
    ("test_controllers_benchmark_runs.py::test_more_structures_than_are_kept_each_run_once", "e2e"),
    ("test_plant.py::test_build_is_reproducible", "e2e"),  # a second FMU build
)


#: the work units that take longest, run first (patterns on ``file::test[params]``; earlier patterns first, the
#: rest keep their order): under pytest-xdist (scripts/test.sh: ``--dist loadgroup --no-loadscope-reorder``) the
#: first unit goes to one worker, the second to the other, so that neither ends the session on a long one.
#: README's work units come first (test_docs: one per group of blocks, those copying the session's
#: regenerations of tests/session_builds.py REGENERATED first): each makes the regenerations it copies while
#: its blocks run, unless the other worker is making them (test_committed_results' units ask from the other
#: end of the list, test_wheel for all); the cross-compilers, which need no wheel, come next.
LONG_FIRST = ("test_docs.py::*README.md*", "test_cross_platforms.py::*", "test_committed_results.py::*",
              "test_wheel.py::*", "test_docs.py::*", "test_fuzz_*.py::*", "test_sweep_external_cluster.py::*",
              "test_hardening_*.py::*", "test_sweep*.py::*", "test_interop_*.py::*", "test_ecos.py::*",
              "test_rl_*.py::*")


#: files whose tests are long each and independent: under pytest-xdist (scripts/test.sh, --dist loadgroup) each
#: test is its own work unit; every other file is one unit (its module fixtures built once, on one worker)
SPLIT = ("test_docs.py", "test_fuzz_scenario.py", "test_committed_results.py")


def file_tier(name: str) -> str:
    """The tier of the tests of the file ``name`` that carry no tier mark of their own (:data:`FILE_TIERS`)."""
    return next((t for pattern, t in FILE_TIERS if fnmatch.fnmatch(name, pattern)), "unit")


def default_tier(name: str, test: str) -> str:
    """The tier of the test ``test`` (its name, parameters included) of the file ``name`` when it has no tier
    mark: :data:`TEST_TIERS`, else :func:`file_tier`."""
    where = f"{name}::{test.split('[', 1)[0]}"
    return next((t for pattern, t in TEST_TIERS if fnmatch.fnmatch(where, pattern)), None) or file_tier(name)


def _default_tiers(name: str) -> set[str]:
    """Every tier :func:`default_tier` gives a test of the file ``name``."""
    return {file_tier(name)} | {t for pattern, t in TEST_TIERS if fnmatch.fnmatch(name, pattern.split("::", 1)[0])}


_MARK = re.compile(r"\bmark\.(\w+)")
#: marks that select nothing (pytest's own): not markers a ``-m`` expression could ask for
_NOT_MARKERS = {"parametrize", "usefixtures", "filterwarnings", "skip", "skipif", "xfail"}


def _deselects_whole_file(path: Path, markexpr: str) -> bool:
    """True when ``-m markexpr`` deselects every test of the test file ``path`` whatever it holds: a test of
    the file carries some of the marks the file's text names (``mark.NAME``) and, without a tier mark of its
    own, the tier :func:`default_tier` gives it; the expression is false for every such set. Collecting the file
    would only import it (torch, sympy, Dask ... of the e2e files, for ``pytest -m unit``): it is skipped."""
    from itertools import combinations

    from _pytest.mark.expression import Expression

    try:
        expr, text = Expression.compile(markexpr), path.read_text(encoding="utf-8")
    except Exception:  # an expression pytest itself will report, an unreadable file: collect as usual
        return False
    marks = sorted(set(_MARK.findall(text)) - _NOT_MARKERS)
    if len(marks) > 8:
        return False
    for k in range(len(marks) + 1):
        for chosen in map(set, combinations(marks, k)):
            for names in [chosen | {t} for t in _default_tiers(path.name)] + ([chosen] if chosen & set(TIERS) else []):
                if expr.evaluate(lambda name, /, _names=names, **kwargs: name in _names and not kwargs):
                    return False
    return True


def pytest_ignore_collect(collection_path, config):
    """Under ``-m EXPR``, a test file none of whose tests EXPR selects is not imported (:func:`_deselects_whole_file`:
    ``pytest -m unit`` collects no e2e or hardening file that has no unit test)."""
    markexpr = config.option.markexpr
    if markexpr and collection_path.suffix == ".py" and collection_path.name.startswith("test_") \
            and _deselects_whole_file(collection_path, markexpr):
        return True
    return None


def _rank(item) -> int:
    where = f"{Path(str(item.fspath)).name}::{item.name}"
    return next((k for k, pattern in enumerate(LONG_FIRST) if fnmatch.fnmatch(where, pattern)), len(LONG_FIRST))


def pytest_collection_modifyitems(config, items):
    """Give every test without a tier mark the tier of its file (so new test files are tiered too); run the
    long units first (a stable sort: the order within a file is kept)."""
    for item in items:
        if any(item.get_closest_marker(t) for t in TIERS):
            continue
        item.add_marker(default_tier(Path(str(item.fspath)).name, item.name))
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
