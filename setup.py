"""Build hook only (the project is configured in pyproject.toml).

The wheel carries the project's data as package data of ``cosim`` (read by :mod:`cosim.resources` with
importlib.resources): ``scenarios/`` -> ``cosim/data/scenarios/`` and the committed PPO policies
(``results/ppo/policy``, ``results/ppo/robust/policy``) -> ``cosim/data/policies/{ppo,ppo_robust}/``.
They stay where they are in the source tree, so the README's ``scenarios/...`` paths keep working there; an
editable install reads them in place (nothing is copied).
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
DATA = {"scenarios": "scenarios", "results/ppo/policy": "policies/ppo",
        "results/ppo/robust/policy": "policies/ppo_robust", "results/ppo/track/policy": "policies/ppo_track",
        "results/ppo/evaluation.json": "ppo/evaluation.json"}  # the benchmark's random goals (one file)
SUFFIXES = {".yaml", ".csv", ".md", ".json", ".npz"}


class build_py_with_data(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for source, target in DATA.items():
            src = HERE / source
            if not src.exists():
                raise SystemExit(f"setup.py: {source} is missing: the wheel needs it")
            dest = Path(self.build_lib) / "cosim" / "data" / target
            if src.is_file():
                dest.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, dest)
                continue
            for f in sorted(src.rglob("*")):
                if f.is_file() and f.suffix in SUFFIXES and "__pycache__" not in f.parts:
                    out = dest / f.relative_to(src)
                    out.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(f, out)


setup(cmdclass={"build_py": build_py_with_data})
