"""``quadcosim report [--out DIR] [--fmu PATH]``."""

from __future__ import annotations

import sys


def _report(args) -> int:
    from fmikit.out_paths import check_out_folder

    from .report import DEFAULT_OUT, generate_report

    def say(line):  # progress on stderr as each step ends (the summary goes to stdout at the end)
        print(line, file=sys.stderr, flush=True)

    ctx = generate_report(check_out_folder(args.out or DEFAULT_OUT), fmu_path=args.fmu,
                          progress=None if args.quiet else say)
    if not args.quiet:
        print(f"wrote {ctx.out / 'REPORT.md'}, values.json and {len(ctx.figures)} figures "
              f"({len(ctx.results)} co-simulation runs)")
        for name, seconds in ctx.timings.items():
            print(f"  {name:<20} {seconds:7.2f} s")
        if ctx.run_log is not None:
            print(f"run log (time, paths, timings): {ctx.run_log}")
    return 0


def register(sub):
    p = sub.add_parser("report", help="regenerate every figure and table of the paper (REPORT.md)")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/report/)")
    p.add_argument("--fmu", metavar="PATH", help="plant FMU to use (default: build/, rebuilt if stale)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=_report)
