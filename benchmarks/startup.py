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
that a loaded machine's figures can still be compared, and each case's CPU time (user + system of the child,
which the load stretches much less than the wall time). Print the load average beside the figures. The warm-up
run writes the bytecode caches (``__pycache__``, as ``pip install`` does), also when ``PYTHONDONTWRITEBYTECODE``
is set: without them every run recompiles the project's modules, which is not what a user's command costs.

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


def _timed(cmd, cwd, env) -> tuple[float, float]:
    """(wall seconds, CPU seconds: user + system) of one whole process."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    stderr = p.stderr.read()
    _, status, usage = os.wait4(p.pid, 0)
    dt = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    p.stderr.close()
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))}: exit {p.returncode}\n{stderr[-2000:]}")
    return dt, usage.ru_utime + usage.ru_stime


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
        envs = dict.fromkeys(cases, env)
        if ecos is not None:
            cases["ecos CLI"], envs["ecos CLI"] = ecos, ecos_env
        for name, cmd in cases.items():  # warm: bytecode cached, the FMUs extracted, the compiled loop built once
            _timed(cmd, work, {k: v for k, v in envs[name].items() if k != "PYTHONDONTWRITEBYTECODE"})
        best = {name: math.inf for name in cases}
        cpu = dict(best)
        for _ in range(args.repeat):  # interleaved, so load drifts hit every case alike
            for name, cmd in cases.items():
                wall, used = _timed(cmd, work, envs[name])
                best[name], cpu[name] = min(best[name], wall), min(cpu[name], used)
    load = os.getloadavg()
    print(f"whole-process wall and CPU time, best of {args.repeat} "
          f"(load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})")
    print(f"{'case':12s} {'wall s':>8s} {'x python':>9s} {'x ecos':>8s} {'cpu s':>8s} {'x python':>9s} {'x ecos':>8s}")
    for name in best:
        row = [f"{name:12s}"]
        for figures in (best, cpu):
            v = figures[name]
            vs_ecos = f"{v / figures['ecos CLI']:8.2f}" if "ecos CLI" in figures else f"{'-':>8s}"
            row.append(f"{v:8.3f} {v / max(figures['python'], 1e-9):9.2f} {vs_ecos}")
        print(" ".join(row))
    for name, target in (("--version", 0.3), ("--help", 0.3), ("run-ssp", 1.0)):
        print(f"{name:10s} {best[name]:.3f} s   target < {target} s   {'MET' if best[name] < target else 'NOT MET'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
