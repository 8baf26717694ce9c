"""What several test files share and a session makes once (tests/conftest.py's fixtures use these).

* :func:`once` -- run a builder once per test session into a folder every pytest-xdist worker of the session
  sees, under a file lock: the first worker builds, the others wait and reuse what it made.
* :func:`once_each` -- several such builds: while another worker makes one, this worker makes another (a worker
  waits only when every build it still needs is being made by another).
* :func:`install_wheel` -- the built wheel installed into a fresh venv outside the repository (test_wheel's
  newcomer's path).
* :data:`REGENERATED` / :func:`regenerate` -- README's commands that are also the main job's (scripts/main.sh's
  line with ``--out results/...``): run once a session from that wheel, each in an empty folder of its own,
  compared with results/ by test_committed_results, checked by test_wheel and reused by test_docs for README's
  lines (one run a session of each instead of two or three).
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def shared_dir(tmp_path_factory, name: str) -> Path:
    """A folder every xdist worker of this session shares (the session's temp folder without xdist)."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # .../pytest-N/popen-gwK -> .../pytest-N, the same for all workers
    folder = base / f"shared-{name}"
    folder.mkdir(exist_ok=True)
    return folder


@contextlib.contextmanager
def _locked(folder: Path):
    with open(folder / ".lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _key(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _build_locked(folder: Path, build) -> None:
    """Under the folder's lock: build into ``work`` and record the value in ``done.json`` (written whole, so a
    reader without the lock never sees half of it)."""
    work = folder / "work"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    value = json.dumps(build(work))
    tmp = folder / "done.json.tmp"
    tmp.write_text(value)
    os.replace(tmp, folder / "done.json")


def once(tmp_path_factory, name: str, build):
    """``build(folder)`` (returns something JSON-able) run once per session for all workers; its value.

    A build that raised is tried again by the next caller (its partial folder removed first)."""
    folder = shared_dir(tmp_path_factory, _key(name))
    done = folder / "done.json"
    with _locked(folder):
        if not done.is_file():
            _build_locked(folder, build)
    return json.loads(done.read_text())


def _try_once(tmp_path_factory, name: str, build):
    """:func:`once` if no other worker is making it now, else None (nothing waited for)."""
    folder = shared_dir(tmp_path_factory, _key(name))
    done = folder / "done.json"
    if done.is_file():
        return json.loads(done.read_text())
    with open(folder / ".lock", "w") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return None
        try:
            if not done.is_file():
                _build_locked(folder, build)
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
    return json.loads(done.read_text())


def once_each(tmp_path_factory, builds: dict) -> dict:
    """{name: ``once(name, build)``} for every ``name: build`` of ``builds``; the builds another worker is
    making now are left for later, so two workers that need the same builds make different ones at once."""
    values, pending = {}, dict(builds)
    while pending:
        for name, build in list(pending.items()):
            value = _try_once(tmp_path_factory, name, build)
            if value is not None:
                values[name] = value
                del pending[name]
        if pending:  # each one left is being made by another worker: wait for the first
            name, build = next(iter(pending.items()))
            values[name] = once(tmp_path_factory, name, build)
            del pending[name]
    return values


def is_done(tmp_path_factory, name: str) -> Path:
    """The file that exists once :func:`once` of ``name`` has finished (for a process that waits for it)."""
    return shared_dir(tmp_path_factory, _key(name)) / "done.json"


def working_tree_files() -> list[str]:
    """Tracked and untracked-but-not-ignored files of the checkout (what a commit of the tree would hold)."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                         check=True, capture_output=True).stdout.decode()
    return [f for f in out.split("\0") if f and (ROOT / f).is_file()]


def install_wheel(base: Path) -> dict:
    """Build the wheel from a copy of the working tree and install it with ``--no-deps`` into a fresh venv
    under ``base``, whose only link to the project venv is a ``.pth`` line naming its site-packages (the
    dependencies, offline and fast; that folder's own ``.pth`` files, such as the editable install's finder,
    are not run from there). Returns {"python", "script", "env", "base", "wheel", "build_stderr"}."""
    src = base / "src"
    for f in working_tree_files():
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        (src / f).write_bytes((ROOT / f).read_bytes())
    dist = base / "dist"
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                        "--disable-pip-version-check", "-w", str(dist), str(src)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    build_stderr = p.stderr
    (wheel,) = dist.glob("quadcosim-*.whl")
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    p = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q", "--no-compile",
                        "--disable-pip-version-check", str(wheel)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    (Path(site) / "zz_project_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("QUADCOSIM_", "PYTHON", "VIRTUAL_ENV"))}
    env.update(MPLBACKEND="Agg", PYTHONHASHSEED="0", OMP_NUM_THREADS="1", XDG_CACHE_HOME=str(base / "cache"),
               PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}")
    return {"python": str(py), "script": str(venv / "bin" / "quadcosim"), "env": env, "base": str(base),
            "wheel": str(wheel), "build_stderr": build_stderr}


@dataclasses.dataclass(frozen=True)
class Regenerated:
    """A command that the main job runs too: ``command`` as README writes it (or main.sh's with ``--out`` under
    runs/), the folder it writes under its working folder, and the committed folder scripts/main.sh writes with
    the same computation."""
    command: str
    out: str
    committed: str


#: the session's regenerations (:func:`regenerate`), by name, the longest first (a caller needing several makes
#: them in this order; test_committed_results asks from the other end, so two workers rarely wait for each
#: other); README's line -> its outputs (test_docs), the committed folder -> the same files
#: (test_committed_results), the newcomer's values (test_wheel)
REGENERATED = {
    "evaluation": Regenerated("quadcosim evaluate --policy results/ppo/policy --episodes 100 --seed 12345",
                              "runs/evaluation", "results/ppo"),
    "region_of_attraction": Regenerated("quadcosim sweep scenarios/sweeps/region_of_attraction.yaml",
                                        "runs/studies/region_of_attraction", "results/studies/region_of_attraction"),
    "robustness": Regenerated("quadcosim sweep scenarios/sweeps/robustness.yaml --workers 2 --out runs/studies/mine",
                              "runs/studies/mine", "results/studies/robustness"),
    # not a README line: main.sh's, into runs/
    "region_of_attraction_motor_limits": Regenerated(
        "quadcosim sweep scenarios/sweeps/region_of_attraction_motor_limits.yaml --workers 2 "
        "--out runs/studies/region_of_attraction_motor_limits", "runs/studies/region_of_attraction_motor_limits",
        "results/studies/region_of_attraction_motor_limits"),
    "report": Regenerated("quadcosim report", "runs/report", "results/report"),
    "paper": Regenerated("quadcosim paper", "runs/paper", "results/paper"),
}


def regenerate(installed: dict, name: str, work: Path) -> dict:
    """Run the command of ``REGENERATED[name]`` with the installed wheel in the empty folder ``work``;
    {"cwd": work, "out": its output folder, "stdout", "stderr": what it printed (their ends)}."""
    command = REGENERATED[name]
    p = subprocess.run([installed["script"], *shlex.split(command.command)[1:]], cwd=work, env=installed["env"],
                       capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, f"{command.command}: exit {p.returncode}\n{p.stdout[-2000:]}\n{p.stderr[-3000:]}"
    out = work / command.out
    assert out.is_dir(), f"{command.command} wrote no {command.out}"
    return {"cwd": str(work), "out": str(out), "stdout": p.stdout[-20000:], "stderr": p.stderr[-20000:]}


def _regeneration_key(name: str) -> str:
    return f"regenerated-{name}"


def regenerations(tmp_path_factory, names) -> dict:
    """{name: :func:`regenerate`'s value} for each name of ``names`` (all of :data:`REGENERATED` when empty),
    each run once per session for all workers (:func:`once_each`), from the wheel (:func:`install_wheel`, once)."""
    def build(name):
        return lambda work: regenerate(once(tmp_path_factory, "wheel", install_wheel), name, work)

    values = once_each(tmp_path_factory, {_regeneration_key(n): build(n) for n in names or REGENERATED})
    return {n: values[_regeneration_key(n)] for n in names or REGENERATED}


def regeneration_files(tmp_path_factory, name: str) -> tuple[Path, Path]:
    """(the file that exists once the regeneration ``name`` has finished, the folder it writes), known before
    it runs: for a process that waits for it."""
    return is_done(tmp_path_factory, _regeneration_key(name)), \
        shared_dir(tmp_path_factory, _key(_regeneration_key(name))) / "work" / REGENERATED[name].out
