"""The engine's subcommands: ``quadcosim run``, ``quadcosim check`` and ``quadcosim paper``.

* ``quadcosim run SCENARIO.yaml [--out DIR]``: run one scenario; print its metrics table;
  write DIR (default runs/<scenario name>/): result.csv, metrics.json, plot.png and
  metadata.json (written last; see :mod:`cosim.result`); runs/ is relative to the
  current folder. A SCENARIO path ``scenarios/...`` that does not exist there is read from the
  shipped scenarios (:mod:`cosim.resources`). ``--all FOLDER`` runs every
  ``*.yaml`` in FOLDER (not its sub-folders) with a progress bar (results under DIR/<scenario name>/).
  DIR is replaced atomically and only if it holds nothing but an earlier result (foreign files: exit 2).
  Ctrl-C stops between two steps: exit 130, DIR unchanged, the partial result (marked incomplete, no
  plot) in ``DIR.interrupted-<UTC time>`` beside it, named on stderr.
* ``quadcosim check SCENARIO.yaml...``: validate only; every problem of every file.
* ``quadcosim paper [--out DIR]``: run every scenario of scenarios/paper/, write each
  result and a summary comparing the paper-mode numbers with the paper's tables
  (:data:`fmu_plant.paper.PUBLISHED`, scenarios :data:`fmu_plant.paper.TABLE_SCENARIOS`).

:func:`register` declares them to the console entry point, :mod:`quadcosim.cli`.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from fmikit.errors import QuadcosimError, ScenarioError, SimulationError
from fmikit.locations import RUNS
from fmikit.out_paths import check_out_folder, claim_out_folder
from fmu_plant.paper import PUBLISHED, TABLE_SCENARIOS

from .metrics import compute_metrics, metrics_table
from .resources import resolve_input, scenario_root
from .result import atomic_write_text, check_result_folder

SCENARIO_DIR = scenario_root()  # the checkout's scenarios/ or the wheel's copy (cosim.resources)
PAPER_DIR = SCENARIO_DIR / "paper"


def save_run(result, metrics: dict, out_dir, plot: bool = True) -> Path:
    """Write a run's folder atomically (metadata.json last)."""
    artifacts = {"metrics.json": lambda p: p.write_text(json.dumps(metrics, indent=2), encoding="utf-8")}
    if plot:
        from .viz.plotting import plot_result

        artifacts["plot.png"] = lambda p: plot_result(result, p)
    return result.save(out_dir, artifacts)


def interrupted_folder(out: Path) -> Path:
    """Where an interrupted run's partial result goes: ``<out>.interrupted-<UTC time>`` beside ``out``."""
    out = Path(out)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    where = out.parent / f"{out.name}.interrupted-{stamp}"
    n = 2
    while where.exists() or where.is_symlink():
        where = out.parent / f"{out.name}.interrupted-{stamp}-{n}"
        n += 1
    return where


def load_any(path):
    """A scenario file or a system file (``kind: system``, :mod:`cosim.system`), loaded and validated:
    a :class:`~cosim.scenario.Scenario` or a :class:`~cosim.system.loader.SystemScenario`."""
    from .safe_yaml import read_yaml
    from .scenario import load_scenario
    from .system.loader import is_system_file, load_system

    path = resolve_input(path)
    if path.is_file() and is_system_file(read_yaml(path)):
        return load_system(path)
    return load_scenario(path)


def _is_system(sc) -> bool:
    return type(sc).__name__ == "SystemScenario"


def run_one(path, out_dir=None, plot=True, fmu_path=None, quiet=False):
    """Run one scenario file (or system file, :mod:`cosim.system`) and save it; return (result, metrics, folder).

    A failed simulation still saves what was recorded, marked incomplete, then re-raises. Ctrl-C
    (:class:`~cosim.master.RunInterrupted`) saves the partial result marked incomplete in a new
    folder beside the output (:func:`interrupted_folder`, without a plot: quick), leaves the output
    folder as it was and re-raises (exit 130). Foreign files in the output folder are refused before
    the run.
    """
    from .master import RunInterrupted, run_scenario

    sc = load_any(path)
    out = check_out_folder(Path(out_dir) if out_dir is not None else RUNS / sc.name)
    check_result_folder(out)  # foreign files at --out: said before the run, not after it
    metrics_of, run = compute_metrics, lambda: run_scenario(sc, fmu_path=fmu_path)
    if _is_system(sc):
        from .metrics import system_metrics
        from .system.run import run_system

        if fmu_path is not None:
            raise ScenarioError(["--fmu: a system file names its FMUs itself (components.NAME.fmu)"], sc.source)
        metrics_of, run = (lambda r, s: system_metrics(r, s.system)), (lambda: run_system(sc))
    try:
        result = run()
    except RunInterrupted as e:  # Ctrl-C: the partial result goes to a new folder, the older one stays
        partial = e.result
        if partial is not None and len(partial) == 0:  # before the first step: nothing to keep
            print(f"interrupted before the first step: nothing was recorded; {out} is unchanged", file=sys.stderr)
        elif partial is not None:
            where = interrupted_folder(out)
            save_run(partial, metrics_of(partial, sc), where, plot=False)
            what = "the whole result (Ctrl-C came after the last step)" if partial.complete else \
                "the partial result (incomplete)"
            print(f"interrupted at t = {e.time:.6g} s: {what} is in {where}; {out} is unchanged", file=sys.stderr)
        raise
    except SimulationError as e:
        partial = getattr(e, "result", None)
        if partial is not None:
            save_run(partial, metrics_of(partial, sc), out, plot=plot)
            print(f"partial result (incomplete) written to {out}", file=sys.stderr)
        raise
    metrics = metrics_of(result, sc)
    save_run(result, metrics, out, plot=plot)
    if not quiet:
        what = (f"system of {len(sc.system.components)} components, {sc.system.exchange}" if _is_system(sc) else
                f"{'linear' if sc.plant.kind == 'linear' else sc.plant.fmu + ' FMU'} plant")
        print(f"{sc.name}: {result.metadata['steps']} steps in {result.metadata['wall_time_s']:.3f} s "
              f"({what}) -> {out}")
        print(metrics_table(metrics))
        print(f"to look at it: quadcosim view {out}")
    for w in result.metadata.get("warnings", ()):  # (Block.run_warnings) the last lines, even with quiet
        print(f"{sc.name}: warning: {w}", file=sys.stderr)
    return result, metrics, out


def _scenario_files(folder: Path) -> list[Path]:
    files = sorted(p for p in folder.glob("*.yaml") if p.is_file())
    if not files:
        raise ScenarioError([f"no *.yaml scenario files under {folder}"])
    return files


def _cmd_run(args) -> int:
    if args.all is not None:
        if args.scenario is not None:
            raise ScenarioError(["give either SCENARIO.yaml or --all FOLDER, not both"])
        from .progress import progress

        files = _scenario_files(resolve_input(args.all))
        base = check_out_folder(Path(args.out) if args.out else RUNS)
        failures = []
        bar = progress(files, unit="scenario", file=sys.stderr)
        for f in bar:
            bar.set_description(f.stem)
            try:
                name = load_any(f).name
                run_one(f, base / name, plot=not args.no_plot, fmu_path=args.fmu, quiet=True)
            except QuadcosimError as e:
                failures.append((f, e))
        for f, e in failures:
            print(f"{f}: error: {e}", file=sys.stderr)
        print(f"{len(files) - len(failures)} of {len(files)} scenarios ran; results under {base}")
        return 1 if failures else 0
    if args.scenario is None:
        raise ScenarioError(["give SCENARIO.yaml or --all FOLDER"])
    run_one(args.scenario, args.out, plot=not args.no_plot, fmu_path=args.fmu)
    return 0


def _cmd_check(args) -> int:
    bad = 0
    files = []
    for f in map(resolve_input, args.scenarios):
        files += _scenario_files(f) if f.is_dir() else [f]
    for f in files:
        try:
            sc = load_any(f)
        except ScenarioError as e:
            bad += 1
            print(f"{f}: INVALID\n" + "\n".join(f"  - {p}" for p in e.problems), file=sys.stderr)
        else:
            if _is_system(sc):
                s = sc.system
                print(f"{f}: ok ({sc.name}: system of {len(s.components)} components, {len(s.connections)} "
                      f"connections, {s.n_steps} steps of {s.step:g} s, {s.exchange} in the order "
                      f"{', '.join(s.order)})")
                continue
            print(f"{f}: ok ({sc.name}: {sc.n_steps} steps of {sc.communication_step:g} s, "
                  f"{sc.controller.type} controller, {sc.plant.kind} plant)")
    return 1 if bad else 0


def paper_summary(metrics_by_name: dict) -> list[dict]:
    """Rows comparing the paper-mode metrics with the paper's tables, and the accurate mode beside them."""
    rows = []
    for (plant, axis), (name, accurate) in TABLE_SCENARIOS.items():
        published = PUBLISHED[(plant, axis)]
        os_paper, rise_paper = published["overshoot"], published["rise_time_paper"]
        m = metrics_by_name.get(name, {}).get(axis, {})
        a = metrics_by_name.get(accurate, {}).get(axis, {})
        rows.append({"scenario": name, "axis": axis, "published_overshoot": os_paper,
                     "overshoot": m.get("overshoot"), "published_rise_time_paper": rise_paper,
                     "rise_time_paper": m.get("rise_time_paper"), "rise_time_10_90": m.get("rise_time_10_90"),
                     "settling_time_2pct": m.get("settling_time_2pct"), "accurate_scenario": accurate,
                     "accurate_overshoot": a.get("overshoot"), "accurate_rise_time_10_90": a.get("rise_time_10_90"),
                     "accurate_settling_time_2pct": a.get("settling_time_2pct")})
    return rows


def _fmt(v, fmt):
    return f"{v:{fmt}}" if isinstance(v, (int, float)) else "-"


def paper_markdown(rows) -> str:
    """The comparison as a Markdown table."""
    md = ["Paper mode (explicit Euler, 1 ms, g = 9.81, first step with zero input) against the published tables, "
          "and accurate mode (RK4, g = 9.8, PD sampled at 1 ms) beside it. Rise times in seconds (docs/errata.md, item 6); "
          "'paper def.' is the paper's own rise-time definition, t(0.95) - t(0.15).", "",
          "| paper-mode scenario | axis | overshoot % published | overshoot % | rise s (paper def.) published "
          "| rise s (paper def.) | rise 10-90 % s | settle 2 % s | accurate scenario | overshoot % | rise 10-90 % s "
          "| settle 2 % s |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['scenario']} | {r['axis']} | {r['published_overshoot']:.2f} | {_fmt(r['overshoot'], '.2f')} "
                  f"| {r['published_rise_time_paper']:.3f} | {_fmt(r['rise_time_paper'], '.3f')} "
                  f"| {_fmt(r['rise_time_10_90'], '.3f')} | {_fmt(r['settling_time_2pct'], '.3f')} "
                  f"| {r['accurate_scenario']} | {_fmt(r['accurate_overshoot'], '.2f')} "
                  f"| {_fmt(r['accurate_rise_time_10_90'], '.3f')} | {_fmt(r['accurate_settling_time_2pct'], '.3f')} |")
    return "\n".join(md) + "\n"


def run_paper(out_dir=None, plot=True, quiet=False) -> dict:
    """Run every scenario of scenarios/paper/; write their folders and summary.json/summary.md."""
    # only an earlier paper run's folder is written into (a killed one leaves its scenarios' result folders)
    stems = [f.stem for f in _scenario_files(PAPER_DIR)]
    out = claim_out_folder(Path(out_dir) if out_dir is not None else RUNS / "paper", "paper run", ("summary.json",),
                           [f"{s}{tail}" for s in stems for tail in ("", ".tmp-*", ".old-*")])
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    metrics_by_name = {}
    sim_wall = 0.0
    files = _scenario_files(PAPER_DIR)
    from .progress import progress

    # progress on stderr (a bar on a terminal, a line per ~10 % in a log); the summary goes to stdout at the end
    bar = progress(total=len(files), desc="paper", unit="scenario") if not quiet else None
    for f in files:
        result, metrics, _ = run_one(f, out / f.stem, plot=plot, quiet=True)
        metrics_by_name[f.stem] = metrics
        sim_wall += result.metadata["wall_time_s"]
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    rows = paper_summary(metrics_by_name)
    summary = {"paper_tables": rows, "metrics": metrics_by_name, "simulation_wall_time_s": sim_wall,
               "total_wall_time_s": time.perf_counter() - t0}
    # the committed summary holds only what the scenarios determine: the wall times stay in the returned dict
    committed = {k: v for k, v in summary.items() if not k.endswith("wall_time_s")}
    atomic_write_text(out / "summary.json", json.dumps(committed, indent=2))
    md = paper_markdown(rows)
    atomic_write_text(out / "summary.md", md)
    if not quiet:
        print(md, end="")
        print(f"{len(metrics_by_name)} paper scenarios: simulation {sim_wall:.2f} s, total "
              f"{summary['total_wall_time_s']:.2f} s; results under {out}")
    return summary


def _cmd_paper(args) -> int:
    run_paper(args.out, plot=not args.no_plot)
    return 0


def register(sub) -> None:
    p = sub.add_parser("run", help="run a scenario (co-simulation of the plant FMU with controller blocks)",
                       description="Run a YAML scenario and write result.csv, metrics.json, plot.png and "
                                   "metadata.json to DIR (default runs/<scenario name>/).")
    p.add_argument("scenario", nargs="?", help="scenario YAML file")
    p.add_argument("--all", metavar="FOLDER", help="run every *.yaml scenario in FOLDER (not its sub-folders)")
    p.add_argument("--out", metavar="DIR", help="output folder (with --all: the parent of the result folders)")
    p.add_argument("--fmu", metavar="PATH", help="use this plant FMU instead of the project's build")
    p.add_argument("--no-plot", action="store_true", help="do not draw plot.png")
    p.set_defaults(func=_cmd_run)

    c = sub.add_parser("check", help="validate scenario files without running them")
    c.add_argument("scenarios", nargs="+", metavar="SCENARIO.yaml", help="scenario files or folders of them")
    c.set_defaults(func=_cmd_check)

    q = sub.add_parser("paper", help="run the paper's scenarios and compare with its tables")
    q.add_argument("--out", metavar="DIR", help="output folder (default runs/paper/)")
    q.add_argument("--no-plot", action="store_true", help="do not draw the plots")
    q.set_defaults(func=_cmd_paper)
