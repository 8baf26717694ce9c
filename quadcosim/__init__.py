"""quadcosim: a planar quadrotor as an FMI 2.0 co-simulation FMU, with a co-simulation master,
PD control, linear analysis and reinforcement learning.

This package is the face of the project: the documented Python API below and the ``quadcosim``
command line (:mod:`quadcosim.cli`). No other package of the project imports it. Every name is
loaded on first use (PEP 562), so ``import quadcosim`` is cheap and pulls in only what you touch.

Example:

```python
import quadcosim
r = quadcosim.run_scenario("scenarios/paper/step_xy.yaml")
print(quadcosim.compute_metrics(r))
```

## API

| name | what it is | lives in |
|---|---|---|
| `load_scenario(path_or_mapping)` | read and validate a YAML scenario; a `Scenario` (raises `ScenarioError` listing every problem) | `cosim.scenario` |
| `check_scenario(path_or_mapping)` | the problems of a scenario, an empty list when it is valid | `cosim.scenario` |
| `Scenario` | the validated scenario model (`with_changes({"a.b[0].c": v})`, `to_dict()`) | `cosim.scenario` |
| `run_scenario(scenario, fmu_path=None)` | run a scenario (path, mapping or `Scenario`) through the co-simulation master; a `Result` | `cosim.master` |
| `Master` | the fixed-step co-simulation master (plant FMU + controller blocks) | `cosim.master` |
| `Result` | one run's signals (`time`, `columns`), `metadata`; `save(dir)`, `Result.load(dir)` | `cosim.result` |
| `compute_metrics(result, scenario=None)` | step metrics (overshoot %, rise and settling times, ...) of a result | `cosim.metrics` |
| `PlantParams` | the plant's physical parameters (Table I of the paper by default) | `fmu_plant.core` |
| `dynamics(t, x, u, params=None)` | dx/dt of the planar quadrotor, the one implementation of its equations | `fmu_plant.dynamics` |
| `build_fmu(out, check=True)` | build the pythonfmu plant FMU; its path | `fmu_plant.python_build` |
| `build_native_fmu(out, check=True, cc=None)` | build the native C plant FMU; its path | `fmu_plant.native_build` |
| `ENV_ID` | the Gymnasium id `"quadcosim/PlanarQuadrotor-v0"`; asking for it imports `rl`, which registers the env | `rl.env` |
| `make_env(**kwargs)` | `gymnasium.make(ENV_ID, **kwargs)` | `rl` |
| `FMUEnv(fmu_path, actions=..., observations=..., ...)` | a Gymnasium env over any FMI 2.0 co-simulation FMU by variable names, or `FMUEnv(config="env.yaml")` (docs/rl.md) | `rl.fmu_env` |
| `__version__` | the package version | `fmu_plant` |

Errors the project raises derive from `fmikit.errors.QuadcosimError`.
"""

from __future__ import annotations

import importlib

#: public name -> module it is loaded from
_EXPORTS = {
    "load_scenario": "cosim.scenario",
    "check_scenario": "cosim.scenario",
    "Scenario": "cosim.scenario",
    "run_scenario": "cosim.master",
    "Master": "cosim.master",
    "Result": "cosim.result",
    "compute_metrics": "cosim.metrics",
    "PlantParams": "fmu_plant.core",
    "dynamics": "fmu_plant.dynamics",
    "build_fmu": "fmu_plant.python_build",
    "build_native_fmu": "fmu_plant.native_build",
    "ENV_ID": "rl",  # importing rl registers the environment under this id
    "FMUEnv": "rl",
    "__version__": "fmu_plant",
}

__all__ = sorted([*_EXPORTS, "make_env"])


def make_env(**kwargs):
    """``gymnasium.make(ENV_ID, **kwargs)``: the planar quadrotor environment (imports :mod:`rl`)."""
    import gymnasium

    import rl

    return gymnasium.make(rl.ENV_ID, **kwargs)


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'quadcosim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # cache: __getattr__ is not called again for this name
    return value


def __dir__():
    return sorted({*globals(), *__all__})
