"""The run plot (``plot.png``): exactly the recorded signals, the u2 kick clipped and said so, the setpoints
both visible, the time axis fitted to the action, readable size."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest
import yaml
from PIL import Image

from cosim.result import Result
from quadcosim.cli import main

matplotlib.use("Agg")


def scenario(name, **extra):
    return {"name": name, "duration": 4.0, "communication_step": 0.001,
            "controller": {"type": "pd", "sample_period": 0.001, "phidot_des": "finite_difference"},
            "setpoint": {"x": 1.0, "y": 1.0}, **extra}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("plots")
    out = {}
    for name, extra in (("full", {}), ("some", {"output": {"signals": ["x", "y", "u2"]}})):
        f = d / f"{name}.yaml"
        f.write_text(yaml.safe_dump(scenario(name, **extra)))
        assert main(["run", str(f), "--out", str(d / name)]) == 0
        out[name] = d / name
    return out


def labels(fig):
    return {ln.get_label() for ax in fig.axes for ln in ax.get_lines() if not ln.get_label().startswith("_")}


def axis_of(fig, signal):
    return next(ax for ax in fig.axes if signal in {ln.get_label() for ln in ax.get_lines()})


def test_plot_draws_exactly_the_recorded_signals(runs):
    import matplotlib.pyplot as plt

    from cosim.viz.plotting import draw_result

    some = Result.load(runs["some"])
    assert set(some.names) == {"x", "y", "u2"}
    fig = draw_result(some)
    try:
        drawn = {lb for lb in labels(fig) if "off scale" not in lb}
        assert drawn == {"x", "y", "u2"}
        assert len(fig.axes) == 2  # position and moment; no empty panels
    finally:
        plt.close(fig)
    assert Image.open(runs["some"] / "plot.png").size[0] == 1200

    full = Result.load(runs["full"])
    fig = draw_result(full)
    try:
        # every recorded signal except the disturbances, which are zero here and named in the footer
        assert {lb for lb in labels(fig) if "off scale" not in lb} == set(full.names) - {
            "wind_fx", "wind_fy", "torque_dist"}
        assert any("wind_fx, wind_fy, torque_dist: 0 throughout" in t.get_text() for t in fig.texts)
    finally:
        plt.close(fig)


def test_u2_kick_is_clipped_and_the_clipping_is_reported(runs):
    import matplotlib.pyplot as plt

    from cosim.viz.plotting import draw_result

    r = Result.load(runs["full"])
    u2, t = r["u2"], r.time
    assert u2[0] < -10  # the one-sample derivative kick of the finite-difference phidot_des
    rest = u2[1:]
    fig = draw_result(r)
    try:
        ax = axis_of(fig, "u2")
        lo, hi = ax.get_ylim()
        assert lo > u2[0]  # the kick is off scale ...
        assert lo <= rest.min() and hi >= rest.max()  # ... every other sample is on it
        assert hi - lo < 0.2 * (rest.max() - rest.min()) + (rest.max() - rest.min())  # scaled to the flight
        assert "clipped at 99.5th" in ax.get_ylabel() and "N m" in ax.get_ylabel()
        marks = [ln for ln in ax.get_lines() if "off scale" in ln.get_label()]
        assert len(marks) == 1 and "-20.1" in marks[0].get_label() and "at 0 s" in marks[0].get_label()
        assert np.allclose(marks[0].get_xdata(), [t[0]])
        # a large but real transient is not clipped: phi keeps its whole range
        ax = axis_of(fig, "phi")
        lo, hi = ax.get_ylim()
        shown = t <= ax.get_xlim()[1]
        assert lo <= r["phi"][shown].min() and hi >= r["phi"][shown].max()
        assert "clipped" not in ax.get_ylabel()
    finally:
        plt.close(fig)


def test_robust_limits_against_literal_values():
    from cosim.viz.plotting import robust_limits

    s = np.sin(np.linspace(0, 2 * np.pi, 1001))
    assert robust_limits([s]) == pytest.approx((-1.0, 1.0, 0), abs=1e-6)
    kicked = s.copy()
    kicked[0] = -20.0
    lo, hi, n = robust_limits([kicked])
    assert n == 1 and lo == pytest.approx(-1.0, abs=1e-6) and hi == pytest.approx(1.0, abs=1e-6)
    # a step is not an outlier: 30 % of the samples at 5
    step = np.where(np.arange(1000) < 300, 5.0, 0.0)
    assert robust_limits([step]) == (0.0, 5.0, 0)


def test_units_fonts_size_and_time_axis(runs):
    import matplotlib.pyplot as plt

    from cosim.viz.plotting import draw_result

    r = Result.load(runs["full"])
    fig = draw_result(r)
    try:
        assert fig.get_size_inches()[0] * fig.dpi == pytest.approx(1200)
        units = ("(m)", "(m/s)", "(rad)", "(rad/s)", "(N)", "(N m)")
        for ax in fig.axes:
            assert any(u in ax.get_ylabel() for u in units), ax.get_ylabel()
            assert ax.get_legend() is not None
            # the legend sits above the panel, outside the data
            fig.canvas.draw()
            leg = ax.get_legend().get_window_extent()
            assert leg.y0 >= ax.get_window_extent().y1 - 1
        xlabels = [ax.get_xlabel() for ax in fig.axes if ax.get_xlabel()]
        assert xlabels and all("time (s)" in x for x in xlabels)
        sizes = [t.get_fontsize() for ax in fig.axes for t in
                 [ax.yaxis.label, ax.xaxis.label, *ax.get_xticklabels(), *ax.get_yticklabels(),
                  *ax.get_legend().get_texts()]]
        assert min(sizes) >= 10
        # the step settles in about 2 s of the 4 s run: the axis starts at 0 and stops before the end
        t0, t1 = fig.axes[0].get_xlim()
        assert t0 == 0.0 and 1.5 < t1 < 4.0
        assert any("stays within 1 %" in t.get_text() for t in fig.texts)
    finally:
        plt.close(fig)


def test_x_des_is_visible_where_it_equals_y_des(runs):
    import matplotlib.pyplot as plt

    from cosim.viz.plotting import draw_result

    r = Result.load(runs["full"])
    assert np.array_equal(r["x_des"], r["y_des"])
    fig = draw_result(r)
    try:
        ax = axis_of(fig, "x_des")
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        xd, yd = lines["x_des"], lines["y_des"]
        assert xd.get_color() != yd.get_color()
        fig.canvas.draw()
        img = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)
        h = img.shape[0]
        found = {"x_des": 0, "y_des": 0}
        t_end = ax.get_xlim()[1]
        for tt in np.linspace(0.75 * t_end, 0.95 * t_end, 40):  # x, y have settled on 1.0 too, drawn underneath
            c, row = ax.transData.transform((tt, 1.0))
            c, row = int(round(c)), h - int(round(row))
            patch = img[row - 1: row + 2, c]
            for name, ln in (("x_des", xd), ("y_des", yd)):
                rgb = np.array(matplotlib.colors.to_rgb(ln.get_color())) * 255
                found[name] += int((np.abs(patch - rgb).sum(axis=1) < 60).any())
        assert found["x_des"] >= 5 and found["y_des"] >= 5, found
    finally:
        plt.close(fig)


def test_the_panels_come_from_the_model(monkeypatch):
    """The standard plot's panels are the generated model's names grouped by unit (the layout every run plot
    has had), and an input the model adds is drawn in the panel of its unit, or one of its own."""
    from cosim.viz import plotting

    panels, disturbances, style = plotting.model_panels()
    assert panels == (
        (("position (m)", ("x", "y", "x_des", "y_des")), ("angle phi (rad)", ("phi",))),
        (("velocity (m/s)", ("vx", "vy")), ("angular rate omega (rad/s)", ("omega",))),
        (("thrust (N)", ("u1", "u1_cmd", "F1", "F2")), ("moment (N m)", ("u2", "u2_cmd"))),
        (("disturbance force (N)", ("wind_fx", "wind_fy")), ("disturbance torque (N m)", ("torque_dist",))))
    assert disturbances == ("wind_fx", "wind_fy", "torque_dist") and style["x_des"]["drawstyle"] == "steps-post"
    state, commands, others, units = plotting._model()
    monkeypatch.setattr(plotting, "_model", lambda: (state, commands, (*others, "wind_fz", "heat"),
                                                     {**units, "wind_fz": "N", "heat": "W"}))
    panels, disturbances, _ = plotting.model_panels()
    cells = {c[0]: c[1] for row in panels for c in row if c}
    assert cells["disturbance force (N)"] == ("wind_fx", "wind_fy", "wind_fz") and cells["input (W)"] == ("heat",)
    assert disturbances[-2:] == ("wind_fz", "heat")
