"""Every command block of README.md and docs/*.md runs as written (docs/decisions.md, "The newcomer's path": examples cannot drift).

The fenced blocks are extracted from the Markdown. Every block carries a language: ``bash``/``sh`` and
``python`` blocks are commands and run; others (``yaml`` fragments, ``text`` output, ``c``) are not. A command
block that is too long to run here is opted out by the comment ``<!-- docs-test: skip (reason) -->`` on the line
before its fence; the opt-outs are few and each gives a reason.

README's lines that the session runs once anyway (``quadcosim paper``, ``report``, ``evaluate`` and two sweeps:
tests/session_builds.py ``REGENERATED``, README's very commands from the installed wheel, compared with results/ by
test_committed_results) copy what that run wrote, made while the blocks before them run (:func:`_reuse_regenerated`).
The blocks of one Markdown file run in order, in one temporary copy of the working tree (tracked and
untracked-but-not-ignored files, so nothing of the real tree is touched), with the project's venv on PATH:
bash blocks with ``bash -euo pipefail`` in the copy's root, python blocks in one namespace per file (later
blocks use the names of earlier ones, as a reader would in one session).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ["README.md", *sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").glob("*.md"))]
RUN = {"bash": "bash", "sh": "bash", "python": "python"}
SKIP = re.compile(r"<!--\s*docs-test:\s*skip\s*\(([^)]+)\)\s*-->\s*$")
FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[\w+-]*)[^\n]*\n(?P<body>.*?)^(?P=indent)```[ \t]*$", re.S | re.M)
MAX_SKIPS = 6


def blocks(md: str):
    """(line, language, code, skip reason or None) of every fenced block of a Markdown text."""
    out = []
    for m in FENCE.finditer(md):
        line = md.count("\n", 0, m.start()) + 1
        before = md[:m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        skip = SKIP.search(before)
        out.append((line, m.group("lang"), textwrap.dedent(m.group("body")), skip.group(1) if skip else None))
    return out


def test_block_extraction():
    md = ("text\n```bash\necho a\n```\n<!-- docs-test: skip (too long) -->\n```python\nx = 1\n```\n"
          "- item\n  ```bash\n  echo b\n  ```\n```\nout\n```\n")
    assert blocks(md) == [(2, "bash", "echo a\n", None), (6, "python", "x = 1\n", "too long"),
                          (10, "bash", "echo b\n", None), (13, "", "out\n", None)]


def test_every_block_has_a_language_and_the_opt_outs_are_few():
    skips = []
    for doc in DOCS:
        for line, lang, _code, skip in blocks((ROOT / doc).read_text(encoding="utf-8")):
            assert lang, f"{doc}:{line}: a fenced block without a language (bash/python run; text/yaml do not)"
            if skip is not None:
                assert lang in RUN, f"{doc}:{line}: an opt-out on a block that does not run anyway"
                skips.append(f"{doc}:{line}")
    assert 0 < len(skips) <= MAX_SKIPS, skips


def _copy_tree(dest: Path) -> None:
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                         check=True, capture_output=True).stdout.decode()
    for f in filter(None, out.split("\0")):
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)
    (dest / ".venv").symlink_to(ROOT / ".venv")  # scripts/ expect it; never written by the blocks


DRIVER = r'''
import json, subprocess, sys, traceback
ns = {"__name__": "__main__"}
for doc, line, lang, code in json.load(open(sys.argv[1])):
    where = f"{doc}:{line}"
    print(f"== {where} ({lang})", flush=True)
    if lang == "bash":
        if subprocess.run(["bash", "-euo", "pipefail", "-c", code]).returncode:
            sys.exit(f"{where}: the bash block failed")
    else:
        try:
            exec(compile(code, where, "exec"), ns)
        except BaseException:
            traceback.print_exc()
            sys.exit(f"{where}: the python block failed")
'''


def _regenerated_line(line: str) -> str | None:
    """The name (tests/session_builds.py ``REGENERATED``) of the command a bash line runs, if the session runs it."""
    from session_builds import REGENERATED

    command = line.split("#", 1)[0].strip()
    return next((name for name, r in REGENERATED.items() if r.command == command), None)


def _reuse_regenerated(code: str, lang: str, files) -> str:
    """A bash block whose lines of README's commands that the session runs once (``regenerated``,
    tests/session_builds.py: README's very command from the installed wheel, compared byte for byte with
    results/ by test_committed_results) copy what that run wrote instead, once it has finished;
    ``files(name)``: (the file that exists then, the folder it wrote)."""
    from session_builds import REGENERATED

    if lang != "bash":
        return code
    lines = []
    for line in code.splitlines():
        name = _regenerated_line(line)
        if name is not None:
            done, out = files(name)
            folder = REGENERATED[name].out
            line = (f"while [ ! -e {shlex.quote(str(done))} ]; do sleep 0.2; done; mkdir -p {Path(folder).parent} && "
                    f"cp -R {shlex.quote(str(out))} {folder}  # {REGENERATED[name].command}")
        lines.append(line)
    return "\n".join(lines) + "\n"


@pytest.mark.e2e
@pytest.mark.parametrize("doc", DOCS)
def test_command_blocks_run(doc, tmp_path, request):
    from session_builds import REGENERATED, regeneration_files

    runnable = [(doc, line, RUN[lang], code) for line, lang, code, skip in
                blocks((ROOT / doc).read_text(encoding="utf-8")) if lang in RUN and skip is None]
    if not runnable:
        pytest.skip(f"{doc} has no command block")
    needed = {n for _, _, lang, code in runnable if lang == "bash"
              for n in map(_regenerated_line, code.splitlines()) if n is not None}
    if needed:
        factory = request.getfixturevalue("tmp_path_factory")
        runnable = [(d, line, lang, _reuse_regenerated(code, lang, lambda n: regeneration_files(factory, n)))
                    for d, line, lang, code in runnable]
    work = tmp_path / "repo"
    _copy_tree(work)
    (tmp_path / "blocks.json").write_text(json.dumps(runnable))
    (tmp_path / "driver.py").write_text(DRIVER)
    venv_bin = Path(sys.prefix) / "bin"
    env = {k: v for k, v in os.environ.items() if not k.startswith("QUADCOSIM_")}
    env.update(MPLBACKEND="Agg", PYTHONHASHSEED="0", OMP_NUM_THREADS="1",
               PATH=f"{venv_bin}{os.pathsep}{env.get('PATH', '')}")
    before = _digests(work / "results")
    with open(tmp_path / "out.txt", "w+") as out, open(tmp_path / "err.txt", "w+") as err:
        driver = subprocess.Popen([sys.executable, str(tmp_path / "driver.py"), str(tmp_path / "blocks.json")],
                                  cwd=work, env=env, stdout=out, stderr=err, text=True, start_new_session=True)
        try:
            if needed:  # while the blocks run: the session's runs they copy (made here or by another worker)
                request.getfixturevalue("regenerated")(*(n for n in REGENERATED if n in needed))  # longest first
            driver.wait(timeout=1800)
        finally:
            if driver.poll() is None:  # its blocks' processes too (a block may be waiting for a run)
                os.killpg(driver.pid, signal.SIGKILL)
                driver.wait()
        out.seek(0)
        err.seek(0)
        assert driver.returncode == 0, f"{out.read()[-4000:]}\n{err.read()[-4000:]}"
    # the documented commands write under runs/ (or where --out says): the committed results stay as they are
    after = _digests(work / "results")
    assert {f: d for f, d in after.items() if f in before} == before, \
        sorted(f for f in before if after.get(f) != before[f])


def _digests(folder: Path) -> dict:
    import hashlib

    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}
