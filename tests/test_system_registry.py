"""One registry of controller kinds (docs/decisions.md, "Systems and registries"): a kind added with one register_controller call validates in
scenario files (unknown keys refused, did-you-mean), builds, runs, appears in the messages' list of kinds and
as a system block type. Run in a subprocess: the registry is process-wide."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CODE = r'''
import json
from typing import Literal
from controllers.sources import Constant
from cosim.blocks import register_controller
from cosim.schema import Pos, StrictModel
from cosim.scenario import check_scenario, load_scenario
from cosim.master import run_scenario

before = check_scenario({"name": "b", "duration": 0.05, "controller": {"type": "bang"}})

class BangConfig(StrictModel):
    type: Literal["bang"]
    level: Pos = 2.0

def bang_blocks(scenario, outputs, plant_fmu=None):
    return [Constant(outputs[0], scenario.controller.level, name="bang_u1"),
            Constant(outputs[1], 0.0, name="bang_u2")]

register_controller("bang", bang_blocks, BangConfig, reads_setpoint=False)
sc = load_scenario({"name": "b", "duration": 0.05, "plant": {"kind": "linear"},
                    "controller": {"type": "bang", "level": 3.0}})
r = run_scenario(sc)
typo = check_scenario({"name": "b", "duration": 0.05, "controller": {"type": "bang", "levl": 3.0}})
wrong = check_scenario({"name": "b", "duration": 0.05, "controller": {"type": "bangg"}})
limited = check_scenario({"name": "b", "duration": 0.05, "controller": {"type": "bang"},
                          "output": {"signals": ["x_des"]}})
from cosim.system.blocks import block_types
print(json.dumps({"before": before, "u1": float(r["u1"][-1]), "names": list(r.names), "typo": typo,
                  "wrong": wrong, "limited": limited, "blocks": list(block_types())}))
'''


def test_a_new_controller_kind_is_one_call():
    p = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["before"] and "got 'bang'" in out["before"][0]
    assert out["u1"] == 3.0 and "x_des" not in out["names"]  # reads_setpoint=False: no setpoint block
    assert out["typo"] == ["controller.levl: unknown key (allowed: type, level); did you mean 'level'?"]
    assert "'bang'" in out["wrong"][0] and "'mpc'" in out["wrong"][0]  # the list of kinds includes the new one
    assert out["limited"] and "unknown signal 'x_des'" in out["limited"][0]
    assert "bang" not in out["blocks"]  # a kind that reads no signals is no block type (its inputs are sources)
