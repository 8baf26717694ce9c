"""Third hardening round, silent wrong results: a policy whose observation turns non-finite stops with the
policy FMU's own error (not "motors off": min(1, max(-1, nan)) is -1); an MPC that never solved stops the run
naming OSQP's status instead of flying its fallback and saying so only in a column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fmikit.errors import SimulationError

ROOT = Path(__file__).resolve().parents[1]
POLICY = ROOT / "results" / "ppo" / "policy"


def _overflowing_inputs():
    """x_des - x overflows to inf: the distance is inf, the clipped error inf * 0 = nan (finite inputs)."""
    u = np.zeros(10)
    u[0], u[2] = 1e308, -1e308
    return u


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_non_finite_observation_stops_the_numpy_block_with_the_fmus_message(tmp_path):
    from controllers.policy import PolicyBlock
    from controllers.policy_fmu import ensure_policy_fmu
    from fmikit.runtime import FMUInstance

    block = PolicyBlock(POLICY)
    block.reset()
    with pytest.raises(SimulationError) as numpy_error:
        block.step(0.5, _overflowing_inputs())
    assert "the policy gave a non-finite u1 at t = 0.5" in str(numpy_error.value)
    assert numpy_error.value.time == 0.5

    fmu = FMUInstance(ensure_policy_fmu(POLICY, tmp_path), inputs=block.inputs[:8], outputs=("u1", "u2"))
    try:
        fmu.initialize({}, 0.0)
        h = block.sample_period
        fmu.step(list(_overflowing_inputs()[:8] * 0), 0.0, h)  # one normal sample first
        with pytest.raises(SimulationError) as fmu_error:
            for k in range(1, 30):
                fmu.step(list(_overflowing_inputs()[:8]), k * h, h)
    finally:
        fmu.close()
    assert "the policy gave a non-finite u1 at t = " in str(fmu_error.value)


def test_an_mpc_that_never_solves_stops_the_run_naming_the_status():
    from controllers import mpc as mpc_module
    from controllers.mpc import MPC

    MAX_INITIAL_FALLBACKS = getattr(mpc_module, "MAX_INITIAL_FALLBACKS", 10)

    mpc = MPC(max_iter=1)  # OSQP cannot converge in one iteration: every solve fails
    mpc.reset()
    u = np.zeros(len(mpc.inputs))
    u[0], u[1] = 1.0, 1.0
    with pytest.raises(SimulationError, match=r"none of the first \d+ MPC solves succeeded \(OSQP: [^)]+\)"):
        for k in range(MAX_INITIAL_FALLBACKS + 5):
            mpc.step(k * mpc.sample_period, u)
    assert mpc.stats["solves"] == MAX_INITIAL_FALLBACKS


def test_an_mpc_that_solved_once_keeps_its_fallback():
    from controllers import mpc as mpc_module
    from controllers.mpc import MPC

    MAX_INITIAL_FALLBACKS = getattr(mpc_module, "MAX_INITIAL_FALLBACKS", 10)

    mpc = MPC()
    mpc.reset()
    u = np.zeros(len(mpc.inputs))
    u[0] = 0.5
    mpc.step(0.0, u)
    assert mpc.stats["fallbacks"] == 0
    mpc.solve = lambda z0, r: (None, "forced failure")  # later failures: the designed fallback, no error
    for k in range(1, MAX_INITIAL_FALLBACKS + 5):
        mpc.step(k * mpc.sample_period, u)
    assert mpc.stats["fallbacks"] == MAX_INITIAL_FALLBACKS + 4
