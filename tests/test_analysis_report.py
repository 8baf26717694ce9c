"""`quadcosim report` end to end: every file, every reproduced number within tolerance."""

from __future__ import annotations

import json

import pytest

from analysis.report.numbers import TOLERANCE
from analysis.report.runs import FIGURE_RUNS
from fmu_plant.build import sha256
from fmu_plant.core.params import PlantParams
from fmu_plant.paper import PUBLISHED
from quadcosim.cli import main

FIGURES = [
    "fig_open_loop_thrust_sine.png", "fig_open_sine_u2.png", "fig_open_loop_thrust_step.png",
    "fig_open_loop_moment_step.png", "fig_open_loop_hover_moment_step.png", "fig_open_step_u2.png",
    "fig_linear_failure_x.png", "fig_linear_failure_angle.png", "fig_amplitude_error.png",
    *[f"fig_{n}.png" for n in FIGURE_RUNS], "fig_recover_phi_-0.5.png", "fig_recover_phi_1.png",
]


@pytest.fixture(scope="module")
def report(tmp_path_factory, plant_fmu):
    out = tmp_path_factory.mktemp("report")
    assert main(["report", "--out", str(out), "--fmu", str(plant_fmu), "--quiet"]) == 0
    values = json.loads((out / "values.json").read_text())
    return out, values["values"], values["metadata"], (out / "REPORT.md").read_text()


def test_every_file_exists_and_is_small(report):
    out, _, _, md = report
    total = 0
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"]({name})" in md, f"{name} not in REPORT.md"
        total += len(data)
    assert total < 1_000_000
    assert sorted(p.name for p in out.glob("*.png")) == sorted(FIGURES)
    assert not list(out.glob(".*.tmp"))  # atomic writes left nothing behind


@pytest.mark.parametrize("key", sorted(PUBLISHED))
def test_published_tables_reproduced_in_paper_mode(report, key):
    _, v, _, md = report
    name = f"{key[0]}_{key[1]}"
    os_, rise = v[f"{name}_overshoot"], v[f"{name}_rise_time_paper"]
    assert os_["paper_mode"] == pytest.approx(PUBLISHED[key]["overshoot"], abs=TOLERANCE["overshoot"])
    assert rise["paper_mode"] == pytest.approx(PUBLISHED[key]["rise_time_paper"], abs=TOLERANCE["rise_time_paper"])
    # the accurate values are reported beside them and differ (RK4, g = 9.8), but not wildly
    assert os_["accurate"] != os_["paper_mode"]
    assert os_["accurate"] == pytest.approx(os_["paper_mode"], abs=1.5)
    assert f"{PUBLISHED[key]['overshoot']} %" in md


def test_linear_numbers_agree_with_python_control(report):
    _, v, _, _ = report
    for axis in ("x", "y"):
        # 1 ms sample-and-hold (half a sample of delay) against the continuous loop: 0.1 pp
        assert v[f"linear_{axis}_overshoot"]["accurate"] == pytest.approx(
            v[f"linear_continuous_{axis}_overshoot"]["accurate"], abs=0.1)
        assert v[f"linear_{axis}_rise_time_10_90"]["accurate"] == pytest.approx(
            v[f"linear_continuous_{axis}_rise_10_90"]["accurate"], abs=2e-3)
    assert v["closed_loop_stable_corrected"]["accurate"] is True
    assert v["closed_loop_max_real_pole_printed_sign"]["accurate"] > 1.0
    assert v["closed_loop_max_real_pole_phidot_zero"]["accurate"] > 0.0
    assert v["closed_loop_min_wn"]["accurate"] > 5.0
    assert v["spec_linear_x"]["accurate"] and v["spec_linear_y"]["accurate"]
    assert not v["spec_nonlinear_x"]["accurate"]  # 21.9 % > 16 %: the paper's conclusion


def test_evidence_values(report):
    _, v, meta, md = report
    p = PlantParams()
    assert v["linearisation_max_abs_difference"]["accurate"] < 1e-5
    assert v["H_x_u2_gain"]["accurate"] == pytest.approx(-39200.0, rel=1e-9)
    assert v["H_y_u1_gain"]["accurate"] == pytest.approx(50 / 9, rel=1e-9)
    pi_t = v["phi_pi_crossing_time"]
    assert pi_t["accurate"] == pytest.approx(pi_t["theory"], abs=1e-3)  # atol = dt
    assert v["amplitude_error_small"]["accurate"] == pytest.approx(v["amplitude_error_small"]["theory"], rel=0.01)
    assert v["amplitude_error_large"]["accurate"] > 0.5
    assert v["peak_abs_phi_step_x"]["paper_mode"] > 2.0  # ERRATA item 9
    assert v["nonlinear_x_only_overshoot"]["paper_mode"] < 16.0  # item 7: not the 20.83 % of Table III
    assert v["attitude_gains_kp2_kd2_peak_abs_phi"]["paper_mode"] > 1e3  # item 4: diverges
    assert v["paper_mode_overrides_consistency"]["paper_mode"] == v["paper_mode_overrides_consistency"]["accurate"]
    assert v["open_loop_open_loop_moment_step_x_final"]["accurate"] == 0.0  # item 8: u1 = 0, no x motion
    assert v["open_loop_open_loop_moment_step_x_final"]["linear"] == pytest.approx(-p.g / p.J / 24, rel=1e-3)
    for name in ("recover_phi_-0.5", "recover_phi_1"):  # "quickly comes back to equilibrium"
        for mode in ("paper_mode", "accurate"):
            assert 0.0 < v[f"{name}_recovery_time"][mode] < 3.0
    assert "## Every number of the paper" in md
    for item in range(1, 11):
        assert f"\n| {item} | " in md, f"erratum {item} missing"
    assert meta["fmu_sha256"] == sha256(meta["fmu"])
    assert set(meta["timings_s"]) >= {"linear_model", "open_loop", "closed_loop_runs", "total"}
