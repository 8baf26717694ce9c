"""The benchmark and study figures show what they claim (checked on the figure's data, not its pixels):
every plotted value inside the axes, the threshold lines labelled, the tracking error over time ranked as the
RMSE, a Pareto front near zero spread out, colour-blind-safe outcome colours with a legend."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from cosim.studies.controllers_report import (
    COLORS,
    log_limits,
    random_goal_figure,
    tracking_error,
    tracking_figure,
)

OKABE_ITO = {"#000000", "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7", "#999999"}


def _results(errors: dict) -> dict:
    per = {n: [{"final_error": e} for e in v] for n, v in errors.items()}
    summ = {n: {"success_5cm": int(np.sum(np.asarray(v) < 0.05)), "success_2cm": 0} for n, v in errors.items()}
    return {"per_episode": {"nominal": per}, "random": {"nominal": summ}}


@pytest.mark.parametrize("failed", [False, True])
def test_random_goal_figure_shows_every_value_and_labels_thresholds(failed):
    errors = {"PD": [1e-10, 3e-9, 2e-8, 0.0], "PID": [1e-3, 0.2, 4e4, np.inf if failed else 1.0],
              "MPC": [1e-6, 2e-6, 3e-6, np.nan if failed else 4e-6]}
    fig = random_goal_figure(_results(errors), "nominal", list(errors))
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    curves = [ln for ln in ax.get_lines() if ln.get_label().split(" ")[0] in errors]
    assert len(curves) == 3
    for ln in curves:
        y = np.asarray(ln.get_ydata(), dtype=float)
        assert np.all(np.isfinite(y)) and np.all(y > lo) and np.all(y < hi), (ln.get_label(), y, lo, hi)
    # the smallest error keeps its value (not clipped to a fixed 1e-6 floor)
    pd_line = next(ln for ln in curves if ln.get_label().startswith("PD"))
    assert 1e-10 in np.asarray(pd_line.get_ydata())
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("5 cm" in t and "threshold" in t for t in labels)
    assert any("2 cm" in t and "threshold" in t for t in labels)
    hlines = {round(float(ln.get_ydata()[0]), 6): ln.get_label() for ln in ax.get_lines()
              if len(set(ln.get_ydata())) == 1 and ln not in curves}
    assert "5 cm" in hlines[0.05] and "2 cm" in hlines[0.02]
    assert any("below the floor" in t or "at the floor" in t for t in labels)  # the 0.0 error
    assert any("failed" in t for t in labels) == failed


def test_log_limits_include_values_and_thresholds():
    lo, hi = log_limits([1e-9, 0.0, np.nan, 3.0], [0.05])
    assert lo < 1e-9 and hi > 3.0
    lo, hi = log_limits([1e-4], [0.05, 0.02])
    assert lo < 1e-4 and hi > 0.05


class _Series(dict):
    def __init__(self, time, **cols):
        super().__init__(cols)
        self.time = time


def test_tracking_figure_has_the_error_over_time_ranked_as_rmse():
    t = np.linspace(0, 8, 801)
    w = 2 * np.pi / 4
    series, results = {}, {"circle": {}}
    for n, lag in (("PD", 0.3), ("PID", 0.02), ("PPO", 0.15)):
        r = _Series(t, x_des=0.5 * np.cos(w * t), y_des=1 + 0.5 * np.sin(w * t),
                    x=0.5 * np.cos(w * (t - lag)), y=1 + 0.5 * np.sin(w * (t - lag)))
        series[("circle", n)] = r
        results["circle"][n] = {"rmse": float(np.sqrt(np.mean(tracking_error(r)[t >= 4] ** 2)))}
    names = ["PD", "PID", "PPO"]
    fig = tracking_figure(results, series, "circle", names, lap_start=4.0)
    path_ax, err_ax = fig.axes[:2]
    assert err_ax.get_xlabel() == "time (s)" and "error" in err_ax.get_ylabel()
    assert len([ln for ln in path_ax.get_lines()]) == 4  # the reference and each controller's path
    lo, hi = err_ax.get_ylim()
    mean_err = {}
    for ln in err_ax.get_lines():
        n = ln.get_label().split(" ")[0]
        y = np.asarray(ln.get_ydata())
        assert np.all((y >= lo) & (y <= hi))
        assert ln.get_color() == COLORS[n]
        mean_err[n] = float(np.sqrt(np.mean(y[np.asarray(ln.get_xdata()) >= 4] ** 2)))
    assert sorted(mean_err, key=mean_err.get) == sorted(names, key=lambda n: results["circle"][n]["rmse"])
    for n in names:
        assert mean_err[n] == pytest.approx(results["circle"][n]["rmse"], rel=1e-9)


def test_controller_colours_are_colour_blind_safe():
    assert {c.upper() for c in COLORS.values()} <= OKABE_ITO


pd = pytest.importorskip("pandas", reason="the studies need the studies extra: pip install \"quadcosim[studies]\"")


def test_pareto_front_near_zero_is_spread_out():
    from cosim.studies.plots import _pareto, front_scale

    rng = np.random.default_rng(0)
    over = np.concatenate([[0.0, 2e-4, 5e-4, 0.012, 0.23, 0.53], rng.uniform(1, 90, 60)])
    settle = np.concatenate([[2.3, 1.8, 1.4, 1.05, 1.02, 0.78], rng.uniform(0.9, 4, 60)])
    df = pd.DataFrame({"point_id": np.arange(len(over)), "k": np.arange(len(over), dtype=float),
                       "status": "ok", "o": over, "s": settle})
    fig, summary = _pareto(SimpleNamespace(name="t", description="t", paths=["k"]), df, {"x": "o", "y": "s"})
    ax = fig.axes[0]
    assert ax.get_xscale() == "symlog" and ax.get_yscale() == "linear"
    assert "symlog" in ax.get_xlabel()
    front = np.array([[p["x"], p["y"]] for p in summary["front"]])
    px = ax.transData.transform(front)[:, 0]
    x0, x1 = ax.get_window_extent().x0, ax.get_window_extent().x1
    assert (px.max() - px.min()) > 0.3 * (x1 - x0)  # the front covers a third of the width, not a vertical line
    xl = ax.get_xlim()
    assert xl[0] <= over.min() and xl[1] >= over.max()
    assert front_scale([0, 10, 50], [0, 10, 50]) == ("linear", {})


def test_outcome_colours_cvd_safe_with_legend():
    from matplotlib.colors import to_hex

    from cosim.studies.plots import OUTCOME_COLORS, _roa, _robustness

    assert [to_hex(c).upper() for c in OUTCOME_COLORS] == ["#595959", "#E69F00", "#0072B2"]  # grey, Okabe-Ito
    phi, omega = np.meshgrid([-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0])
    df = pd.DataFrame({"initial_state.phi": phi.ravel(), "initial_state.omega": omega.ravel(), "status": "ok",
                       "success": [True, False] * 4 + [True], "recovery_time": 1.0})
    spec = {"x": "initial_state.phi", "y": "initial_state.omega", "settling": "recovery_time"}
    fig, _ = _roa(SimpleNamespace(name="t", description="t"), df, spec)
    a1 = fig.axes[0]
    cmap = a1.collections[0].get_cmap()
    assert [to_hex(cmap(i)) for i in range(cmap.N)] == [to_hex(c) for c in OUTCOME_COLORS]
    legend = {t.get_text(): to_hex(h.get_facecolor()) for t, h in
              zip(a1.get_legend().get_texts(), a1.get_legend().legend_handles)}
    assert legend == {"recovered": to_hex(OUTCOME_COLORS[2]), "not recovered": to_hex(OUTCOME_COLORS[1]),
                      "run failed": to_hex(OUTCOME_COLORS[0])}
    df2 = pd.DataFrame({"point_id": [0, 1], "m": [0.1, 0.2], "J": [1.0, 2.0], "status": "ok",
                        "success": [True, False], "w": [0.1, 0.2]})
    fig, _ = _robustness(SimpleNamespace(name="t", description="t", paths=["m"]), df2, {"x": "m", "y": "J", "worst": "w"})
    cols = {to_hex(c.get_facecolor()[0]) for c in fig.axes[0].collections}
    assert cols == {to_hex(OUTCOME_COLORS[1]), to_hex(OUTCOME_COLORS[2])}
