"""What several test files share and a session makes once (tests/conftest.py's fixtures use these).

* :func:`once` -- run a builder once per test session into a folder every pytest-xdist worker of the session
  sees, under a file lock: the first worker builds, the others wait and reuse what it made.
* :func:`install_wheel` -- the built wheel installed into a fresh venv outside the repository (test_wheel's
  newcomer's path).
* :func:`regenerate_paper_and_report` -- ``quadcosim paper`` and ``quadcosim report`` run once from that wheel
  in an empty folder: the documented commands (README), the main job's commands but for ``--out``
  (scripts/main.sh), compared byte for byte with results/ by test_committed_results, checked by test_wheel and
  reused by test_docs for README's two blocks (one regeneration a session instead of three).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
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


def once(tmp_path_factory, name: str, build):
    """``build(folder)`` (returns something JSON-able) run once per session for all workers; its value.

    A build that raised is tried again by the next caller (its partial folder removed first)."""
    folder = shared_dir(tmp_path_factory, name)
    done = folder / "done.json"
    with _locked(folder):
        if not done.is_file():
            work = folder / "work"
            shutil.rmtree(work, ignore_errors=True)
            work.mkdir()
            done.write_text(json.dumps(build(work)))
    return json.loads(done.read_text())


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
    p = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q",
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


#: the regenerated folders: README's command -> (its output under the empty folder, scripts/main.sh's line)
REGENERATED = {"quadcosim paper": ("runs/paper", "quadcosim paper --out results/paper"),
               "quadcosim report": ("runs/report", "quadcosim report --out results/report")}


def regenerate_paper_and_report(installed: dict, work: Path) -> dict:
    """Run README's ``quadcosim paper`` and ``quadcosim report`` with the installed wheel in the empty folder
    ``work``; {"cwd": work, README command: its output folder}."""
    out = {"cwd": str(work)}
    for command, (folder, _) in REGENERATED.items():
        p = subprocess.run([installed["script"], *command.split()[1:]], cwd=work, env=installed["env"],
                           capture_output=True, text=True, timeout=1200)
        assert p.returncode == 0, f"{command}: exit {p.returncode}\n{p.stdout[-2000:]}\n{p.stderr[-3000:]}"
        out[command] = str(work / folder)
    return out
