"""Building the command line imports none of the heavy co-simulation modules: every quadcosim command
(and the sweep's worker fork server, started right after) starts without them (issue 11's sweep overhead)."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("scipy", "pydantic", "cosim.scenario", "cosim.blocks", "cosim.master", "pandas", "dask", "matplotlib",
         "control", "torch")


def test_building_the_parser_imports_no_heavy_module():
    code = ("import json, sys; import quadcosim.cli as c; c.build_parser(); "
            f"print(json.dumps([m for m in {list(HEAVY)!r} if m in sys.modules]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == []
