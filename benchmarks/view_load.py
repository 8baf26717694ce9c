"""How fast ``quadcosim view`` pages open in headless chromium, and how big they are (targets: docs/decisions.md, "Interactive views").

* a run of 10 s at 1 ms with 20 signals: the real ``scenarios/paper/step_xy.yaml`` run (14 signals) with six
  more columns derived from it (F1, F2, speed, |phi|, the position errors), written by the project's own
  ``Result.save``: target < 5 MB and interactive < 2 s;
* a sweep of 10^5 points over three random fields: a table in the layout ``quadcosim sweep`` writes (the header
  of results/studies/robustness; its constant columns kept constant, every other value drawn at random, so at
  full entropy; 1 % failed points; 10^5 co-simulations would take a day here): target < 20 MB and interactive
  < 5 s.

"Interactive" is measured in the page's own clock (``performance.now()``, from the navigation's start): the
page says it is ready (``quadcosimView.ready``: plotly.js compiled, the data unpacked, every plot's first
drawing resolved, i.e. after plotly's ``afterplot``), then the mouse is moved over a plot (the first time row
of the run; the middle of the sweep's scatter) and the time is taken when plotly's hover label is in the DOM.
Beside each page, in the same browser and in turns: a blank page (its load event: what opening any file costs
this browser now) and a page holding nothing but the full plotly.min.js inline (what any self-contained page of
the full library costs before it draws anything), and a plain JavaScript loop (1e8 iterations) timed in the
same browser, which says how fast the machine runs JavaScript at this moment. Also timed: a zoom of the run
page (re-decimation of every trace from the full data) and a move of the replay's scrubber.

    python benchmarks/view_load.py [--rounds 3]

Which plotly.js bundle each page carries is printed (``cosim/viz/view/bundles.py``: the partial bundles come
from ``scripts/plotly_bundles.sh``; without them every page carries the full bundle).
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


def floor_pages(work: Path) -> dict:
    from cosim.viz.view.bundles import plotly_js

    blank = work / "blank.html"
    blank.write_text("<!DOCTYPE html><html><body><p>blank</p></body></html>")
    full = work / "floor.html"
    full.write_text("<!DOCTYPE html><html><body><script>" + plotly_js().decode() + "</script></body></html>")
    return {"blank page": blank, "plotly.min.js alone (full bundle)": full}


def open_timed(ctx, page_file: Path, hover=None, action=None):
    """(seconds to ready, seconds to the first hover answered, wall seconds, action's result) in the page's clock
    from the navigation's start; for a page without quadcosimView: its load event."""
    page = ctx.new_page()
    url = page_file.resolve().as_uri()
    page.route("**/*", lambda r: r.continue_() if r.request.url == url else r.abort())
    t0 = time.perf_counter()
    page.goto(url, wait_until="commit")
    if hover is None:
        page.wait_for_load_state("load", timeout=300_000)
        ready = page.evaluate("() => performance.getEntriesByType('navigation')[0].loadEventEnd") / 1000
        hovered = ready
    else:
        page.wait_for_function("() => window.quadcosimView && window.quadcosimView.ready", timeout=300_000, polling=10)
        ready = page.evaluate("() => window.quadcosimView.timings.drawn") / 1000
        box = page.locator(hover).first.bounding_box()
        page.mouse.move(box["x"] + 0.5 * box["width"], box["y"] + 0.5 * box["height"])
        hovered = page.wait_for_function("() => document.querySelector('.hoverlayer .hovertext') && performance.now()",
                                         timeout=300_000, polling=5).json_value() / 1000
    wall = time.perf_counter() - t0
    extra = action(page) if action else None
    bundle = page.evaluate("() => { const e = document.getElementById('qv-lib'); return e ? e.dataset.bundle : '-'; }")
    page.close()
    return ready, hovered, wall, extra, bundle


def js_loop_ms(ctx) -> float:
    page = ctx.new_page()
    page.goto("about:blank")
    ms = page.evaluate("() => { const a = performance.now(); let s = 0; for (let i = 0; i < 1e8; i++) s += i % 7; "
                       "return performance.now() - a + 0 * s; }")
    page.close()
    return ms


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
        floors = floor_pages(work)
        RUN, SWEEP = "run (10 s at 1 ms, 20 signals)", "sweep (10^5 points)"
        hover_of = {RUN: "#qv-time .nsewdrag", SWEEP: "#qv-sweep .nsewdrag"}
        files = {**{k: v[0] for k, v in pages.items()}, **floors}
        results = {name: [] for name in files}
        actions, loops = [], []
        load0 = Path("/proc/loadavg").read_text().split()[:3]
        with sync_playwright() as p:
            ctx = p.chromium.launch_persistent_context(str(work / "profile"), executable_path=CHROMIUM,
                                                       headless=True, args=ARGS, viewport={"width": 1400, "height": 1000})
            open_timed(ctx, floors["blank page"])  # the browser's first page opens slower than any later one
            for _ in range(args.rounds):  # in turns
                loops.append(js_loop_ms(ctx))
                for name, f in files.items():
                    ready, hovered, wall, act, bundle = open_timed(ctx, f, hover_of.get(name),
                                                                   run_actions if name == RUN else None)
                    results[name].append((ready, hovered, wall, bundle))
                    if act:
                        actions.append(act)
            ctx.close()
        load1 = Path("/proc/loadavg").read_text().split()[:3]
        med = statistics.median
        print(f"load average before {' '.join(load0)}, after {' '.join(load1)}; {args.rounds} rounds in turns, medians; "
              f"a 1e8-iteration JavaScript loop took {med(loops):.0f} ms in this browser (rounds: "
              f"{', '.join(f'{x:.0f}' for x in loops)})")
        blank = med(r[1] for r in results["blank page"])
        print(f"{'page':36} {'bundle':>9} {'size MB':>8} {'build s':>8} {'ready s':>8} {'interactive s':>14} "
              f"{'- blank s':>10} {'wall s':>7}")
        for name, rounds in results.items():
            size = files[name].stat().st_size / 1e6
            build = pages[name][1] if name in pages else 0.0
            hov = med(r[1] for r in rounds)
            print(f"{name:36} {rounds[0][3]:>9} {size:8.2f} {build:8.2f} {med(r[0] for r in rounds):8.2f} "
                  f"{hov:14.2f} {hov - blank:10.2f} {med(r[2] for r in rounds):7.2f}")
        print(f"run page: zoom to 0.2 s (re-decimation of every trace) {med(a['zoom_ms'] for a in actions):.0f} ms, "
              f"scrubber move {med(a['scrub_ms'] for a in actions):.0f} ms")
        print("targets: run < 5 MB and interactive < 2 s; sweep < 20 MB and interactive < 5 s (on a quiet machine: "
              "absolute times scale with the load, see the JavaScript loop)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
