"""``quadcosim report``: every figure and table of the paper, regenerated from the project.

Data flow: the scenarios in ``scenarios/report/`` and ``scenarios/paper/`` (plus the
paper-mode overrides of :mod:`fmu_plant.paper`) -> :mod:`.runs` (the co-simulation master)
-> :mod:`.numbers` (``cosim.metrics``, the linear models of :mod:`analysis.linearize`,
python-control) -> :mod:`.figures` and :mod:`.markdown`. The linear-model curves are computed
from the *recorded* inputs of the runs (:mod:`analysis.compare`). Nothing is hard-coded but
the paper's published numbers, which are quoted for comparison.

Output (``DIR``, default ``runs/report``): ``REPORT.md``, ``values.json`` (every
reproduced number with the published one and the metadata of the run) and the PNG figures.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from cosim.master import default_build_dir
from cosim.result import atomic_write_text, package_versions
from fmikit.errors import SimulationError
from fmikit.locations import RUNS
from fmikit.out_paths import claim_out_folder
from fmu_plant.paper import LINEAR_PAPER, PAPER_MODE, PAPER_MODE_PD

from ..linearize import analytic_linearization
from . import figures, markdown, numbers
from .runs import ROOT, SCENARIO_ROOT, Runs, default_fmu

__all__ = ["DEFAULT_OUT", "ReportContext", "generate_report"]

DEFAULT_OUT = RUNS / "report"  # scripts/main.sh writes the committed results/report with --out
#: the project's errata, linked from REPORT.md
ERRATA_DOC = ROOT / "docs" / "errata.md"
#: the uncommitted log of a report run (time, absolute paths, timings), under the build folder
RUN_LOG = "report-run.json"


@dataclass
class ReportContext:
    """What a report run produced: the values, the figures (name, caption), the runs, timings."""

    out: Path
    fmu_path: Path
    runs: Runs
    values: numbers.Values = field(default_factory=numbers.Values)
    figures: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    run_log: Path | None = None

    @property
    def results(self):
        return self.runs.results


#: the timed steps of a report, in order (its progress lines count them)
STEPS = ("build_fmu", "parameters", "linear_model", "open_loop", "linear_failure", "closed_loop_linear",
         "closed_loop_runs", "closed_loop_tables", "recovery")


class _Timings(dict):
    """The timings dict, which also prints a progress line as each step ends (``say``: None prints nothing)."""

    def __init__(self, say=None):
        super().__init__()
        self.say = say

    def __setitem__(self, name, seconds):
        super().__setitem__(name, seconds)
        if self.say is not None and name in STEPS:
            self.say(f"report: {name} done ({STEPS.index(name) + 1}/{len(STEPS)}, {seconds:.1f} s)")


def _timed(timings, name, fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    timings[name] = time.perf_counter() - t0
    return out


def _sections(ctx: ReportContext):
    """Run every section in order; return the REPORT.md sections (the summary first)."""
    v, runs, t = ctx.values, ctx.runs, ctx.timings
    params = _timed(t, "parameters", numbers.parameters, v)
    lin = _timed(t, "linear_model", numbers.linear_model, v, ctx.fmu_path)
    model = lin["model"]
    model_state = analytic_linearization(model.params, outputs="state")
    ol = _timed(t, "open_loop", numbers.open_loop, v, runs, model)
    ctx.figures += figures.save(ctx.out, figures.open_loop(ol))
    fail = _timed(t, "linear_failure", numbers.linear_failure, v, runs, model_state)
    ctx.figures += figures.save(ctx.out, figures.linear_failure(fail))
    cll = _timed(t, "closed_loop_linear", numbers.closed_loop_linear, v, runs, model)
    ctx.figures += figures.save(ctx.out, figures.closed_loop(_timed(t, "closed_loop_runs", numbers.closed_loop_curves,
                                                                    runs)))
    clr = _timed(t, "closed_loop_tables", numbers.closed_loop_runs, v, runs, cll["corrected"])
    rec = _timed(t, "recovery", numbers.recovery, v, runs)
    ctx.figures += figures.save(ctx.out, figures.recovery(rec))
    items = sorted(markdown.errata_items(v, ol, cll, clr), key=lambda e: e[0])
    return [markdown.summary(v, numbers.summary()), markdown.parameters(params), markdown.linear_model(lin),
            markdown.open_loop(ol), markdown.linear_failure(fail), markdown.closed_loop_linear(cll),
            markdown.closed_loop_runs(clr), markdown.recovery(rec), markdown.errata(items, errata_link(ctx.out))]


def generate_report(out=DEFAULT_OUT, fmu_path=None, progress=None) -> ReportContext:
    """Run every report scenario and write DIR/REPORT.md, DIR/values.json and the figures (``progress``: a
    function given one line as each of the :data:`STEPS` ends)."""
    # only an earlier report's folder is written into; a killed report leaves figures before values.json
    out = claim_out_folder(out, "report", ("values.json",), ("fig_*.png",))
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    timings = _Timings(progress)
    fmu = Path(fmu_path) if fmu_path else _timed(timings, "build_fmu", default_fmu)
    ctx = ReportContext(out=out, fmu_path=Path(fmu), runs=Runs(fmu), timings=timings)
    try:
        md = _sections(ctx)
    except SimulationError as e:
        raise SimulationError(f"report: a run failed: {e}", time=e.time, signal=e.signal) from e
    ctx.timings["total"] = time.perf_counter() - t_start
    _write(ctx, md)
    return ctx


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def errata_link(out):
    """docs/errata.md relative to a report folder inside the project (../../docs/errata.md from
    results/report); from a folder outside it, the project-relative path (no absolute path)."""
    out = Path(out).resolve()
    try:
        out.relative_to(ROOT)
    except ValueError:
        return ERRATA_DOC.relative_to(ROOT).as_posix()
    return Path(os.path.relpath(ERRATA_DOC, out)).as_posix()


def _write_run_log(ctx: ReportContext):
    """Where, when and how long: kept out of the committed results (build/report-run.json)."""
    log = {"generated_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
           "out": str(Path(ctx.out).resolve()), "fmu": str(Path(ctx.fmu_path).resolve()),
           "scenario_dir": str(SCENARIO_ROOT), "timings_s": {k: round(v, 3) for k, v in ctx.timings.items()}}
    path = default_build_dir() / RUN_LOG
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, json.dumps(log, indent=2) + "\n")
    except OSError:
        return None  # a read-only build folder costs the log only
    ctx.run_log = path
    return path


def _write(ctx: ReportContext, md):
    from fmu_plant.build import sha256

    # only what the inputs determine: no absolute paths, no wall-clock times (those go to the run log)
    meta = {
        "fmu": ctx.fmu_path.name, "fmu_sha256": sha256(ctx.fmu_path),
        "versions": package_versions(), "scenario_dir": SCENARIO_ROOT.name,
        "paper_mode_overrides": {**PAPER_MODE, **PAPER_MODE_PD, "linear plants": LINEAR_PAPER},
        "runs": len(ctx.runs),
    }
    head = markdown.head(meta, errata_link(ctx.out))
    text = "\n".join([head, *md, "## Figures\n", markdown.figure_list(ctx.figures), ""])
    atomic_write_text(ctx.out / "values.json",
                      json.dumps({"metadata": meta, "values": _jsonable(ctx.values)}, indent=2, sort_keys=True) + "\n")
    atomic_write_text(ctx.out / "REPORT.md", text)  # last: its presence marks a complete report
    for name in ("values.json", "REPORT.md"):
        os.chmod(ctx.out / name, 0o644)
    _write_run_log(ctx)
