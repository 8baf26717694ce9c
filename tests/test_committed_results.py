"""A clean clone, ``bash scripts/main.sh``, then ``git status --porcelain`` is empty (docs/decisions.md, "The newcomer's path").

The committed results that README's commands also compute are compared byte for byte with what those commands
write: the paper's summary, the report, the PPO policy's 100-episode evaluation, the region of attraction and the
robustness sweep; and the region of attraction with motor limits (main.sh's line into runs/). README's command is scripts/main.sh's line but for ``--out`` (and a sweep's ``--workers``), which
the test checks; the session runs each once from the installed wheel in an empty folder (``regenerated`` in
tests/conftest.py, shared with test_wheel and test_docs). They differ only when the code or
the FMU's sources changed what they compute: then ``bash scripts/main.sh`` and commit the regenerated results.
Nothing in them may depend on when, where or how fast they were made (no timestamps, no wall times, no
absolute paths), which the second test checks on every committed JSON and Markdown file of results/.
"""

from __future__ import annotations

import fnmatch
import json
import re
import shlex
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAIN = (ROOT / "scripts" / "main.sh").read_text()


def _main_sh_command(prefix: str) -> list[str]:
    """The quadcosim command line of scripts/main.sh that starts with ``prefix`` (so the test runs what it runs)."""
    for line in MAIN.splitlines():
        line = line.strip()
        if line.startswith(prefix):
            return shlex.split(line)
    raise AssertionError(f"scripts/main.sh has no line starting with {prefix!r}")


def _committed_files(folder: str) -> list[str]:
    out = subprocess.run(["git", "ls-files", "-z", "--", folder], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    return sorted(f for f in out.split("\0") if f)


SHA = re.compile(rb"\b[0-9a-f]{64}\b")


def _fmu_shas(folder: Path) -> set[bytes]:
    """Every FMU checksum a results folder records (fmu_sha256, fmus, policy checksums are not FMUs)."""
    shas = set()
    for p in ([folder] if folder.is_file() else folder.rglob("*.json")):
        def walk(v, key=""):
            if isinstance(v, dict):
                for k, x in v.items():
                    if k == "fmus" and isinstance(x, dict):
                        shas.update(str(h).encode() for h in x.values())
                    elif k == "fmu_sha256":
                        shas.add(str(x).encode())
                    else:
                        walk(x, k)
            elif isinstance(v, list):
                for x in v:
                    walk(x, key)
        walk(json.loads(p.read_text()))
    return shas


def _normalised(data: bytes, shas: set[bytes], csv: bool) -> bytes:
    """The FMU checksums (and, in a sweep table, the point hashes salted with them) and the report's relative
    link to the errata blanked."""
    for h in shas:  # whole, and the 16-digit prefix the report names the FMU by
        data = data.replace(h, b"<fmu sha256>").replace(h[:16], b"<fmu sha256>")
    # the report links docs/errata.md relative to its folder (../../docs/errata.md from results/report)
    data = re.sub(rb"\]\((\.\./)*docs/errata\.md\)", b"](<errata>)", data)
    if csv:
        lines = data.split(b"\n")
        k = lines[0].split(b",").index(b"point_hash") if b"point_hash" in lines[0] else None
        if k is not None:
            data = b"\n".join(b",".join(c for i, c in enumerate(line.split(b",")) if i != k) for line in lines)
    return data


def _without_invocation(data: bytes, keys: tuple[str, ...]):
    """A JSON record with its top-level ``keys`` (how the command was invoked) set aside: the value to compare
    (every other value exact, floats included)."""
    record = json.loads(data)
    assert all(k in record for k in keys), (sorted(record), keys)
    return {k: ("<invocation>" if k in keys else v) for k, v in record.items()}


#: the committed files a regeneration writes, where the committed folder holds more (results/ppo also holds
#: the policies and their training records, which main.sh never writes); else every committed file
WRITES = {"evaluation": ("evaluation.json", "evaluation.txt", "plots/*.png")}
#: top-level keys of a JSON record that say how the command was invoked rather than what it computed: the
#: command line (README's has no ``--out``). The paths a record names (the policy, the FMU, a sweep file and its
#: base scenario) are compared: from an empty folder with the wheel's copies they are named as in the checkout
#: (cosim.resources.recorded_path)
INVOCATION = {"evaluation": {"evaluation.json": ("command",)}}


def _unchanged(out: Path, folder: str, writes=None, invocation: dict | None = None) -> None:
    """The files committed under ``folder`` (those matching ``writes``, or all) are byte for byte those of
    ``out`` but for the FMU's checksum; a JSON file of ``invocation`` is compared as JSON without those keys."""
    files = [f for f in _committed_files(folder)
             if writes is None or any(fnmatch.fnmatch(Path(f).relative_to(folder).as_posix(), w) for w in writes)]
    assert files, f"nothing committed under {folder}"
    missing = [f for f in files if not (out / Path(f).relative_to(folder)).is_file()]
    assert not missing, f"the regeneration of {folder} wrote no {missing}"
    shas = _fmu_shas(out) | _fmu_shas(ROOT / folder)

    def norm(path: Path, f: str):
        data = _normalised(path.read_bytes(), shas, f.endswith(".csv"))
        keys = (invocation or {}).get(Path(f).relative_to(folder).as_posix())
        return _without_invocation(data, keys) if keys else data

    changed = [f for f in files if norm(out / Path(f).relative_to(folder), f) != norm(ROOT / f, f)]
    assert not changed, (f"regenerating {folder} with scripts/main.sh's command changes {changed}: "
                         "run bash scripts/main.sh and commit the results")


def _main_sh_line(committed: str) -> list[str]:
    """The quadcosim command line of scripts/main.sh that writes ``committed`` (its ``--out``), a line of its
    own or the loop over the studies (``$s`` replaced by the study's name)."""
    text = MAIN.replace("\\\n", " ")
    for line in text.splitlines():
        if line.strip().startswith("quadcosim "):
            args = shlex.split(line.strip())
            if "--out" in args and args[args.index("--out") + 1] == committed:
                return args
    loop = re.search(r"^for s in ([^;]*); do\n\s*(quadcosim [^\n]*)\n", text, re.M)
    assert loop, "scripts/main.sh has no loop over the studies"
    if Path(committed).parent.as_posix() == "results/studies" and Path(committed).name in loop.group(1).split():
        return shlex.split(loop.group(2).replace("$s", Path(committed).name))
    raise AssertionError(f"scripts/main.sh writes no {committed}")


def _computation(args: list[str]) -> list[str]:
    """A command line without ``--out DIR`` and ``--workers N``: what it computes (a sweep's table is the same
    on any number of workers, the property tests/test_sweep.py checks)."""
    out, skip = [], False
    for a in args:
        if skip:
            skip = False
        elif a in ("--out", "--workers"):
            skip = True
        else:
            out.append(a)
    return out


def test_main_sh_lines_are_found_and_compared_without_out_and_workers():
    assert _main_sh_line("results/paper") == ["quadcosim", "paper", "--out", "results/paper"]
    assert _main_sh_line("results/studies/robustness") == ["quadcosim", "sweep", "scenarios/sweeps/robustness.yaml",
                                                             "--workers", "2", "--out", "results/studies/robustness"]
    with pytest.raises(AssertionError, match="writes no"):
        _main_sh_line("results/studies/no_such_study")
    assert _computation(["quadcosim", "sweep", "f.yaml", "--workers", "2", "--out", "o"]) == ["quadcosim", "sweep",
                                                                                               "f.yaml"]
    record = b'{"command": "quadcosim evaluate --out x", "n": {"command": "kept"}}'
    assert _without_invocation(record, ("command",)) == {"command": "<invocation>", "n": {"command": "kept"}}


@pytest.mark.e2e
# README's test makes them longest first (tests/session_builds.py REGENERATED) while it runs first
# (tests/conftest.py LONG_FIRST); these ask from the other end, main.sh's motor-limits sweep (README has none) first
@pytest.mark.parametrize("name", ["region_of_attraction_motor_limits", "paper", "report", "robustness",
                                  "region_of_attraction", "evaluation"])
def test_main_sh_leaves_the_committed_results_unchanged(name, regenerated):
    """Byte for byte but for the FMU's checksum (the next test): what main.sh computes is what is committed.

    README's command is main.sh's line but for ``--out`` (and ``--workers``); the session ran README's command
    once from the installed wheel in an empty folder (tests/session_builds.py) and that output is compared."""
    from session_builds import REGENERATED

    command = REGENERATED[name]
    main_line = _main_sh_line(command.committed)
    assert _computation(shlex.split(command.command)) == _computation(main_line), (command.command, main_line)
    _unchanged(Path(regenerated(name)[name]["out"]), command.committed, WRITES.get(name), INVOCATION.get(name))


def test_committed_results_record_the_fmu_the_sources_build():
    """The plant FMU checksum in the committed results is the one the current sources build (else main.sh
    rewrites them all: regenerate and commit after changing the FMU's sources)."""
    from fmu_plant.build import ensure_fmu, sha256

    # the pythonfmu plant (the paper, the report) or the native one (the evaluation, the small studies)
    built = {sha256(ensure_fmu(kind)).encode() for kind in ("python", "native")}
    records = [ROOT / f for f in _committed_files("results") if f.endswith(".json")]
    stale = sorted(str(p.relative_to(ROOT)) for p in records if _fmu_shas(p) and not _fmu_shas(p) & built)
    assert not stale, f"recorded for another plant FMU than the sources build: {stale}"


TIME_KEYS = {"created_utc", "generated_utc", "wall_time_s", "total_wall_time_s", "simulation_wall_time_s"}
#: records of how a policy was trained (copied from its training run, never regenerated by main.sh)
TRAINING_RECORDS = {"training", "provenance", "result"}


def _time_keys(value, where=""):
    if isinstance(value, dict):
        for k, v in value.items():
            if k in TIME_KEYS:
                yield f"{where}.{k}"
            elif k not in TRAINING_RECORDS:
                yield from _time_keys(v, f"{where}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _time_keys(v, f"{where}[{i}]")


def test_committed_results_hold_no_times_or_absolute_paths():
    bad = []
    for f in _committed_files("results"):
        if not f.endswith((".json", ".md", ".txt", ".csv")) or f.endswith(("/config.json", "/policy.json")):
            continue  # a policy's config.json / policy.json is its training record
        text = (ROOT / f).read_text(encoding="utf-8")
        if re.search(r"\d{4}-\d\d-\d\dT\d\d:\d\d", text):
            bad.append(f"{f}: a timestamp")
        if f.endswith(".json"):
            bad += [f"{f}: a wall-clock time at {k}" for k in _time_keys(json.loads(text))]
        m = re.search(r'"(/(tmp|home|root|work|Users)/[^"]*)"', text)
        if m:
            bad.append(f"{f}: an absolute path {m.group(1)}")
    assert not bad, bad
