"""Time `quadcosim report` per section (prints; no assertion). Target: under 60 s in total.

    python benchmarks/report_time.py [--fmu PATH]
"""

from __future__ import annotations

import argparse
import tempfile
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", help="plant FMU (default: build/, rebuilt if stale)")
    args = ap.parse_args(argv)
    from analysis.report import generate_report

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="quadcosim_report_") as out:
        ctx = generate_report(out, fmu_path=args.fmu)
    wall = time.perf_counter() - t0
    print(f"quadcosim report: {len(ctx.results)} co-simulation runs, {len(ctx.figures)} figures")
    for name, seconds in ctx.timings.items():
        if name != "total":
            print(f"  {name:<20} {seconds:7.2f} s")
    print(f"  {'total (sections)':<20} {ctx.timings['total']:7.2f} s")
    print(f"  {'wall incl. imports':<20} {wall:7.2f} s   (target < 60 s)")


if __name__ == "__main__":
    main()
