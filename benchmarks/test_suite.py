"""Time the two test commands end to end (prints; no assertion): the inner loop and what CI runs.

    python benchmarks/test_suite.py [--only unit|ci] [--durations N]

* the inner loop, ``python -m pytest -m unit`` (target: at most 60 s on this 2-core machine);
* CI, ``bash scripts/test.sh`` (codegen check, ruff, lint-imports, every tier but slow on 2 pytest-xdist
  workers; target: at most 300 s).

Each runs in a fresh process from the checkout, one after the other; the wall time, the CPU time of the process
and its children, the load average before and after and the pytest summary line are printed beside the target.
The machine must be quiet for figures to compare with the targets (the load average says whether it was).
``--durations N`` passes ``--durations=N`` to pytest and prints the slowest tests of each run.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {
    "unit": ([sys.executable, "-m", "pytest", "-m", "unit", "-q", "-p", "no:cacheprovider"], 60.0),
    "ci": (["bash", "scripts/test.sh"], 300.0),
}


def _loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(name: str, durations: int | None) -> dict:
    cmd, target = COMMANDS[name]
    cmd = [*cmd, f"--durations={durations}"] if durations else cmd
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0", "OMP_NUM_THREADS": "1"}
    load_before, cpu0, t0 = _loadavg(), _children_cpu(), time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    summary = next((line.strip("= ") for line in reversed(p.stdout.splitlines())
                    if re.search(r"\d+ (passed|failed|error)", line)), "(no pytest summary)")
    slowest = []
    if durations:
        slowest = [line for line in p.stdout.splitlines() if re.match(r"^\d+\.\d+s (call|setup|teardown) ", line)]
    return {"name": name, "command": " ".join(cmd), "wall": wall, "cpu": cpu, "target": target,
            "rc": p.returncode, "load_before": load_before, "load_after": _loadavg(), "summary": summary,
            "slowest": slowest[:durations or 0], "tail": (p.stdout + p.stderr)[-3000:]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=sorted(COMMANDS), help="run one of the two commands")
    ap.add_argument("--durations", type=int, metavar="N", help="print the N slowest tests of each run")
    args = ap.parse_args(argv)
    print(f"{os.cpu_count()} CPUs; load average before: {_loadavg()}")
    results = [run(name, args.durations) for name in ([args.only] if args.only else ["unit", "ci"])]
    for r in results:
        ratio = r["wall"] / r["target"]
        print(f"\n{r['command']}\n  wall {r['wall']:7.1f} s   target {r['target']:.0f} s   "
              f"({ratio:.2f}x the target: {'met' if ratio <= 1 else 'NOT met'})   CPU {r['cpu']:.0f} s   "
              f"exit {r['rc']}\n  load average {r['load_before']} before, {r['load_after']} after\n  {r['summary']}")
        for line in r["slowest"]:
            print(f"    {line}")
        if r["rc"] != 0:
            print("  the command failed; the end of its output:\n" + r["tail"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
