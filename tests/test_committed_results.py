"""A clean clone, ``bash scripts/main.sh``, then ``git status --porcelain`` is empty (docs/decisions.md, "The newcomer's path").

The committed results that regenerate quickly are regenerated with the very commands of ``scripts/main.sh``
(into a temporary folder) and compared byte for byte with the committed files: the paper's summary and the
report (from the session's one regeneration, ``regenerated_results`` in tests/conftest.py: README's commands,
which are main.sh's but for ``--out``), and one study (the robustness sweep, with its plot). They differ only when the code or
the FMU's sources changed what they compute: then ``bash scripts/main.sh`` and commit the regenerated results.
Nothing in them may depend on when, where or how fast they were made (no timestamps, no wall times, no
absolute paths), which the second test checks on every committed JSON and Markdown file of results/.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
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


def _regenerate(args: list[str], committed: str, tmp_path: Path) -> Path:
    """Run ``args`` with its ``--out results/...`` redirected into tmp_path; return the new folder."""
    k = args.index("--out")
    assert args[k + 1] == committed, args
    out = tmp_path / committed
    cmd = [sys.executable, "-m", "quadcosim", *args[1:k + 1], str(out), *args[k + 2:]]
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0", "OMP_NUM_THREADS": "1"}
    env.pop("QUADCOSIM_BUILD_DIR", None)  # the checkout's build/, as main.sh uses it
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, p.stderr[-3000:]
    return out


def _committed_files(folder: str) -> list[str]:
    out = subprocess.run(["git", "ls-files", "-z", "--", folder], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    return sorted(f for f in out.split("\0") if f)


SHA = re.compile(rb"\b[0-9a-f]{64}\b")


def _fmu_shas(folder: Path) -> set[bytes]:
    """Every FMU checksum a results folder records (fmu_sha256, fmus, policy checksums are not FMUs)."""
    import json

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
    for h in shas:
        data = data.replace(h, b"<fmu sha256>")
    # the report links docs/errata.md relative to its folder (../../docs/errata.md from results/report)
    data = re.sub(rb"\]\((\.\./)*docs/errata\.md\)", b"](<errata>)", data)
    if csv:
        lines = data.split(b"\n")
        k = lines[0].split(b",").index(b"point_hash") if b"point_hash" in lines[0] else None
        if k is not None:
            data = b"\n".join(b",".join(c for i, c in enumerate(line.split(b",")) if i != k) for line in lines)
    return data


def _unchanged(out: Path, folder: str) -> None:
    """The files committed under ``folder`` are byte for byte those of ``out`` but for the FMU's checksum."""
    files = _committed_files(folder)
    assert files, f"nothing committed under {folder}"
    shas = _fmu_shas(out) | _fmu_shas(ROOT / folder)
    changed = [f for f in files if _normalised((out / Path(f).relative_to(folder)).read_bytes(), shas, f.endswith(
        ".csv")) != _normalised((ROOT / f).read_bytes(), shas, f.endswith(".csv"))]
    assert not changed, (f"regenerating {folder} with scripts/main.sh's command changes {changed}: "
                         "run bash scripts/main.sh and commit the results")


@pytest.mark.e2e
@pytest.mark.parametrize("readme, folder", [("quadcosim paper", "results/paper"),
                                            ("quadcosim report", "results/report")])
def test_main_sh_leaves_the_committed_paper_and_report_unchanged(readme, folder, regenerated_results):
    """Byte for byte but for the FMU's checksum (the next test): what main.sh computes is what is committed.

    main.sh's line is README's command with ``--out results/...``; the session ran README's command once
    (from the installed wheel, tests/session_builds.py) and that output is compared here."""
    from session_builds import REGENERATED

    assert _main_sh_command(REGENERATED[readme][1]) == [*readme.split(), "--out", folder]
    _unchanged(Path(regenerated_results[readme]), folder)


@pytest.mark.e2e
@pytest.mark.parametrize("prefix, folder", [('quadcosim sweep "scenarios/sweeps/$s.yaml"',
                                             "results/studies/robustness")])
def test_main_sh_leaves_the_committed_results_unchanged(prefix, folder, tmp_path):
    """Byte for byte but for the FMU's checksum (the next test): what main.sh computes is what is committed."""
    args = [a.replace("$s", Path(folder).name) for a in _main_sh_command(prefix)]  # the loop over the studies
    _unchanged(_regenerate(args, folder, tmp_path), folder)


def test_committed_results_record_the_fmu_the_sources_build():
    """The plant FMU checksum in the committed results is the one the current sources build (else main.sh
    rewrites them all: regenerate and commit after changing the FMU's sources)."""
    from fmu_plant.build import ensure_fmu, sha256

    head = sha256(ensure_fmu("python")).encode()
    records = [ROOT / f for f in _committed_files("results") if f.endswith(".json")]
    stale = sorted(str(p.relative_to(ROOT)) for p in records if _fmu_shas(p) and head not in _fmu_shas(p))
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
    import json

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
