"""How fast ``quadcosim view`` pages open in headless chromium, and how big they are (targets: docs/decisions.md, "Interactive views").

* a run of 10 s at 1 ms with 20 signals: the real ``scenarios/paper/step_xy.yaml`` run (14 signals) with six
  more columns derived from it (F1, F2, speed, |phi|, the position errors), written by the project's own
  ``Result.save``: target < 5 MB and interactive < 2 s;
* a sweep of 10^5 points over three random fields: a table in the layout ``quadcosim sweep`` writes (the header
  of results/studies/robustness; its constant columns kept constant, every other value drawn at random, so at
  full entropy; 1 % failed points; 10^5 co-simulations would take a day here): target < 20 MB and interactive
  < 5 s.

"Interactive" is the time from the navigation's start to the end of the page's drawing (``view.timings.drawn``,
``performance.now()``), after which zoom, hover, the scrubber and clicks answer. Beside each page, in the same
browser and the same run, the floor: a page holding nothing but plotly.min.js inline (what any self-contained
plotly page costs), so the ratio says what the viewer adds on top of the library. Also timed: a zoom of the run
page (re-decimation of every trace from the full data) and a move of the replay's scrubber.

    python benchmarks/view_load.py [--rounds 3]

Prints the load average beside the figures (the machine is shared; quote ratios).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run", "--disable-quic"]


def make_run(work: Path) -> Path:
    from cosim.result import Result

    out = work / "step_xy"
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONHASHSEED="0", OMP_NUM_THREADS="1")
    subprocess.run([sys.executable, "-m", "quadcosim", "run", "scenarios/paper/step_xy.yaml", "--out", str(out),
                    "--no-plot"], cwd=ROOT, env=env, check=True, capture_output=True)
    r = Result.load(out)
    cols = {n: r[n] for n in r.names}
    L = 0.086
    cols["F1"] = 0.5 * cols["u1"] + cols["u2"] / L
    cols["F2"] = 0.5 * cols["u1"] - cols["u2"] / L
    cols["speed"] = np.hypot(cols["vx"], cols["vy"])
    cols["abs_phi"] = np.abs(cols["phi"])
    cols["x_err"] = cols["x_des"] - cols["x"]
    cols["y_err"] = cols["y_des"] - cols["y"]
    big = work / "run20"
    Result(r.time, cols, {k: v for k, v in r.metadata.items() if k != "files"}).save(big)
    return big


def make_sweep(work: Path, n: int = 100_000) -> Path:
    src = ROOT / "results/studies/robustness"
    with open(src / "results.csv", newline="") as f:
        header, *real = list(csv.reader(f))
    # a column constant in the real table stays constant (setpoints, initial values, step times)
    constant = {h: real[0][i] for i, h in enumerate(header) if len({r[i] for r in real}) == 1}
    meta = json.loads((src / "metadata.json").read_text())
    rng = np.random.default_rng(1)
    d = work / "sweep1e5"
    d.mkdir()
    fields = meta["fields"]
    with open(d / "results.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for i in range(n):
            failed = rng.random() < 0.01
            row = []
            for h in header:
                if h == "point_id":
                    row.append(i)
                elif h == "point_hash":
                    row.append(f"{rng.integers(2 ** 63):016x}")
                elif h == "status":
                    row.append("failed" if failed else "ok")
                elif h == "error_type":
                    row.append("SimulationError" if failed else "")
                elif h == "error":
                    row.append("state x became non-finite (inf)" if failed else "")
                elif h == "success":
                    row.append("" if failed else str(bool(rng.random() < 0.7)))
                elif h in constant:
                    row.append("" if failed else constant[h])
                elif h in fields:
                    row.append(repr(float(rng.uniform(0.5, 1.5))))
                else:
                    row.append("" if failed else repr(float(rng.normal())))
            w.writerow(row)
    meta.update(points=n, done=n, sweep="sweep1e5")
    (d / "metadata.json").write_text(json.dumps(meta, indent=2))
    return d


def floor_page(work: Path) -> Path:
    from cosim.viz.view.page import plotly_js

    p = work / "floor.html"
    p.write_text("<!DOCTYPE html><html><body><script>" + plotly_js().decode() + "</script><script>"
                 "window.quadcosimView={ready:true,timings:{drawn:performance.now()}};</script></body></html>")
    return p


def open_timed(ctx, page_file: Path, action=None):
    page = ctx.new_page()
    url = page_file.resolve().as_uri()
    page.route("**/*", lambda r: r.continue_() if r.request.url == url else r.abort())
    t0 = time.perf_counter()
    page.goto(url, wait_until="commit")
    page.wait_for_function("() => window.quadcosimView && window.quadcosimView.ready", timeout=300_000, polling=20)
    wall = time.perf_counter() - t0
    drawn = page.evaluate("() => window.quadcosimView.timings.drawn") / 1000
    extra = action(page) if action else None
    page.close()
    return drawn, wall, extra


def run_actions(page):
    zoom = page.evaluate("""async () => { const gd = document.getElementById('qv-time'); const a = performance.now();
        await Plotly.relayout(gd, {'xaxis.range': [1.0, 1.2]}); return performance.now() - a; }""")
    scrub = page.evaluate("""() => { const e = document.getElementById('qv-scrub'); const a = performance.now();
        e.value = '2000'; e.dispatchEvent(new Event('input')); return performance.now() - a; }""")
    return {"zoom_ms": zoom, "scrub_ms": scrub}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    from playwright.sync_api import sync_playwright

    from cosim.viz.view import view

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        run = make_run(work)
        sweep = make_sweep(work)
        pages = {}
        for name, src in (("run (10 s at 1 ms, 20 signals)", run), ("sweep (10^5 points)", sweep)):
            t0 = time.perf_counter()
            out, _ = view([src], work / f"{src.name}.html")
            pages[name] = (out, time.perf_counter() - t0)
        floor = floor_page(work)
        results = {name: [] for name in [*pages, "floor (plotly.min.js alone)"]}
        actions = []
        with sync_playwright() as p:
            ctx = p.chromium.launch_persistent_context(str(work / "profile"), executable_path=CHROMIUM,
                                                       headless=True, args=ARGS, viewport={"width": 1400, "height": 1000})
            for _ in range(args.rounds):  # in turns: floor, run, sweep
                results["floor (plotly.min.js alone)"].append(open_timed(ctx, floor)[:2])
                name = "run (10 s at 1 ms, 20 signals)"
                drawn, wall, act = open_timed(ctx, pages[name][0], run_actions)
                results[name].append((drawn, wall))
                actions.append(act)
                name = "sweep (10^5 points)"
                results[name].append(open_timed(ctx, pages[name][0])[:2])
            ctx.close()
        load = Path("/proc/loadavg").read_text().split()[:3] if Path("/proc/loadavg").exists() else "?"
        floor_med = statistics.median(d for d, _ in results["floor (plotly.min.js alone)"])
        print(f"load average: {' '.join(load)}; {args.rounds} rounds, medians")
        print(f"{'page':36} {'size MB':>8} {'build s':>8} {'interactive s':>14} {'/ floor':>8} {'wall s':>7}")
        for name, rounds in results.items():
            drawn = statistics.median(d for d, _ in rounds)
            wall = statistics.median(w for _, w in rounds)
            size, build = ((pages[name][0].stat().st_size / 1e6, pages[name][1]) if name in pages
                           else (floor.stat().st_size / 1e6, 0.0))
            print(f"{name:36} {size:8.2f} {build:8.2f} {drawn:14.2f} {drawn / floor_med:8.2f} {wall:7.2f}")
        print(f"run page: zoom to 0.2 s (re-decimation of every trace) {statistics.median(a['zoom_ms'] for a in actions):.0f} ms, "
              f"scrubber move {statistics.median(a['scrub_ms'] for a in actions):.0f} ms")
        print("targets: run < 5 MB and < 2 s; sweep < 20 MB and < 5 s (absolute times depend on the load)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
