"""``quadcosim view`` in a real browser: Debian's headless chromium driven by playwright (never a downloaded
browser), each page opened from a file:// URL with every other request failed.

The inputs are made by the project's own commands (``quadcosim run``, ``quadcosim sweep``) in session
fixtures; the committed results/report and results/controllers folders are the report and benchmark inputs.
Screenshots are written to the session's temporary folder (or ``$QUADCOSIM_VIEW_SHOTS``), as artefacts.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
#: what a root chromium needs here (docs/viewer.md)
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-quic"]

pytestmark = pytest.mark.e2e

ENV = dict(os.environ, MPLBACKEND="Agg", PYTHONHASHSEED="0", OMP_NUM_THREADS="1")


def quadcosim(*args, check=True):
    p = subprocess.run([sys.executable, "-m", "quadcosim", *map(str, args)], cwd=ROOT, env=ENV,
                       capture_output=True, text=True, timeout=600)
    if check and p.returncode != 0:
        raise AssertionError(f"quadcosim {' '.join(map(str, args))}: exit {p.returncode}\n{p.stdout}\n{p.stderr}")
    return p


def read_csv(path):
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


# ----------------------------------------------------------------------------------- inputs
@pytest.fixture(scope="session")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("view")


@pytest.fixture(scope="session")
def run_dir(work):
    p = quadcosim("run", "scenarios/paper/step_xy.yaml", "--out", work / "step_xy", "--no-plot")
    (work / "run-stdout.txt").write_text(p.stdout)
    return work / "step_xy"


@pytest.fixture(scope="session")
def run2_dir(work):
    quadcosim("run", "scenarios/paper/step_xy_linear.yaml", "--out", work / "step_xy_linear", "--no-plot")
    return work / "step_xy_linear"


def _sweep(work, name, vary):
    f = work / f"{name}.yaml"
    f.write_text(f"name: {name}\nbase: {ROOT / 'scenarios/paper/recover_phi_1.yaml'}\nset: {{duration: 1.0}}\n"
                 f"vary:\n{vary}", encoding="utf-8")
    quadcosim("sweep", f, "--workers", "0", "--quiet", "--out", work / name)
    return work / name


@pytest.fixture(scope="session")
def sweep_dir(work):
    """A 3 x 2 grid (initial tilt x mass); the negative mass fails its three points (ScenarioError)."""
    return _sweep(work, "small", "  initial_state.phi: {linspace: [-1.0, 1.0, 3]}\n"
                                 "  plant.params.m: {values: [0.18, -1.0]}\n")


@pytest.fixture(scope="session")
def failed_sweep_dir(work):
    """A mass of 1e-300 kg: the FMU's state becomes non-finite in the first steps (SimulationError)."""
    return _sweep(work, "all_failed", "  plant.params.m: {values: [1.0e-300, 2.0e-300]}\n")


@pytest.fixture(scope="session")
def nan_run_dir(work):
    """A result with NaN samples, written by the project's own Result.save."""
    from cosim.result import Result

    t = np.arange(0, 3.0005, 0.001)
    x = np.sin(t)
    x[1500:1510] = np.nan
    Result(t, {"x": x, "y": np.cos(t), "phi": 0 * t}, {"scenario_name": "nan_demo", "complete": True}).save(
        work / "nan_run")
    return work / "nan_run"


def page_of(*paths, out):
    """The page of ``paths`` (in this process: the CLI itself is tested below)."""
    from cosim.viz.view import view

    view(paths, out)
    return out


# ---------------------------------------------------------------------------------- browser
@pytest.fixture(scope="session")
def browser_context(tmp_path_factory):
    if not CHROMIUM.is_file():
        pytest.skip("no /usr/bin/chromium (Debian's chromium package: apt-get install -y chromium)")
    sync = pytest.importorskip("playwright.sync_api", reason="playwright (the dev extra) is not installed")
    with sync.sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(str(tmp_path_factory.mktemp("chromium-profile")),
                                                   executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS,
                                                   viewport={"width": 1400, "height": 1000})
        yield ctx
        ctx.close()


@pytest.fixture(scope="session")
def shots(tmp_path_factory):
    d = Path(os.environ.get("QUADCOSIM_VIEW_SHOTS") or tmp_path_factory.mktemp("screenshots"))
    d.mkdir(parents=True, exist_ok=True)
    return d


class Opened:
    def __init__(self, page, url, requests, errors):
        self.page, self.url, self.requests, self.errors = page, url, requests, errors

    def js(self, expr, arg=None):
        return self.page.evaluate(expr, arg)

    def check_clean(self):
        assert self.errors == [], f"console errors: {self.errors}"
        assert self.requests == [self.url], f"requests other than the page itself: {self.requests}"
        self.check_bundle()

    def check_bundle(self):
        """Every trace drawn is of a type the page's plotly.js bundle has (a partial bundle silently drops the
        others), and the page carries the smallest installed bundle for its kind (cosim/viz/view/bundles.py)."""
        from cosim.viz.view import bundles

        bundle = self.js("() => document.getElementById('qv-lib').dataset.bundle")
        drawn = set(self.js("() => [...document.querySelectorAll('.js-plotly-plot')]"
                            ".flatMap(gd => (gd.data || []).map(t => t.type || 'scatter'))"))
        has = dict(bundles.PARTIAL_BUNDLES).get(bundle)
        if bundle != "plotly":
            assert has is not None, bundle
            assert drawn <= has, (bundle, drawn - has)
        types = bundles.trace_types(self.js("() => ({kind: window.quadcosimView.content.kind, "
                                            "status: window.quadcosimView.content.status, "
                                            "fields: window.quadcosimView.content.fields})"))
        assert drawn <= types, (drawn, types)  # bundles.trace_types knows every type app.js draws
        assert bundle == bundles.choose(types)


def _opener(browser_context, shots, pages):
    def _open(html_file, shot=None):
        page = browser_context.new_page()
        pages.append(page)
        url = Path(html_file).resolve().as_uri()
        requests, errors = [], []

        def route(r):
            requests.append(r.request.url)
            if r.request.url == url:
                r.continue_()
            else:
                r.abort()

        page.route("**/*", route)
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url, wait_until="commit")
        page.wait_for_function("() => window.quadcosimView && (window.quadcosimView.ready || "
                               "!document.getElementById('qv-problems').hidden)", timeout=120_000, polling=100)
        if shot:
            page.screenshot(path=str(shots / f"{shot}.png"))
        return Opened(page, url, requests, errors)

    return _open


@pytest.fixture
def open_page(browser_context, shots):
    pages = []
    yield _opener(browser_context, shots, pages)
    for p in pages:
        p.close()


@pytest.fixture(scope="session")
def run_page(browser_context, shots, run_dir, work):
    """The run's page, opened once for the tests that read or drive it (each leaves it usable)."""
    pages = []
    yield _opener(browser_context, shots, pages)(page_of(run_dir, out=work / "run.html"), shot="run")
    for p in pages:
        p.close()


# ------------------------------------------------------------------------------------- runs
def test_run_page_plots_every_signal_with_units(run_dir, run_page):
    o = run_page
    o.check_clean()
    header, _ = read_csv(run_dir / "result.csv")
    traces = o.js("() => document.getElementById('qv-time').data.map(t => t.meta)")
    assert sorted(t["column"] for t in traces) == sorted(header[1:])
    sp = {t["column"]: t["signal"] for t in traces if t["setpoint"]}
    assert sp == {"x_des": "x", "y_des": "y"}  # setpoints drawn in the row of their signal
    titles = o.js("() => [...document.querySelectorAll('#qv-time .qv-row-label')]"
                  ".map(e => [...e.children].map(c => c.textContent).join('<br>'))")
    # units from the plant FMU's modelDescription
    for name, unit in (("x", "m"), ("phi", "rad"), ("vy", "m/s"), ("u2", "N.m"), ("omega", "rad/s")):
        assert f"{name}<br>[{unit}]" in titles, titles
    text = o.js("() => document.body.innerText")
    assert "overshoot" in text and "sha256" in text and "fmpy" in text  # metrics and metadata beside the plots
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert meta["plant"]["sha256"] in text


def test_hover_shows_the_recorded_value(run_dir, run_page):
    o = run_page
    header, data = read_csv(run_dir / "result.csv")
    col = header.index("x")
    for t_target in (0.137, 2.0, 7.5):
        pos = o.js("""(t) => { const gd = document.getElementById('qv-time'), L = gd._fullLayout;
            const k = gd.data.findIndex(d => d.meta.column === 'x'); const ya = L[gd.data[k].yaxis.replace('y', 'yaxis')];
            const r = gd.getBoundingClientRect();
            return [r.left + L.xaxis._offset + L.xaxis.l2p(t), r.top + ya._offset + 0.5 * ya._length]; }""", t_target)
        o.page.mouse.move(pos[0], pos[1])
        for _ in range(200):  # until the label of this position is drawn (not the previous one)
            labels = o.js("() => [...document.querySelectorAll('.hoverlayer .hovertext .nums')].map(e => e.textContent)")
            shown = [re.fullmatch(r"x = (\S+) m at t = (\S+) s", s.replace("\u2212", "-")) for s in labels]
            shown = [m for m in shown if m]
            if len(shown) == 1 and abs(float(shown[0].group(2)) - t_target) < 0.05:
                break
            o.page.wait_for_timeout(50)
        assert len(shown) == 1, labels
        value, t = float(shown[0].group(1)), float(shown[0].group(2))
        row = int(np.argmin(np.abs(data[:, 0] - t)))
        assert abs(data[row, 0] - t) <= 1e-9 * max(1.0, abs(t))  # the hovered point is a recorded sample
        assert abs(t - t_target) < 0.05
        assert math.isclose(value, data[row, col], rel_tol=1e-9, abs_tol=1e-12), (t, value, data[row, col])
    o.check_clean()


def test_scrubber_puts_the_vehicle_at_the_recorded_position(run_dir, run_page):
    from cosim.viz.drawing import ROTOR_HALF_WIDTH, ROTOR_MAST

    o = run_page
    header, data = read_csv(run_dir / "result.csv")
    k = int(np.argmin(np.abs(data[:, 0] - 2.0)))
    o.page.eval_on_selector("#qv-scrub", "(e, k) => { e.value = String(k); e.dispatchEvent(new Event('input')); }", k)
    got = o.js("""() => { const gd = document.getElementById('qv-replay');
        const find = role => gd.data.find(d => d.meta && d.meta.role === role);
        return {centre: [find('centre').x[0], find('centre').y[0]], body: [find('body').x, find('body').y],
                rotors: [find('rotors').x, find('rotors').y], label: document.getElementById('qv-time-label').textContent,
                cursor: Number(document.querySelector('#qv-time .qv-cursor').dataset.t)}; }""")
    x, y, phi = (data[k, header.index(n)] for n in ("x", "y", "phi"))
    assert got["centre"] == [x, y]
    assert got["label"] == "t = 2.000 s" and got["cursor"] == data[k, 0]
    bx, by = got["body"]
    span = 0.086  # the scenario's L
    assert math.hypot(bx[1] - bx[0], by[1] - by[0]) == pytest.approx(span, rel=1e-12)  # drawn to scale
    assert math.atan2(by[1] - by[0], bx[1] - bx[0]) == pytest.approx(phi, abs=1e-12)
    rx, ry = got["rotors"]
    assert math.hypot(rx[1] - rx[0], ry[1] - ry[0]) == pytest.approx(2 * ROTOR_HALF_WIDTH * span, rel=1e-12)
    mid = ((rx[0] + rx[1]) / 2 - bx[1], (ry[0] + ry[1]) / 2 - by[1])  # the right rotor's mast
    assert math.hypot(*mid) == pytest.approx(ROTOR_MAST * span, rel=1e-9)
    # the right rotor's thrust arrow: F1 = u1/2 + u2/L long in units of 2 L per m g, along the body's up axis
    tx, ty = o.js("() => { const t = document.getElementById('qv-replay').data.find(d => d.meta && d.meta.role === 'thrust');"
                  " return [t.x, t.y]; }")
    u1, u2 = (data[k, header.index(n)] for n in ("u1", "u2"))
    f1 = u1 / 2 + u2 / span
    weight = json.loads((run_dir / "metadata.json").read_text())["hover_thrust"]
    assert 0 < f1 < 3 * weight
    assert math.hypot(tx[1] - tx[0], ty[1] - ty[0]) == pytest.approx(f1 * 2 * span / weight, rel=1e-9)
    assert math.atan2(ty[1] - ty[0], tx[1] - tx[0]) == pytest.approx(phi + math.pi / 2, abs=1e-9)
    o.page.click("#qv-play")
    o.page.wait_for_function("() => window.quadcosimView.replay.state.t > 2.05", timeout=60_000)
    o.page.click("#qv-play")
    o.check_clean()


def test_two_runs_overlaid_with_a_legend(run_dir, run2_dir, work, open_page):
    o = open_page(page_of(run_dir, run2_dir, out=work / "overlay.html"), shot="overlay")
    o.check_clean()
    traces = o.js("() => document.getElementById('qv-time').data.map(t => [t.name, t.meta.column, t.showlegend])")
    for col in ("x", "phi", "u1"):
        assert sorted(n for n, c, _ in traces if c == col) == ["step_xy", "step_xy_linear"]
    assert o.js("() => document.getElementById('qv-time').layout.showlegend") is True
    vehicles = o.js("() => window.quadcosimView.vehicles().map(v => v.label)")
    assert vehicles == ["step_xy", "step_xy_linear"]


def test_result_with_nan_is_shown_and_said(nan_run_dir, work, open_page):
    o = open_page(page_of(nan_run_dir, out=work / "nan.html"))
    o.check_clean()
    problems = o.js("() => document.getElementById('qv-problems').innerText")
    assert "x: 10 non-finite value(s)" in problems and "t = 1.5 s" in problems


def test_run_prints_the_command_that_opens_it(run_dir, work):
    assert f"to look at it: quadcosim view {run_dir}" in (work / "run-stdout.txt").read_text()


def test_a_system_without_a_quadrotor_gets_plots_without_replay(work, open_page):
    """Columns ``component.variable`` (a system of FMUs): every column plotted, no replay."""
    from cosim.result import Result

    t = np.arange(0, 2.0005, 0.001)
    Result(t, {"msd.x": np.cos(3 * t), "msd.v": -3 * np.sin(3 * t), "pd.u": np.sin(t)},
           {"scenario_name": "msd", "complete": True, "units": {"msd.x": "m", "msd.v": "m/s"}}).save(work / "msd")
    o = open_page(page_of(work / "msd", out=work / "msd.html"))
    o.check_clean()
    assert sorted(o.js("() => document.getElementById('qv-time').data.map(t => t.meta.column)")) == [
        "msd.v", "msd.x", "pd.u"]
    titles = o.js("() => [...document.querySelectorAll('#qv-time .qv-row-label')]"
                  ".map(e => [...e.children].map(c => c.textContent).join('<br>'))")
    assert "msd.x<br>[m]" in titles and "msd.v<br>[m/s]" in titles
    assert o.js("() => document.getElementById('qv-replay')") is None
    assert "no replay" in o.js("() => document.body.innerText")


def test_a_system_of_fmus_gets_its_setpoints_and_the_replay(work, open_page):
    """scenarios/systems/quadrotor_pd_fmus.yaml: columns plant.x, pd.u1, x_des.y ... (cosim.system)."""
    quadcosim("run", "scenarios/systems/quadrotor_pd_fmus.yaml", "--out", work / "system", "--no-plot")
    header, data = read_csv(work / "system" / "result.csv")
    o = open_page(page_of(work / "system", out=work / "system.html"))
    o.check_clean()
    traces = o.js("() => document.getElementById('qv-time').data.map(t => [t.meta.column, t.meta.signal])")
    assert ["x_des.y", "plant.x"] in traces and ["y_des.y", "plant.y"] in traces
    k = int(np.argmin(np.abs(data[:, 0] - 2.0)))
    o.js("(k) => window.quadcosimView.setTime(window.quadcosimView.content.runs[0].arrays.time[k])", k)
    got = o.js("""() => { const d = document.getElementById('qv-replay').data, f = r => d.find(t => t.meta && t.meta.role === r);
        return [f('centre').x[0], f('centre').y[0], f('setpoint').x[0], f('thrust').x.length]; }""")
    assert got[:3] == [data[k, header.index("plant.x")], data[k, header.index("plant.y")],
                       data[k, header.index("x_des.y")]]
    assert got[3] > 0  # thrust arrows from the controller's pd.u1, pd.u2


def test_units_of_a_component_come_from_its_fmu(run_dir):
    from cosim.viz.view.sources import column_units

    fmu = json.loads((run_dir / "metadata.json").read_text())["plant"]["path"]
    units = column_units(["plant.x", "plant.omega", "plant.u2", "pd.u1"],
                         {"components": {"plant": {"kind": "fmu", "fmu": fmu}, "pd": {"kind": "block"}}})
    assert units == {"plant.x": "m", "plant.omega": "rad/s", "plant.u2": "N.m", "pd.u1": ""}


# ----------------------------------------------------------------------------------- sweeps
def test_random_sweep_is_a_scatter_and_a_click_shows_the_point(work, open_page):
    src = ROOT / "results/studies/robustness"
    o = open_page(page_of(src, out=work / "robustness.html"))
    o.check_clean()
    with open(src / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    tr = o.js("() => { const t = document.getElementById('qv-sweep').data[0]; return [t.type, Array.from(t.x), "
              "Array.from(t.y), t.customdata]; }")
    assert tr[0] == "scatter" and len(tr[1]) == len(rows)
    k = 17
    i = tr[3][k]
    assert tr[1][k] == float(rows[i]["plant.params.m"]) and tr[2][k] == float(rows[i]["plant.params.J"])
    pos = o.js("""([x, y]) => { const gd = document.getElementById('qv-sweep'), L = gd._fullLayout, r = gd.getBoundingClientRect();
        return [r.left + L.xaxis._offset + L.xaxis.l2p(x), r.top + L.yaxis._offset + L.yaxis.l2p(y)]; }""",
               [tr[1][k], tr[2][k]])
    o.page.mouse.click(pos[0], pos[1])
    o.page.wait_for_function("() => window.quadcosimView.selected !== undefined", timeout=10_000)
    shown = dict(o.js("() => [...document.querySelectorAll('#qv-point table tr')].map(r => [r.cells[0].innerText, "
                      "r.cells[1].innerText])"))
    j = o.js("() => window.quadcosimView.selected")
    assert shown["hash"] == rows[j]["point_hash"]
    # the nearest marker to the click is the one aimed at, or one drawn on the same pixel
    assert abs(float(shown["plant.params.m"]) - tr[1][k]) < 2e-3 and abs(float(shown["plant.params.J"]) - tr[2][k]) < 2e-6
    assert float(shown["peak_abs_phi"]) == pytest.approx(float(rows[j]["peak_abs_phi"]), rel=1e-9)

def test_large_sweep_is_webgl_coloured_by_classes_of_the_metric(work, open_page):
    """Above 5,000 points: WebGL, one trace per colour class of the metric; every ok point in exactly one,
    inside its class's range, with its own values (x, y, point) kept for hover and click."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from view_load import make_sweep  # the benchmark's synthetic sweep (the layout quadcosim sweep writes)

    d = work / "large"
    d.mkdir()
    src = make_sweep(d, n=6000)
    o = open_page(page_of(src, out=work / "large.html"))
    o.check_clean()
    with open(src / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    o.js("() => { const s = document.getElementById('qv-metric'); s.value = 'peak_abs_phi'; "
         "s.dispatchEvent(new Event('change')); }")
    o.page.wait_for_timeout(200)
    traces = o.js("() => document.getElementById('qv-sweep').data.filter(t => t.legendgroup === 'ok').map(t => "
                  "({type: t.type, x: Array.from(t.x), y: Array.from(t.y), ids: t.customdata, cls: t.meta.colourClass, "
                  "color: t.marker.color}))")
    assert len(traces) > 2 and {t["type"] for t in traces} == {"scattergl"}
    ok = [i for i, r in enumerate(rows) if r["status"] == "ok"]
    assert sorted(i for t in traces for i in t["ids"]) == ok
    assert len({t["color"] for t in traces}) == len(traces)
    for t in traces:
        for x, y, i in zip(t["x"], t["y"], t["ids"]):
            assert x == float(rows[i]["plant.params.m"]) and y == float(rows[i]["plant.params.J"])
            lo, hi = t["cls"]
            assert lo - 1e-12 <= float(rows[i]["peak_abs_phi"]) <= hi + 1e-12
    o.check_clean()


def test_sweep_heat_map_failed_points_and_click(sweep_dir, work, open_page):
    o = open_page(page_of(sweep_dir, out=work / "sweep.html"), shot="sweep")
    o.check_clean()
    with open(sweep_dir / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    traces = o.js("() => document.getElementById('qv-sweep').data.map(t => ({type: t.type, n: (t.x || []).length, "
                  "name: t.name}))")
    assert traces[0]["type"] == "heatmap" and traces[0]["n"] == 3  # two grid fields: a heat map
    failed = [r for r in rows if r["status"] != "ok"]
    assert len(failed) == 3, [r["error"] for r in failed]
    assert traces[1]["n"] == 3 and traces[1]["name"] == "failed (3)"
    listed = o.js("() => [...document.querySelectorAll('#qv-failed tbody tr')].map(r => r.innerText)")
    assert len(listed) == 3 and all("plant.params.m: must be > 0" in s for s in listed)
    # click the cell of an ok point
    target = next(r for r in rows if r["status"] == "ok" and float(r["initial_state.phi"]) == 1.0)
    pos = o.js("""([x, y]) => { const gd = document.getElementById('qv-sweep'), L = gd._fullLayout, r = gd.getBoundingClientRect();
        return [r.left + L.xaxis._offset + L.xaxis.l2p(x), r.top + L.yaxis._offset + L.yaxis.l2p(y)]; }""",
               [float(target["initial_state.phi"]), float(target["plant.params.m"])])
    o.page.mouse.click(pos[0], pos[1])
    o.page.wait_for_function("() => window.quadcosimView.selected !== undefined", timeout=10_000)
    shown = dict(o.js("() => [...document.querySelectorAll('#qv-point table tr')].map(r => [r.cells[0].innerText, "
                      "r.cells[1].innerText])"))
    assert shown["hash"] == target["point_hash"] and shown["status"] == "ok"
    for k in ("final_state.x", "peak_abs_phi", "initial_state.phi"):
        assert float(shown[k]) == pytest.approx(float(target[k]), rel=1e-9, abs=1e-15)
    rerun = o.js("() => document.getElementById('qv-rerun').innerText")
    o.check_clean()
    # the page's command reruns the point: the same metrics as the sweep's row
    script = rerun.replace('"runs/sweep-point-', f'"{work}/rerun-')
    script = script[:script.index("quadcosim view")]
    subprocess.run(["bash", "-c", script.replace("python -", f"{sys.executable} -", 1)], cwd=ROOT, env=ENV,
                   check=True, timeout=600, capture_output=True)
    metrics = json.loads((work / f"rerun-{target['point_hash']}" / "metrics.json").read_text())
    assert metrics["final_state"]["x"] == float(target["final_state.x"])
    assert metrics["peak_abs_phi"] == float(target["peak_abs_phi"])


def test_committed_region_of_attraction_is_a_heat_map_of_its_table(work, open_page):
    src = ROOT / "results/studies/region_of_attraction"
    o = open_page(page_of(src, out=work / "roa.html"), shot="sweep_region_of_attraction")
    o.check_clean()
    with open(src / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    hm = o.js("() => { const t = document.getElementById('qv-sweep').data[0]; return [t.type, t.x, t.y, t.z]; }")
    kind, xs, ys, z = hm
    assert kind == "heatmap" and len(xs) == len(ys) == 13
    assert o.js("() => document.getElementById('qv-metric').value") == "success"
    for r in rows:
        cell = z[ys.index(float(r["initial_state.omega"]))][xs.index(float(r["initial_state.phi"]))]
        assert cell == (1.0 if r["success"] == "True" else 0.0)


def test_sweep_kept_trajectory_is_drawn(sweep_dir, run_dir, work, open_page):
    """The documented layout DIR/trajectories/<point_hash>.csv (a result CSV)."""
    d = work / "sweep_kept"
    shutil.copytree(sweep_dir, d)
    with open(d / "results.csv", newline="") as f:
        first = next(csv.DictReader(f))
    (d / "trajectories").mkdir()
    shutil.copy(run_dir / "result.csv", d / "trajectories" / f"{first['point_hash']}.csv")
    o = open_page(page_of(d, out=work / "sweep_kept.html"))
    o.js("() => window.quadcosimView.showPoint(0)")
    traces = o.js("() => document.getElementById('qv-point-traj').data.map(t => t.meta.column)")
    assert "x" in traces and "phi" in traces
    o.check_clean()


def test_an_unfinished_sweep_is_shown_from_its_journal(sweep_dir, work, open_page):
    d = work / "unfinished"
    d.mkdir()
    lines = (sweep_dir / "journal.jsonl").read_text().splitlines()
    (d / "journal.jsonl").write_text("\n".join(lines[:4]) + "\n" + lines[4][:25])  # the last record cut by a kill
    o = open_page(page_of(d, out=work / "unfinished.html"))
    o.check_clean()
    assert "unfinished sweep: no results.csv yet; the 4 points" in o.js(
        "() => document.getElementById('qv-problems').innerText")
    assert len(o.js("() => [...document.querySelectorAll('#qv-failed tbody tr')]")) == 2


def test_sweep_with_every_point_failed_says_so(failed_sweep_dir, work, open_page):
    o = open_page(page_of(failed_sweep_dir, out=work / "failed.html"))
    o.check_clean()
    assert "every point failed (2 of 2)" in o.js("() => document.getElementById('qv-problems').innerText")
    assert len(o.js("() => [...document.querySelectorAll('#qv-failed tbody tr')]")) == 2


# --------------------------------------------------------------------------- report, benchmark
def test_report_page_sets_the_papers_numbers_beside_the_reproduced(work, open_page):
    o = open_page(page_of(ROOT / "results/report", out=work / "report.html"), shot="report")
    o.check_clean()
    values = json.loads((ROOT / "results/report/values.json").read_text())["values"]
    plotted = o.js("() => document.getElementById('qv-report-plot').data.map(t => [t.name, Array.from(t.y), "
                   "t.customdata])")
    num = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)  # noqa: E731
    want = sorted(k for k, v in values.items() if num(v.get("paper")) and num(v.get("paper_mode")))
    mode = next(t for t in plotted if t[0].startswith("paper mode"))
    assert sorted(mode[1]) == want
    k = mode[1].index("nonlinear_x_overshoot")
    assert mode[2][k][:2] == [values["nonlinear_x_overshoot"]["paper"], values["nonlinear_x_overshoot"]["paper_mode"]]
    assert o.js("() => document.querySelectorAll('#qv-values tbody tr').length") == len(values)
    assert o.js("() => document.querySelectorAll('.markdown img').length") >= 5  # the report's figures


def test_benchmark_page_plots_every_controller(work, open_page):
    o = open_page(page_of(ROOT / "results/controllers", out=work / "benchmark.html"), shot="benchmark")
    o.check_clean()
    results = json.loads((ROOT / "results/controllers/results.json").read_text())
    bars = o.js("() => document.getElementById('qv-task-circle').data.map(t => [t.name, t.x, t.y])")
    rmse = next(b for b in bars if b[0] == "rmse")
    assert rmse[1] == list(results["controllers"]) and rmse[2] == [results["circle"][c]["rmse"] for c in rmse[1]]
    boxes = o.js("() => document.getElementById('qv-episodes').data.map(t => [t.name, t.y.length])")
    assert [b[0] for b in boxes] == list(results["controllers"])
    assert all(n == 4 * results["episodes"] for _, n in boxes)


# --------------------------------------------------------------------------------- bad input
def test_bad_input_is_one_line_and_exit_2(work, run_dir):
    odd = work / "odd"
    odd.mkdir(exist_ok=True)
    (odd / "notes.txt").write_text("hello")
    for args in ([odd], [work / "missing"], [run_dir, ROOT / "results/report"]):
        p = quadcosim("view", *args, "--out", work / "bad.html", check=False)
        assert p.returncode == 2 and "Traceback" not in p.stderr
        assert len(p.stderr.strip().splitlines()) == 1 and p.stderr.startswith("quadcosim view: error:")
    assert not (work / "bad.html").exists()


def test_never_overwrites_a_foreign_file(work, run_dir):
    foreign = work / "mine.html"
    foreign.write_text("<html>my notes</html>")
    p = quadcosim("view", run_dir, "--out", foreign, check=False)
    assert p.returncode == 2 and "not written by quadcosim view" in p.stderr
    assert foreign.read_text() == "<html>my notes</html>"
    ours = work / "ours.html"
    quadcosim("view", run_dir, "--out", ours)
    first = ours.stat().st_mtime_ns
    quadcosim("view", run_dir, "--out", ours)  # an earlier viewer output is replaced
    assert ours.stat().st_mtime_ns >= first and ours.read_text().startswith("<!DOCTYPE html>")
