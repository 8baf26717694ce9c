"""A one-off ``quadcosim run-ssp`` of the all-native step_xy package (the compiled loop) imports neither the
scenario model (pydantic, YAML) nor scipy nor the block factory: they were most of its start-up (benchmarks/startup.py
times it; the import-only checks are in test_cli_startup.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from test_cli_startup import NOT_FOR_SSP

from cosim.interop.ssp_export import export_ssp

ROOT = Path(__file__).resolve().parents[1]


def test_run_ssp_of_the_native_package_imports_no_scenario_model_nor_scipy(tmp_path):
    ssp = export_ssp(ROOT / "scenarios" / "paper" / "step_xy.yaml", tmp_path / "step_xy_native.ssp", fmu="native")
    code = ("import json, sys\nimport quadcosim.cli as c\n"
            f"rc = c.main(['run-ssp', {str(ssp)!r}])\n"
            f"print(json.dumps([rc, [m for m in {list(NOT_FOR_SSP)!r} if m in sys.modules]]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "compiled loop" in p.stdout  # (the path measured: every component a native FMU)
    rc, loaded = json.loads(p.stdout.strip().splitlines()[-1])
    assert rc == 0 and loaded == []
    final = {line.split()[0]: float(line.split()[1]) for line in p.stdout.splitlines()[1:-1]
             if len(line.split()) == 3 and line.split()[0] in ("x", "y")}
    assert abs(final["x"] - 1.0) < 1e-6 and abs(final["y"] - 1.0) < 1e-6  # the PD reached its setpoint (1, 1)
