"""Study plots people read (docs/decisions.md, "The newcomer's path"): axes in words with units, a colour scale not stretched by the origin."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

pd = pytest.importorskip("pandas", reason="the studies need the studies extra: pip install \"quadcosim[studies]\"")

from cosim.studies.plots import _roa, _robustness, axis_label  # noqa: E402


def test_axis_labels_have_words_and_units():
    assert axis_label("initial_state.phi") == "initial angle phi (rad)"
    assert axis_label("initial_state.omega") == "initial rate omega (rad/s)"
    assert axis_label("plant.params.J") == "inertia J (kg m²)"
    assert axis_label("recovery_time") == "recovery time (s)"
    assert axis_label("controller.gains.kp_x") == "gain kp_x"
    assert axis_label("initial_state.phi", {"x_label": "tilt (deg)"}, "x") == "tilt (deg)"


def test_region_of_attraction_axes_and_colour_scale():
    phi, omega = np.meshgrid([-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0])
    rec = np.hypot(phi, omega).ravel()  # the origin starts settled: 0 s
    df = pd.DataFrame({"initial_state.phi": phi.ravel(), "initial_state.omega": omega.ravel(),
                       "status": "ok", "success": True, "recovery_time": 0.5 + rec})
    df.loc[4, "recovery_time"] = 0.0
    spec = {"x": "initial_state.phi", "y": "initial_state.omega", "settling": "recovery_time"}
    fig, summary = _roa(SimpleNamespace(name="t", description="t"), df, spec)
    a1, a2 = fig.axes[:2]
    assert a1.get_xlabel() == a2.get_xlabel() == "initial angle phi (rad)"
    assert a1.get_ylabel() == "initial rate omega (rad/s)"
    mesh = a2.collections[0]
    assert mesh.norm.vmin == pytest.approx(1.5)  # the smallest time > 0 (phi = +-1, omega = 0), not the origin's 0
    assert mesh.norm.vmax == pytest.approx(0.5 + np.hypot(1, 2))
    assert "recovery time (s)" in [a.get_ylabel() for a in fig.axes]  # the colour bar
    assert summary["recovered"] == 9


def test_robustness_axes():
    df = pd.DataFrame({"point_id": [0, 1, 2], "plant.params.m": [0.15, 0.18, 0.21], "plant.params.J": [2e-4, 2.5e-4, 3e-4],
                       "status": "ok", "success": [True, True, False], "peak_abs_phi": [0.1, 0.2, 0.4]})
    spec = {"x": "plant.params.m", "y": "plant.params.J", "worst": "peak_abs_phi"}
    fig, summary = _robustness(SimpleNamespace(name="t", description="t", paths=["plant.params.m"]), df, spec)
    a1, a2 = fig.axes[:2]
    assert (a1.get_xlabel(), a1.get_ylabel()) == ("mass m (kg)", "inertia J (kg m²)")
    assert a2.get_xlabel() == "peak |phi| (rad)"
    assert summary["successes"] == 2
