"""`quadcosim report` end to end: every file, every reproduced number within tolerance."""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import pytest

from analysis.report import errata_link
from fmu_plant.build import sha256
from fmu_plant.core.params import PlantParams
from quadcosim.cli import main

ROOT = Path(__file__).resolve().parent.parent
FIGURES = [
    "fig_open_loop_thrust_sine.png", "fig_open_sine_u2.png", "fig_open_loop_thrust_step.png",
    "fig_open_loop_moment_step.png", "fig_open_loop_hover_moment_step.png", "fig_open_step_u2.png",
    "fig_linear_failure_x.png", "fig_linear_failure_angle.png", "fig_amplitude_error.png",
    "fig_closed_step_x.png", "fig_closed_step_y.png", "fig_closed_step_xy.png",
    "fig_recover_phi_-0.5.png", "fig_recover_phi_1.png",
]
#: the paper's Tables II and III (overshoot %, rise time in s: its "ms" digits are hundredths of a second)
PUBLISHED = {
    ("linear", "x"): {"overshoot": 11.78, "rise_time_paper": 0.315},
    ("linear", "y"): {"overshoot": 7.78, "rise_time_paper": 0.321},
    ("nonlinear", "x"): {"overshoot": 20.83, "rise_time_paper": 0.289},
    ("nonlinear", "y"): {"overshoot": 3.16, "rise_time_paper": 0.400},
}
#: the reproduction's tolerances: overshoot in percentage points, rise time in seconds
TOLERANCE = {"overshoot": 0.05, "rise_time_paper": 0.002}


def _generate(out, fmu):
    assert main(["report", "--out", str(out), "--fmu", str(fmu), "--quiet"]) == 0


@pytest.fixture(scope="module")
def report(tmp_path_factory, plant_fmu):
    out = tmp_path_factory.mktemp("report")
    _generate(out, plant_fmu)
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


def test_evidence_values(report, plant_fmu):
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
    assert meta["fmu"] == Path(plant_fmu).name
    assert meta["fmu_sha256"] == sha256(plant_fmu)


def test_outputs_hold_no_paths_no_times_and_regenerate_identically(report, plant_fmu, tmp_path):
    """What is committed (results/report) leaves git status clean when regenerated."""
    out, _, meta, md = report
    for name in ("REPORT.md", "values.json"):
        text = (out / name).read_text()
        for path in (out, ROOT, Path(plant_fmu).parent):
            assert str(path) not in text, f"{name} holds the absolute path {path}"
        assert not re.search(r"\d{4}-\d\d-\d\dT\d\d:\d\d", text), f"{name} holds a timestamp"
        assert not re.search(r"timings?|\bin \d+\.\d s\b", text), f"{name} holds timings"
    assert set(meta) == {"fmu", "fmu_sha256", "versions", "scenario_dir", "paper_mode_overrides", "runs"}
    again = tmp_path / "again"
    _generate(again, plant_fmu)
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(p.name for p in again.iterdir())
    for name in names:
        assert (out / name).read_bytes() == (again / name).read_bytes(), f"{name} differs between two runs"


def test_figures_are_readable_at_their_size(report):
    out = report[0]
    for name in FIGURES:
        width, height = struct.unpack(">II", (out / name).read_bytes()[16:24])  # PNG IHDR
        assert 1100 <= width <= 1300 and 350 <= height <= 700, (name, width, height)


def test_rise_time_wording(report):
    md = report[3]
    assert "(= 0.315 s)" not in md and "31.5 ms = 0.315 s" not in md
    assert "0.315 s; printed 31.5 ms" in md
    assert "hundredths of a second" in md


ERRATA = ROOT / "docs" / "errata.md"
#: `name.mode` = number (unit) in docs/errata.md
QUOTE = re.compile(r"`([A-Za-z0-9_\-]+)\.(paper_mode|accurate|linear|theory)` = (-?\d+(?:\.(\d+))?(?:e([-+]\d+))?)")


def test_report_links_to_the_errata(report):
    out, _, _, md = report
    links = re.findall(r"\]\(([^)]*errata\.md)\)", md)
    assert len(links) == 2 and "ERRATA.md" not in md
    assert set(links) == {"docs/errata.md"}  # a report outside the project: the project-relative path
    committed = ROOT / "results" / "report"
    link = errata_link(committed)
    assert link == "../../docs/errata.md" and (committed / link).resolve() == ERRATA.resolve()
    assert f"]({link})" in (committed / "REPORT.md").read_text()


def test_errata_doc_numbers_are_the_reports(report):
    """Every number docs/errata.md quotes as `name.mode` = value is the report's, to its printed digits."""
    _, v, _, md = report
    text = ERRATA.read_text()
    for item in range(1, 11):
        assert re.search(rf"^## {item}\. ", text, re.M), f"erratum {item} missing from docs/errata.md"
    quotes = QUOTE.findall(text)
    assert len(quotes) >= 20
    for name, mode, number, decimals, exponent in quotes:
        tol = 0.5 * 10.0 ** (int(exponent or 0) - len(decimals))
        assert v[name][mode] == pytest.approx(float(number), abs=tol * (1 + 1e-9)), f"{name}.{mode} = {number}"
    # the doc's literal rise times, independent of the code's table
    assert "0.315 s" in text and "hundredths of a second" in text
