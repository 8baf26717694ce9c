"""The interop subcommands: export-ssp, run-ssp (master, libcosim, ecos), export-crosscheck, compare.

Each hands the FMUs to other FMI tools or runs them there; the work is done by
:mod:`.ssp_export`, :mod:`.ssp_run`, :mod:`.crosscheck` and :mod:`.compare`, this module only
parses the arguments and prints. ``register(subparsers)`` adds the four parsers.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from fmikit.arguments import real

from ..resources import resolve_input
from .ssp_format import ENGINE_NAMES, SSPError

# (the engines, the export and the comparison are imported by the commands that use them: building the
# command line imports none of the co-simulation, so every quadcosim command starts fast)


# ---------------------------------------------------------------- commands
def _export_ssp(args) -> int:
    from ..safe_yaml import read_yaml
    from ..system import is_system_file
    from .ssp_export import export_ssp

    path = resolve_input(args.scenario)
    if path.is_file() and is_system_file(read_yaml(path)):
        given = [f for f, v in (("--plant-fmu", args.plant_fmu), ("--pd-fmu", args.pd_fmu), ("--fmu", args.fmu),
                                ("--controller", args.controller), ("--policy", args.policy),
                                ("--platforms", args.platforms)) if v is not None]
        if given:
            raise SSPError([f"{', '.join(given)}: a system file names its own FMUs; drop the flag(s)"], str(path))
        from .ssp_system import export_system_ssp

        print(f"wrote {export_system_ssp(path, args.out)}")
        return 0
    out = export_ssp(resolve_input(args.scenario), args.out, plant_fmu=args.plant_fmu, pd_fmu=args.pd_fmu,
                     fmu=args.fmu, controller=args.controller,
                     policy=resolve_input(args.policy) if args.policy else None, platforms=args.platforms)
    print(f"wrote {out}")
    return 0


def _run_ssp(args) -> int:
    from .engines import get_engine
    from .ssp_load import load_ssp
    from .ssp_run import check_step_and_stop

    if args.engine == "list":
        return _list_engines()
    if args.ssp is None:
        raise SSPError(["the SSP package to run (.ssp, folder or SystemStructure.ssd) is missing"], "run-ssp")
    # the flags first (finite, step > 0; what the engine runs), then the stop time against the SSP's start time
    problems = check_step_and_stop(args.step, args.stop, -math.inf, "--step", "--stop")
    engine = get_engine(args.engine)
    options = {"loop": args.loop} if args.loop is not None else {}
    problems += engine.check(args.exchange, **options)
    if problems:
        raise SSPError(problems, "run-ssp")
    why = engine.unavailable()
    if why is not None:
        raise SSPError([why], "run-ssp")
    with load_ssp(args.ssp) as system:
        problems = check_step_and_stop(None, args.stop, system.start_time, "--step", "--stop")
        if problems:
            raise SSPError(problems, "run-ssp")
        res = engine.run(system, step_size=args.step, stop_time=args.stop, exchange=args.exchange, **options)
        units = {f"{c.name}.{v}": getattr(c.variables.get(v), "unit", None) or ""
                 for c in system.components.values() for v in c.variables}
    if args.out:
        res.save(args.out)
    final = {"time": float(res.time[-1]), **_bare_names({k: float(res[k][-1]) for k in res.names})}
    if args.json:
        print(json.dumps(final, indent=1))
    else:
        meta = res.metadata
        loop = f", {meta.get('loop')} loop" if meta.get("loop") else ""
        bare_units = _bare_names({k: units.get(k, "") for k in res.names})
        print(final_table(final, f"{args.ssp} in {engine.name} ({meta['exchange']} exchange{loop})", bare_units))
    return 0


def _list_engines() -> int:
    from .engines import ENGINES

    for e in ENGINES.values():
        ok, why = e.available()
        print(f"{e.name:<9} {'/'.join(e.exchanges):<19} {'available' if ok else 'NOT AVAILABLE: ' + why}\n"
              f"          {e.summary}\n          applies: {e.applies}")
    return 0


def _bare_names(res: dict) -> dict:
    """``component.variable`` keys as the variable names where they are unambiguous."""
    short = [k.rsplit(".", 1)[-1] if k != "time" else k for k in res]
    return {(s if short.count(s) == 1 else k): v for k, s, v in zip(res, short, res.values())}


def final_table(final: dict, title: str, units: dict | None = None) -> str:
    """The final values as a labelled table (time first); ``units`` by signal name (from the modelDescriptions)."""
    units = units or {}
    t = final.get("time")
    lines = [f"{title}: final values" + (f" at t = {t:g} s" if t is not None else ""),
             f"  {'signal':<11} {'value':>16}  unit"]
    for k, v in final.items():
        if k != "time":
            lines.append(f"  {k:<11} {v:>16.9g}  {units.get(k, '')}".rstrip())
    return "\n".join(lines)


def _export_crosscheck(args) -> int:
    from fmikit.out_paths import claim_out_folder

    from .crosscheck import export_crosscheck

    # the artefacts go under OUT/fmus/: a folder holding anything else is not an earlier export
    for d in export_crosscheck(claim_out_folder(args.out, "FMI Cross-Check export", (), ("fmus",)), fmu=args.fmu):
        print(f"wrote {d}")
    return 0


def _compare(args) -> int:
    from ..safe_yaml import read_yaml
    from ..system import is_system_file
    from .compare import compare, compare_system, format_report

    path = resolve_input(args.scenario)
    if path.is_file() and is_system_file(read_yaml(path)):
        if args.plant_fmu or args.pd_fmu:
            raise SSPError(["--plant-fmu/--pd-fmu: a system file names its own FMUs; drop the flag(s)"], str(path))
        report = compare_system(path)
    else:
        report = compare(path, plant_fmu=args.plant_fmu, pd_fmu=args.pd_fmu)
    print(format_report(report))
    if args.json:
        from ..result import atomic_write_text

        atomic_write_text(Path(args.json), json.dumps(report, indent=1) + "\n")
    return 0 if report["ok"] else 1


def register(sub) -> None:
    p = sub.add_parser("export-ssp", help="write a scenario's closed loop (plant + PD FMU) or a system of FMUs as an "
                                          "SSP 1.0 package")
    p.add_argument("scenario", help="scenario YAML (plant fmu, pd controller, constant setpoint, no disturbances) "
                                    "or a system file (kind: system) of FMU components")
    p.add_argument("--out", required=True, help="the .ssp file to write")
    p.add_argument("--plant-fmu", default=None, help="plant FMU to embed (default: the up-to-date build)")
    p.add_argument("--pd-fmu", default=None, help="controller FMU to embed (default: the up-to-date build)")
    p.add_argument("--fmu", choices=("python", "native"), default=None,
                   help="native: the native plant and controller FMUs, a package any FMI host runs without "
                        "Python (default: the scenario's plant.fmu)")
    p.add_argument("--controller", choices=("pd", "policy"), default=None,
                   help="the controller FMU: the PD or a trained policy (default: the scenario's controller)")
    p.add_argument("--policy", default=None, help="with --controller policy: the policy folder (policy.json + "
                                                  "weights.npz; default: the scenario's controller.policy)")
    from fmikit.cross import add_platforms_argument

    add_platforms_argument(p)  # with --fmu native: each component FMU with a binary per platform
    p.set_defaults(func=_export_ssp)

    p = sub.add_parser("run-ssp", help="run any SSP 1.0 package of co-simulation FMUs in one of the engines")
    p.add_argument("ssp", nargs="?", help=".ssp archive, folder or SystemStructure.ssd")
    p.add_argument("--engine", choices=(*ENGINE_NAMES, "list"), default="master",
                   help="the engine (default master); 'list' prints every engine, whether it is available here "
                        "and what it applies by default")
    p.add_argument("--exchange", choices=("gauss-seidel", "jacobi"), default=None,
                   help="exchange order: the master runs both (default gauss-seidel); every other engine is "
                        "jacobi only and refuses gauss-seidel")
    p.add_argument("--loop", choices=("auto", "python"), default=None,
                   help="master only: auto (default) steps an all-native FMU set in the compiled loop, python "
                        "always in the Python loop (the same result bit for bit; QUADCOSIM_LOOP=python too)")
    p.add_argument("--step", type=real(0.0, above=True), default=None, help="communication step (default: from the SSP)")
    p.add_argument("--stop", type=real(), default=None, help="stop time (default: from the SSP)")
    p.add_argument("--out", default=None, help="save the result (result.csv + metadata.json) in this folder")
    p.add_argument("--json", action="store_true",
                   help="print the final values as JSON (the same keys for every engine) instead of a table")
    p.set_defaults(func=_run_ssp)

    p = sub.add_parser("export-crosscheck", help="write FMI Cross-Check artefacts for the plant FMU")
    p.add_argument("--out", required=True, help="folder to write fmus/2.0/cs/<platform>/... into")
    p.add_argument("--fmu", default=None, help="plant FMU (default: the up-to-date build)")
    p.set_defaults(func=_export_crosscheck)

    p = sub.add_parser("compare", help="run a scenario or a system file in the master and, exported as an SSP, in "
                                       "every engine; report the max differences")
    p.add_argument("scenario", help="scenario YAML (exportable to SSP) or a system file (kind: system)")
    p.add_argument("--plant-fmu", default=None)
    p.add_argument("--pd-fmu", default=None)
    p.add_argument("--json", default=None, help="also write the report as JSON")
    p.set_defaults(func=_compare)
