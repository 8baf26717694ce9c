"""Multi-platform build of the four native FMUs (docs/decisions.md, "Native FMUs for other platforms"): plant FMI 2.0, plant FMI 3.0, PD controller, policy,
each with ``--platforms all`` (linux64 with the host cc; win64, darwin64, aarch64-linux, aarch64-darwin with
zig), warm: zig caches its libc per target, so a first round (not timed) fills the cache.

Prints, for the timed round: the whole build of the four FMUs (target: at most 60 s), the same four built
host-only side by side (the ratio is the cost of the other platforms), the compile time of the plant's
sources per target, and the bytes of each platform's binary in each FMU.

    python benchmarks/cross_build.py [--rounds 2] [--policy results/ppo/robust/policy]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def build_all(out: Path, policy: Path, platforms) -> dict[str, Path]:
    from controllers.native_build import build_native_pd_fmu
    from controllers.policy_fmu import export_policy_fmu
    from fmu_plant.native_build import build_native_fmu
    from fmu_plant.native_fmi3 import build_native_fmi3_fmu

    out.mkdir(parents=True, exist_ok=True)
    return {"plant FMI 2.0": build_native_fmu(out / "PlanarQuadrotorNative.fmu", platforms=platforms),
            "plant FMI 3.0": build_native_fmi3_fmu(out / "PlanarQuadrotorNative3.fmu", platforms=platforms),
            "PD controller": build_native_pd_fmu(out / "PDControllerNative.fmu", platforms=platforms),
            "policy": export_policy_fmu(policy, out / "Policy.fmu", platforms=platforms)}


def per_target(work: Path) -> dict[str, float]:
    """Seconds to compile the plant's FMI 2.0 sources for each platform, one after the other."""
    from fmikit.cross import ALL, TARGETS, compile_for
    from fmu_plant.native_build import C_SOURCES, CFLAGS, native_sources, python_model_description

    _, sources, _ = native_sources(python_model_description())
    src = work / "sources"
    src.mkdir(parents=True, exist_ok=True)
    for name, data in sources.items():
        (src / name).write_bytes(data)
    times = {}
    for p in ALL:
        t0 = time.perf_counter()
        compile_for(p, src, C_SOURCES, work / p / ("P" + TARGETS[p].suffix), CFLAGS)
        times[p] = time.perf_counter() - t0
    return times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=2, help="timed rounds after the warm-up (best is reported)")
    ap.add_argument("--policy", type=Path, default=ROOT / "results" / "ppo" / "robust" / "policy")
    args = ap.parse_args(argv)
    from fmikit.cross import ALL

    with tempfile.TemporaryDirectory(prefix="quadcosim_cross_bench_") as td:
        td = Path(td)
        print("warm-up (fills zig's libc cache per target) ...", flush=True)
        build_all(td / "warm", args.policy, ALL)
        best_all = best_host = float("inf")
        for r in range(args.rounds):
            t0 = time.perf_counter()
            fmus = build_all(td / f"all{r}", args.policy, ALL)
            best_all = min(best_all, time.perf_counter() - t0)
            t0 = time.perf_counter()
            build_all(td / f"host{r}", args.policy, None)
            best_host = min(best_host, time.perf_counter() - t0)
        targets = per_target(td / "targets")
        print(f"load average {os.getloadavg()[0]:.1f} (2 cores)")
        print(f"four native FMUs, --platforms all: {best_all:6.1f} s  (target <= 60 s: "
              f"{'met' if best_all <= 60 else 'NOT met'})")
        print(f"four native FMUs, host only:       {best_host:6.1f} s  (all / host-only = {best_all / best_host:.2f}x)")
        print("compile of the plant's sources per target (one after the other):")
        for p, s in targets.items():
            print(f"  {p:15s} {s:6.2f} s")
        print("bytes per platform (binary inside the FMU) and FMU size:")
        for what, path in fmus.items():
            with zipfile.ZipFile(path) as z:
                sizes = {n.split("/")[1]: z.getinfo(n).file_size for n in z.namelist() if n.startswith("binaries/")}
            print(f"  {what:14s} {path.stat().st_size:8d} B FMU; " +
                  ", ".join(f"{k} {v}" for k, v in sizes.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
