"""Start-up cost of the command line: whole-process wall times, measured side by side in one run.

Cases (each a fresh process, interleaved and repeated; the best repetition of each is reported):
  python          ``python -c pass``: the interpreter alone, the floor under every Python command
  --version       ``quadcosim --version``
  --help          ``quadcosim --help``
  run-ssp         ``quadcosim run-ssp step_xy_native.ssp``: the all-native step_xy package (plant and PD as
                  native FMUs) run to its end by the project's master (compiled loop), table printed
  ecos CLI        ecospy's ``ecos simulate`` of the very same package (``--parameterSet default``, 10 s of
                  1 ms steps), the C++ engine's whole process

Targets (docs/decisions.md, "Start-up and sweep overhead"): ``--help`` and ``--version`` under 0.3 s, the
whole ``run-ssp`` under 1 s, on a quiet machine; the ratios to ``python`` and to the ecos CLI are printed so
that a loaded machine's figures can still be compared. Print the load average beside the figures.

    python benchmarks/startup.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _quadcosim() -> list[str]:
    exe = shutil.which("quadcosim")
    return [exe] if exe else [sys.executable, "-m", "quadcosim"]


def _timed(cmd, cwd, env) -> float:
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))}: exit {p.returncode}\n{p.stderr[-2000:]}")
    return dt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="repetitions of every case (best is reported)")
    args = ap.parse_args(argv)
    env = {**os.environ, "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"}
    q = _quadcosim()
    with tempfile.TemporaryDirectory(prefix="quadcosim_startup_") as td:
        work = Path(td)
        subprocess.run([*q, "export-ssp", str(ROOT / "scenarios" / "paper" / "step_xy.yaml"), "--fmu", "native",
                        "--out", "step_xy_native.ssp"], cwd=work, env=env, check=True, capture_output=True)
        ssp = work / "step_xy_native.ssp"
        cases = {
            "python": [sys.executable, "-c", "pass"],
            "--version": [*q, "--version"],
            "--help": [*q, "--help"],
            "run-ssp": [*q, "run-ssp", str(ssp)],
        }
        try:
            from cosim.interop.ecos import ecos_cli, tbb_library_dir

            ecos_env = {**env, "LD_LIBRARY_PATH": f"{tbb_library_dir()}{os.pathsep}{env.get('LD_LIBRARY_PATH', '')}"}
            ecos = [str(ecos_cli()), "simulate", "--path", str(ssp), "--stepSize", "0.001", "--stopTime", "10.0005",
                    "--parameterSet", "default", "--noParallel", "-l", "warn"]
        except Exception as e:  # no ecospy here: the other figures still stand
            print(f"(no ecos CLI case: {e})")
            ecos = None
        _timed(cases["run-ssp"], work, env)  # warm: the FMUs extracted, the compiled loop built once
        best = {name: math.inf for name in cases}
        if ecos is not None:
            best["ecos CLI"] = math.inf
        for _ in range(args.repeat):  # interleaved, so load drifts hit every case alike
            for name, cmd in cases.items():
                best[name] = min(best[name], _timed(cmd, work, env))
            if ecos is not None:
                best["ecos CLI"] = min(best["ecos CLI"], _timed(ecos, work, ecos_env))
    load = os.getloadavg()
    print(f"whole-process wall time, best of {args.repeat} (load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})")
    print(f"{'case':12s} {'s':>8s} {'x python':>9s} {'x ecos':>8s}")
    for name, t in best.items():
        vs_ecos = f"{t / best['ecos CLI']:8.2f}" if "ecos CLI" in best else f"{'-':>8s}"
        print(f"{name:12s} {t:8.3f} {t / best['python']:9.2f} {vs_ecos}")
    for name, target in (("--version", 0.3), ("--help", 0.3), ("run-ssp", 1.0)):
        print(f"{name:10s} {best[name]:.3f} s   target < {target} s   {'MET' if best[name] < target else 'NOT MET'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
