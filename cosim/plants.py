"""Plants the master steps: the plant FMU (fmu_plant.plant_fmu.PlantFMU) or its linearisation.

Both offer the same small interface: ``input_names``, ``output_names``,
``step(inputs, t, h) -> outputs``, ``outputs()``, ``reset(parameters, start_time)`` and
``close()``. :class:`LinearPlant` is built from :func:`fmu_plant.dynamics.jacobians` at
hover (the generated Jacobians of the one symbolic model, never a hand-written model).

:func:`acquire_plant` hands out one plant FMU instance per (FMU file, content) and process,
re-initialised with ``fmi2Reset`` for every run (the pool and the reuse policy of
:mod:`fmikit.instance_pool`): each pythonfmu instantiation re-runs the model script and leaves
about 10 KB behind in pythonfmu's wrapper (README, known limitations), so runs and sweeps must not
instantiate per run.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fmikit.errors import SimulationError
from fmikit.instance_pool import POOL, restart
from fmu_plant.core.integrators import substeps
from fmu_plant.dynamics import hover_input, jacobians
from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS, PlantFMU, plant_parameters


def _discretize(A, B, h, method, max_substep):
    """(Ad, Bd) of x+ = Ad x + Bd u for x' = A x + B u with u held over h.

    ``method="exact"``: the zero-order-hold matrix exponential. ``"euler"``/``"rk4"``: the
    matrices that the plant's fixed-step integrator with sub-steps of at most
    ``max_substep`` produces on this linear system (the same integrator, exactly).
    """
    n, m = B.shape
    if method == "exact":
        from scipy.linalg import expm

        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = A * h, B * h
        E = expm(M)
        return E[:n, :n], E[:n, n:]
    k = substeps(h, max_substep)
    hs = h / k
    eye = np.eye(n)
    Ah = A * hs
    if method == "euler":
        P, Q = eye + Ah, eye * hs
    elif method == "rk4":
        A2 = Ah @ Ah
        A3 = A2 @ Ah
        P = eye + Ah + A2 / 2 + A3 / 6 + A3 @ Ah / 24
        Q = hs * (eye + Ah / 2 + A2 / 6 + A3 / 24)
    else:
        raise ValueError(f"linear plant: unknown integration method {method!r}")
    Ps, Bs = P, Q @ B
    Ad, Bd = eye.copy(), np.zeros_like(B)
    for _ in range(k):
        Ad, Bd = Ps @ Ad, Ps @ Bd + Bs
    return Ad, Bd


class LinearPlant:
    """The plant linearised about hover (phi = 0, u1 = m g), stepped like the FMU.

    x' = A (x - x_eq) + B (u - u_eq) with x_eq = 0 (the equilibrium holds at any position, so
    positions are deviations from the origin) and u_eq the hover input (:func:`fmu_plant.dynamics.hover_input`
    for the commands, 0 for every other input of the generated model: the disturbances).

    Args:
        params: PlantParams
        x0: initial state (one value per state of the generated model)
        method: "exact" (ZOH matrix exponential) or "rk4"/"euler" (the plant's integrator)
        max_substep: longest integrator sub-step (integrator methods)
    """

    input_names = PLANT_INPUTS
    output_names = PLANT_OUTPUTS
    kind = "linear"

    def __init__(self, params, x0=None, method="exact", max_substep=1e-3):
        self.params = params
        self.method = method
        self.max_substep = float(max_substep)
        hover = hover_input(params)
        u_eq = np.concatenate([hover, np.zeros(len(PLANT_INPUTS) - len(hover))])
        self.A, self.B, _ = jacobians(np.zeros(len(PLANT_OUTPUTS)), u_eq, params)
        self.u_eq = u_eq
        self._cache = {}
        self.time = 0.0
        self._x0 = np.zeros(len(PLANT_OUTPUTS)) if x0 is None else np.array(x0, dtype=float)
        self.x = self._x0.copy()

    def matrices(self, h):
        key = round(h, 15)
        if key not in self._cache:
            self._cache[key] = _discretize(self.A, self.B, h, self.method, self.max_substep)
        return self._cache[key]

    def reset(self, parameters=None, start_time=0.0):
        self.x = self._x0.copy()
        self.time = float(start_time)

    def step(self, inputs, t, h):
        Ad, Bd = self.matrices(h)
        self.time = t
        x = Ad @ self.x + Bd @ (np.asarray(inputs, dtype=float) - self.u_eq)
        out = x.tolist()
        if not math.isfinite(sum(out)):
            bad = next(n for n, v in zip(self.output_names, out) if not math.isfinite(v))
            raise SimulationError(f"linear plant: state {bad} became non-finite in the step from t = {t:.6g} s",
                                  time=t, signal=bad)
        self.x = x
        self.time = t + h
        return out

    def outputs(self):
        return self.x.tolist()

    def close(self):
        pass


# ------------------------------------------------------------ FMU pool
def acquire_plant(path, params, x0, integrator, max_substep, start_time=0.0):
    """An initialised PlantFMU for ``path``: the process's pooled instance restarted (fmi2Reset and the
    start values, :mod:`fmikit.instance_pool`), when free; a new one otherwise.

    Returns (plant, release): call ``release(plant, ok)`` when the run is over; a plant
    whose run failed is reset on its next use (fmi2Reset clears the failed state), one
    that cannot be reset is closed and replaced.
    """
    path = Path(path)
    start = plant_parameters(params, x0, integrator, max_substep)
    return POOL.acquire(
        path, "plant",
        lambda: PlantFMU(path, params=params, x0=x0, integrator=integrator, max_substep=max_substep,
                         instance_name="plant", start_time=start_time),
        lambda plant: restart(plant, start, start_time))


def close_pool():
    """Free every pooled FMU instance (also called at interpreter exit)."""
    POOL.close()
