"""Every command block of README.md and docs/*.md runs as written (docs/decisions.md, "The newcomer's path": examples cannot drift).

The fenced blocks are extracted from the Markdown. Every block carries a language: ``bash``/``sh`` and
``python`` blocks are commands and run; others (``yaml`` fragments, ``text`` output, ``c``) are not. A command
block that is too long to run here is opted out by the comment ``<!-- docs-test: skip (reason) -->`` on the line
before its fence; the opt-outs are few and each gives a reason.

README's lines that the session runs once anyway (``quadcosim paper``, ``report``, ``evaluate`` and two sweeps:
tests/session_builds.py ``REGENERATED``, README's very commands from the installed wheel, compared with results/ by
test_committed_results) copy what that run wrote, made while the blocks before them run (:func:`_reuse_regenerated`).
The blocks of one Markdown file that need each other (:func:`work_units`: a path one makes and another names, a
name one python block binds and a later one reads) run in order, in one temporary copy of the working tree
(tracked and untracked-but-not-ignored files, so nothing of the real tree is touched), with the project's venv
on PATH: bash blocks with ``bash -euo pipefail`` in the copy's root, python blocks in one namespace (later
blocks use the names of earlier ones, as a reader would in one session); each such group is a test of its own,
so that the groups of a long file such as README's run on both pytest-xdist workers at once.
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


def _tree_files() -> list[str]:
    """The tracked and untracked-but-not-ignored files of the checkout (what the blocks' copy holds)."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                         check=True, capture_output=True).stdout.decode()
    return [f for f in out.split("\0") if f and (ROOT / f).is_file()]


def _copy_tree(dest: Path) -> None:
    for f in _tree_files():
        (dest / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, dest / f)
    (dest / ".venv").symlink_to(ROOT / ".venv")  # scripts/ expect it; never written by the blocks


#: a path a block names: with a slash, or a file name with an extension of files (``step_xy.ssp``, ``flight.gif``;
#: not ``plant.x``, an FMU variable)
_EXTENSIONS = ("csv|ssp|fmu|json|jsonl|md|png|gif|svg|html|txt|yaml|yml|zip|so|dll|dylib|c|h|opt|ssv|ssd|xml|npz|"
               "npy|parquet|whl|gz|sh|py|log|mp4|zarr")
_PATH = re.compile(rf"(?<![\w.:/-])(/?(?:[\w.-]+/)+[\w.-]*|[\w-]+(?:\.[\w-]+)*\.(?:{_EXTENSIONS}))(?![\w.-])")
#: in a bash block, what an output option, ``cd`` or ``mkdir`` names is a path too (``--out xc``)
_BASH_PATH = re.compile(r"(?:--[\w-]*out[\w-]*|-o)[ =]([^\s;&|]+)|\b(?:cd|mkdir(?: -p)?)\s+([^\s;&|]+)")
_STRING = re.compile(r"'([^'\n]*)'|\"([^\"\n]*)\"")


def _made_paths(lang: str, code: str, tree: set[str]) -> set[str]:
    """What a block names that the checkout does not hold (what blocks make and later blocks read): each path
    named (in a python block, in its string literals) cut one component after its first one missing from
    ``tree`` (files and folders of the checkout): ``runs/paper/summary.md`` -> ``runs/paper``; the output
    folders of its lines that the session runs too (``REGENERATED``)."""
    from session_builds import REGENERATED

    text = code if lang != "python" else "\n".join(a or b for a, b in _STRING.findall(code))
    made = set()
    tokens = _PATH.findall(text) + ([a or b for a, b in _BASH_PATH.findall(code)] if lang == "bash" else [])
    for token in tokens:
        # ``../build/x.fmu`` after a ``cd``: taken as ``build/x.fmu`` (the folder a block went into is not known)
        parts = [p for p in token.split("/") if p and p != "."]
        while parts and parts[0] == "..":
            parts.pop(0)
        k = next((i for i in range(1, len(parts) + 1) if "/".join(parts[:i]) not in tree), None)
        if k is not None and not re.fullmatch(r"[\d.e+-]+", token):
            made.add(("/" if token.startswith("/") else "") + "/".join(parts[:k + 1]))
    made.discard("")
    if lang == "bash":
        made |= {REGENERATED[n].out for n in map(_regenerated_line, code.splitlines()) if n is not None}
    return made


def _python_names(code: str) -> tuple[set[str], set[str]]:
    """(names a python block binds, names it reads without binding them): a later block reading a name an
    earlier one binds needs it (the blocks of a file share one namespace, as in a reader's session)."""
    import ast

    bound, read = set(), set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Name):
            (read if isinstance(node.ctx, ast.Load) else bound).add(node.id)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            bound.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            bound.update((a.asname or a.name).split(".")[0] for a in node.names)
    return bound, read - bound


def work_units(doc: str, runnable) -> list[list]:
    """The runnable blocks of ``doc`` ((doc, line, lang, code), in order) as groups that run apart, each in
    its own copy of the tree: blocks naming the same path that the checkout does not hold (one is, or is
    inside, the other, or of the same name: what one block writes and another reads, :func:`_made_paths`) go
    together, and so does
    a python block reading a name that an earlier one binds (:func:`_python_names`), in the file's order. A
    block that needs another one's work without naming it fails on its own (no such file, a NameError); it
    is never quietly run without it."""
    tree = set()
    for f in _tree_files():
        parts = f.split("/")
        tree.update("/".join(parts[:i]) for i in range(1, len(parts) + 1))
    made = [_made_paths(lang, code, tree) for _, _, lang, code in runnable]
    names = [_python_names(code) if lang == "python" else (set(), set()) for _, _, lang, code in runnable]
    group = list(range(len(runnable)))

    def root(i):
        while group[i] != i:
            i = group[i]
        return i

    def related(a, b):  # the same, one inside the other, or the same name (``x.fmu`` in a folder a block went to)
        return a == b or a.startswith(b + "/") or b.startswith(a + "/") or a.rsplit("/", 1)[-1] == b.rsplit("/", 1)[-1]

    for j in range(len(runnable)):
        for i in range(j):
            if names[i][0] & names[j][1] or any(related(a, b) for a in made[i] for b in made[j]):
                group[root(j)] = root(i)
    units: dict[int, list] = {}
    for i, block in enumerate(runnable):
        units.setdefault(root(i), []).append(block)
    return list(units.values())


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


def _runnable(doc: str) -> list:
    """(doc, line, language to run it with, code) of the blocks of ``doc`` that run, in order."""
    return [(doc, line, RUN[lang], code) for line, lang, code, skip in
            blocks((ROOT / doc).read_text(encoding="utf-8")) if lang in RUN and skip is None]


def _units() -> list:
    """The parameters of :func:`test_command_blocks_run`: ``DOC:LINE`` (the first block of a work unit of
    :func:`work_units`), or ``DOC`` for a file without a command block (skipped, with the reason). A file's
    units that copy the session's regenerations come first, the one needing the longest first
    (tests/session_builds.py ``REGENERATED`` is longest first): they are the longest units, and the
    regenerations they start are what the others wait for."""
    from session_builds import REGENERATED

    order = list(REGENERATED)

    def longest_needed(unit):
        needed = {n for _, _, lang, code in unit if lang == "bash" for n in map(_regenerated_line, code.splitlines())
                  if n is not None}
        return min((order.index(n) for n in needed), default=len(order))

    params = []
    for doc in DOCS:
        units = sorted(work_units(doc, _runnable(doc)), key=longest_needed)
        params += [pytest.param(unit, id=f"{doc}:{unit[0][1]}") for unit in units] or [pytest.param(doc, id=doc)]
    return params


def test_the_blocks_that_share_a_path_or_a_name_run_together():
    md = ("```bash\nquadcosim run a.yaml --out runs/a\n```\n```bash\nquadcosim export-ssp s.yaml --out x.ssp\n```\n"
          "```python\nimport numpy as np\nv = np.ones(2)\n```\n```bash\nquadcosim animate runs/a/b --out f.gif\n```\n"
          "```python\nprint(v.sum())\n```\n```python\nimport json\nprint(json.dumps(1))\n```\n"
          "```bash\nquadcosim run-ssp x.ssp  # scenarios/paper/step_xy.yaml is the checkout's own\n```\n")
    runnable = [("d.md", line, RUN[lang], code) for line, lang, code, _ in blocks(md)]
    assert [[b[1] for b in unit] for unit in work_units("d.md", runnable)] == [[1, 11], [4, 21], [7, 14], [17]]
    # an output option's folder, a path from a folder a block went into, the same file name elsewhere
    md = ("```bash\nquadcosim export-crosscheck --out xc\n```\n```bash\nquadcosim build-fmu --out build/n.fmu\n```\n"
          "```bash\ncd xc/fmus && ls\n```\n```bash\nmkdir -p w && cd w && unzip ../build/n.fmu\n```\n"
          "```bash\nquadcosim check n.fmu\n```\n")
    runnable = [("d.md", line, RUN[lang], code) for line, lang, code, _ in blocks(md)]
    assert [[b[1] for b in unit] for unit in work_units("d.md", runnable)] == [[1, 7], [4, 10, 13]]


@pytest.mark.e2e
@pytest.mark.parametrize("unit", _units())
def test_command_blocks_run(unit, tmp_path, request):
    """The blocks of a work unit (:func:`work_units`: the blocks that need each other) run in order."""
    from session_builds import REGENERATED, regeneration_files

    if isinstance(unit, str):
        pytest.skip(f"{unit} has no command block")
    runnable = unit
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
