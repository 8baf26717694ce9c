"""The cost of ``quadcosim benchmark-controllers`` as a whole process, and per controller.

Whole command: ``python -m quadcosim benchmark-controllers --episodes E --workers W --out DIR`` run from this
checkout and, with ``--before PATH``, from another checkout of the project (e.g. ``git archive <commit> | tar -x
-C PATH``; the same interpreter), in turn (``--rounds`` times each, alternating), side by side on the same
machine: wall time and the CPU time of the whole process tree (the client, the fork server and its Dask
workers: every descendant's utime + stime read from /proc while it runs), the load average before and after.
When both trees ran, their results.json and README.md are compared byte for byte.

Per controller (``--per-controller N``): CPU time per random-goal run in this process (the first run of each
controller, which builds and imports, is left out), N episodes of the ``nominal`` and ``motor_limits`` sets.

    python benchmarks/controllers_benchmark_cost.py --episodes 25 --before /tmp/before
    python benchmarks/controllers_benchmark_cost.py --episodes 100
    python benchmarks/controllers_benchmark_cost.py --per-controller 10

Linux only (/proc). Figures: benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TICK = os.sysconf("SC_CLK_TCK")


def _descendants(root: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(d))
    out, todo = [], [root]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


def _cpu(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / TICK  # utime + stime
    except (OSError, ValueError, IndexError):
        return None


def whole_command(tree: Path, episodes: int, workers: int, out: Path) -> dict:
    """Run the command from ``tree``; wall time, CPU time of its process tree, load averages."""
    cmd = [sys.executable, "-m", "quadcosim", "benchmark-controllers", "--episodes", str(episodes), "--workers",
           str(workers), "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0",
           "OMP_NUM_THREADS": "1"}
    load0 = os.getloadavg()
    wall0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=tree, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    seen: dict[int, float] = {}
    lines: list[str] = []
    import threading

    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    while proc.poll() is None:
        for pid in _descendants(proc.pid):
            c = _cpu(pid)
            if c is not None:
                seen[pid] = max(seen.get(pid, 0.0), c)
        time.sleep(0.2)
    wall = time.perf_counter() - wall0
    reader.join()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} (in {tree}) failed ({proc.returncode}):\n{''.join(lines[-20:])}")
    return {"wall_s": wall, "cpu_s": sum(seen.values()), "processes": len(seen), "load_before": load0[0],
            "load_after": os.getloadavg()[0], "progress_lines": sum("benchmark-controllers:" in s for s in lines)}


def per_controller(n: int) -> dict:
    sys.path.insert(0, str(ROOT))
    from cosim.studies import controllers_benchmark as cb

    eps = cb.episodes(n=n + 1)
    out = {}
    for name in cb.CONTROLLERS:
        cb.random_record(cb.random_scenarios("motor_limits", name, eps)[0])  # builds, imports
        c = time.process_time()
        runs = 0
        for s in ("nominal", "motor_limits"):
            for sc in cb.random_scenarios(s, name, eps)[1:]:
                cb.random_record(sc)
                runs += 1
        out[name] = 1e3 * (time.process_time() - c) / runs
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--before", type=Path, help="another checkout to run side by side")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--compare", type=Path, help="a benchmark folder (e.g. results/controllers) whose results.json and "
                    "README.md this tree's first output must equal byte for byte")
    ap.add_argument("--per-controller", type=int, metavar="N", help="CPU per run of each controller, N episodes")
    args = ap.parse_args(argv)
    if args.per_controller:
        print(f"load {os.getloadavg()[0]:.1f}")
        for name, ms in per_controller(args.per_controller).items():
            print(f"{name:10s} {ms:7.1f} ms CPU per random-goal run")
        print(f"load {os.getloadavg()[0]:.1f}")
        return 0
    trees = {"this tree": ROOT} | ({"before": args.before.resolve()} if args.before else {})
    figures: dict = {k: [] for k in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for label, tree in (trees.items() if r % 2 == 0 else reversed(trees.items())):
                out = Path(tmp) / f"{label.replace(' ', '_')}_{r}"
                f = whole_command(tree, args.episodes, args.workers, out)
                figures[label].append(f)
                print(f"{label:9s} round {r}: {f['wall_s']:7.1f} s wall, {f['cpu_s']:7.1f} s CPU "
                      f"({f['processes']} processes, {f['progress_lines']} progress lines), load "
                      f"{f['load_before']:.1f} -> {f['load_after']:.1f}", flush=True)
        if args.compare:
            for name in ("results.json", "README.md"):
                same = (Path(tmp) / "this_tree_0" / name).read_bytes() == (args.compare / name).read_bytes()
                print(f"{name}: {'byte-identical to' if same else 'DIFFERENT from'} {args.compare / name}")
        if args.before:
            a, b = Path(tmp) / "this_tree_0", Path(tmp) / "before_0"
            for name in ("results.json", "README.md"):
                same = (a / name).read_bytes() == (b / name).read_bytes()
                print(f"{name}: {'byte-identical' if same else 'DIFFERENT'} between the trees")
            wall = sum(f["wall_s"] for f in figures["before"]) / sum(f["wall_s"] for f in figures["this tree"])
            cpu = sum(f["cpu_s"] for f in figures["before"]) / sum(f["cpu_s"] for f in figures["this tree"])
            print(f"before / this tree: {wall:.2f}x wall, {cpu:.2f}x CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
