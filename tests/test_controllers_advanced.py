"""PID, LQR and MPC blocks and the trajectory sources against independent computations (docs/decisions.md, "Controllers compared on the same tasks")."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from controllers.actuator import inputs_to_thrusts
from controllers.lqr import LQR, hover_model
from controllers.mpc import MPC
from controllers.pd_law import PDLaw
from controllers.pid import CascadedPID
from controllers.trajectory import Trajectory
from fmu_plant.core.params import PlantParams

M, G, L, J = 0.18, 9.8, 0.086, 0.00025


# ------------------------------------------------------------------ PID
def test_pid_integral_by_hand_over_three_samples():
    T = 0.01
    law = PDLaw(kp1=7.0, kd1=1.5, kp2=2.0, kd2=0.5, kp3=0.04, kd3=0.008, m=M, g=G, sample_period=T)
    pid = CascadedPID(law, ki_x=0.8, ki_y=5.0)
    pid.reset()
    ix = iy = 0.0
    prev_phi_des = 0.0
    samples = [(0.3, 0.2, 0.01, 0.1, -0.05, 0.2), (0.25, 0.18, 0.02, 0.12, -0.04, 0.1),
               (0.2, 0.15, 0.015, 0.1, -0.02, 0.0)]
    for k, (x, y, phi, vx, vy, om) in enumerate(samples):
        ex, ey = 1.0 - x, 1.0 - y
        u1_hand = M * G + 7.0 * ey + 5.0 * iy - 1.5 * vy
        phi_des = -(2.0 * ex + 0.8 * ix) + 0.5 * vx
        u2_hand = 0.04 * (phi_des - phi) + 0.008 * ((phi_des - prev_phi_des) / T - om)
        u1, u2 = pid.step(k * T, (1.0, 1.0, x, y, phi, vx, vy, om))
        assert u1 == pytest.approx(u1_hand, rel=1e-12, abs=1e-12)
        assert u2 == pytest.approx(u2_hand, rel=1e-12, abs=1e-12)
        prev_phi_des = phi_des
        ix += T * ex
        iy += T * ey
        assert pid.ix == pytest.approx(ix, rel=1e-12) and pid.iy == pytest.approx(iy, rel=1e-12)


def test_pid_anti_windup_clamps_when_the_motors_saturate():
    T = 0.01
    law = PDLaw(m=M, g=G, sample_period=T)
    # f_max 0.9 N: the hover needs 0.882 N per motor; a 1 m altitude error asks for ~7.9 N
    pid = CascadedPID(law, ki_x=0.8, ki_y=5.0, motor_limits=(0.0, 0.9, L))
    pid.reset()
    for k in range(3):
        u1, _ = pid.step(k * T, (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        f1, f2 = inputs_to_thrusts(u1, 0.0, L)
        assert f1 > 0.9 and f2 > 0.9  # the command is above the limit, in the direction of e_y > 0
    assert pid.iy == 0.0 and pid.frozen == 3  # frozen at every sample
    assert pid.ix == 0.0  # e_x = 0
    # the error reverses (above the goal): thrust falls below the hover, not saturated -> integrates
    u1, _ = pid.step(3 * T, (0.0, 1.0, 0.0, 1.05, 0.0, 0.0, 0.0, 0.0))
    assert pid.iy == pytest.approx(-0.05 * T)
    # without limits the same samples integrate: I = 3 T e
    free = CascadedPID(PDLaw(m=M, g=G, sample_period=T), ki_y=5.0)
    for k in range(3):
        free.step(k * T, (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert free.iy == pytest.approx(3 * T * 1.0)


def test_pid_integral_bound():
    pid = CascadedPID(PDLaw(m=M, g=G, sample_period=0.1), ki_y=1.0, i_max_y=0.25)
    for k in range(10):
        pid.step(0.1 * k, (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert pid.iy == 0.25


# ------------------------------------------------------------------ LQR
def test_hover_model_is_the_analysis_linearisation():
    from analysis.linearize import analytic_linearization

    A, B = hover_model(PlantParams())
    lin = analytic_linearization()
    np.testing.assert_array_equal(A, lin.A)
    np.testing.assert_array_equal(B, lin.B[:, :2])


@pytest.mark.parametrize("integral", [False, True])
def test_lqr_gain_equals_the_riccati_solution(integral):
    T = 0.002
    Q = [20.0, 30.0, 40.0, 3.0, 2.0, 0.04] + ([4.0, 10.0] if integral else [])
    R = [1.0, 2500.0]
    block = LQR(PlantParams(), T, Q, R, integral=integral)
    # independent: hand-written A, B of the hover model, scipy's ZOH, scipy's DARE
    A = np.zeros((6, 6))
    A[0, 3] = A[1, 4] = A[2, 5] = 1.0
    A[3, 2] = -G
    B = np.zeros((6, 2))
    B[4, 0] = 1.0 / M
    B[5, 1] = 1.0 / J
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(6), np.zeros((6, 2))), T, method="zoh")
    if integral:
        Ad = np.block([[Ad, np.zeros((6, 2))], [T * np.eye(2, 6), np.eye(2)]])
        Bd = np.vstack([Bd, np.zeros((2, 2))])
    Qm, Rm = np.diag(Q), np.diag(R)
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Qm, Rm)
    K = np.linalg.solve(Rm + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    np.testing.assert_allclose(block.K, K, rtol=1e-6, atol=1e-9)
    eig = np.linalg.eigvals(Ad - Bd @ K)
    assert np.all(np.abs(eig) < 1.0)
    np.testing.assert_allclose(np.sort_complex(block.closed_loop_eigenvalues()), np.sort_complex(eig), atol=1e-9)


def test_lqr_law_is_hover_minus_k_times_the_error():
    block = LQR(PlantParams(), 0.001)
    z = np.array([0.1 - 1.0, 0.2 - 0.5, 0.05, 0.3, -0.1, 0.4])
    u1, u2 = block.step(0.0, (1.0, 0.5, 0.1, 0.2, 0.05, 0.3, -0.1, 0.4))
    np.testing.assert_allclose([u1, u2], np.array([M * G, 0.0]) - block.K @ z, rtol=1e-12, atol=1e-15)


# ------------------------------------------------------------------ MPC
def _finite_horizon_gain(Ad, Bd, Q, R, P_N, N):
    P = P_N
    for _ in range(N):  # backward Riccati recursion, K_0 last
        K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
        P = Q + Ad.T @ P @ (Ad - Bd @ K)
    return K


@pytest.mark.parametrize("terminal", ["q", "dare"])
def test_mpc_with_inactive_constraints_is_the_finite_horizon_lq(terminal):
    T, N = 0.02, 15
    mpc = MPC(PlantParams(), T, N, terminal=terminal, motor_limits=(0.0, 5.0), soft_limits={"phi": 2.0},
              eps=1e-9, max_iter=200000)
    Ad, Bd = mpc.Ad, mpc.Bd
    Q, R = mpc.Q, mpc.R
    P_N = Q if terminal == "q" else scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K0 = _finite_horizon_gain(Ad, Bd, Q, R, P_N, N)
    rng = np.random.default_rng(3)
    for _ in range(5):
        z0 = rng.uniform(-1, 1, 6) * [0.05, 0.05, 0.02, 0.05, 0.05, 0.1]
        goal = rng.uniform(-1, 1, 2)
        z0[:2] += goal
        plan, status = mpc.solve(z0, mpc.reference(*goal))
        assert status == "solved"
        du_ref = -K0 @ (z0 - np.array([*goal, 0, 0, 0, 0]))
        np.testing.assert_allclose(plan[0], du_ref, rtol=1e-4, atol=1e-7)
        # no constraint active: the thrusts stay well inside (0, 5) N
        f = np.array(inputs_to_thrusts(M * G + plan[:, 0], plan[:, 1], L))
        assert f.min() > 0.1 and f.max() < 4.9


def test_mpc_with_active_limits_never_commands_thrust_outside_them():
    f_min, f_max = 0.3, 1.2
    mpc = MPC(PlantParams(), 0.02, 20, motor_limits=(f_min, f_max))
    rng = np.random.default_rng(7)
    active = 0
    for _ in range(40):
        z0 = rng.uniform(-1, 1, 6) * [2.0, 2.0, 0.5, 1.0, 1.0, 3.0]
        u1, u2, _, _, fallbacks = mpc.step(0.0, (0.0, 0.0, *z0))
        f1, f2 = inputs_to_thrusts(u1, u2, L)
        tol = 1e-3  # OSQP's primal tolerance (eps 1e-4, scaled)
        assert f_min - tol <= f1 <= f_max + tol and f_min - tol <= f2 <= f_max + tol
        active += min(f1, f2) < f_min + 1e-2 or max(f1, f2) > f_max - 1e-2
    assert active >= 20  # the limits were active in most of these samples
    assert mpc.stats["fallbacks"] == fallbacks == 0


def test_mpc_unsolved_falls_back_to_the_plan_then_hover_and_counts():
    mpc = MPC(PlantParams(), 0.02, 5, motor_limits=(0.0, 1.764), max_iter=1)
    u = mpc.step(0.0, (1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    # one ADMM iteration does not converge: no plan yet -> hover thrust, zero moment
    assert u[:2] == (pytest.approx(M * G), 0.0)
    assert mpc.stats["fallbacks"] == 1 and mpc.stats["fallback_hover"] == 1 and u[4] == 1.0
    good = MPC(PlantParams(), 0.02, 5, motor_limits=(0.0, 1.764))
    good.step(0.0, (1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    plan = good._plan.copy()
    good._solver.update_settings(max_iter=1)
    u = good.step(0.02, (1.0, 1.0, 0.01, 0.01, 0.0, 0.1, 0.1, 0.0))
    assert good.stats["fallback_plan"] == 1
    assert u[0] == pytest.approx(M * G + plan[1, 0]) and u[1] == pytest.approx(plan[1, 1])


# ------------------------------------------------------------------ trajectories
@pytest.mark.parametrize("shape", ["circle", "lemniscate"])
def test_trajectory_velocity_is_the_derivative_of_position(shape):
    tr = Trajectory(shape, period=4.0, size=0.5, center=(1.0, 2.0), start=1.0, feed_forward=True)
    assert tr.state(0.5) == tr.state(1.0)[:2] + (0.0, 0.0)  # waits at the first point
    for t in (1.3, 2.0, 3.7):
        h = 1e-6
        x1, y1, _, _ = tr.state(t - h)
        x2, y2, _, _ = tr.state(t + h)
        _, _, vx, vy = tr.state(t)
        assert vx == pytest.approx((x2 - x1) / (2 * h), abs=1e-6)
        assert vy == pytest.approx((y2 - y1) / (2 * h), abs=1e-6)
    q = tr.state(1.0 + 1.0)  # a quarter lap
    if shape == "circle":
        assert q[:2] == (pytest.approx(1.0), pytest.approx(2.5))
    else:
        assert q[:2] == (pytest.approx(1.5), pytest.approx(2.0))


# ------------------------------------------------------------------ closed loop through the master
def test_pid_removes_the_altitude_offset_the_pd_keeps():
    from cosim.master import run_scenario

    base = "scenarios/controllers/pid_heavy_hover.yaml"
    pid = run_scenario(base)
    assert abs(1.0 - pid["y"][-1]) < 1e-3
    from cosim.scenario import load_scenario

    sc = load_scenario(base)
    pd = run_scenario(sc.with_changes({"controller": {"type": "pd", "model": {"m": 0.18, "g": 9.8}}}))
    dm = sc.plant.params.m - 0.18
    kp_y = 7.0
    assert 1.0 - pd["y"][-1] == pytest.approx(dm * G / kp_y, rel=1e-3)  # 7.56 cm


@pytest.mark.e2e  # a whole PPO training / every paper scenario / long runs: not the inner loop
def test_figure_eight_lqr_and_mpc_beat_the_paper_pd():
    from cosim.master import run_scenario
    from cosim.scenario import load_scenario

    sc = load_scenario("scenarios/controllers/mpc_figure_eight.yaml")
    rmse = {}
    for kind, ctrl in (("pd", {"type": "pd"}), ("lqr", {"type": "lqr", "integral": True, "integral_radius": 0.2}),
                       ("mpc", {"type": "mpc"})):
        r = run_scenario(sc.with_changes({"controller": {**ctrl, "motor_limits": {"f_max": 1.764}}}))
        e = np.hypot(r["x"] - r["x_des"], r["y"] - r["y_des"])
        rmse[kind] = math.sqrt(float(np.mean(e[len(e) // 2:] ** 2)))
    assert rmse["lqr"] < rmse["pd"] and rmse["mpc"] < rmse["pd"], rmse


@pytest.mark.slow
def test_with_motor_limits_mpc_reaches_98_of_the_100_random_goals_where_the_pd_reaches_89():
    """The 100 committed random goals (results/ppo/evaluation.json) with motors 0..1.764 N, 5 s each,
    through the master on the plant FMU (~80 s on a quiet 2-core machine; the benchmark runs the same)."""
    from cosim.studies.controllers_benchmark import episodes, random_record, random_scenarios

    eps = episodes()
    assert len(eps) == 100
    pd = sum(random_record(sc)["success"] for sc in random_scenarios("motor_limits", "PD", eps))
    assert pd == 89  # the PPO evaluation's figure for the limited PD
    mpc = [random_record(sc) for sc in random_scenarios("motor_limits", "MPC", eps)]
    assert sum(r["success"] for r in mpc) >= 98
    assert all(r["complete"] for r in mpc)  # no run stopped (the MPC never raises mid-run)


def test_scenario_keys_of_the_new_controllers_and_trajectories():
    from cosim.blocks import build_blocks
    from cosim.scenario import check_scenario, load_scenario

    base = {"name": "t", "duration": 1.0, "output": {"signals": ["x", "vx_des", "mpc_fallbacks"]},
            "setpoint": {"trajectory": {"type": "circle", "period": 2.0, "size": 0.5, "feed_forward": True}}}
    for ctrl in ({"type": "mpc", "horizon": 10}, {"type": "lqr", "integral": True}, {"type": "pid", "ki_x": 0.1}):
        sc = {**base, "controller": ctrl}
        if ctrl["type"] != "mpc":
            sc["output"] = {"signals": ["x", "vx_des"]}
        assert check_scenario(sc) == []
        blocks = build_blocks(load_scenario(sc))
        assert blocks[0].outputs == ("x_des", "y_des", "vx_des", "vy_des")
        assert blocks[-1].inputs[-2:] == ("vx_des", "vy_des")  # the controller reads the feed-forward
    assert check_scenario({**base, "controller": {"type": "pd"}, "output": {"signals": ["mpc_fallbacks"]}}) == [
        "output.signals[0]: unknown signal 'mpc_fallbacks' (known here: omega, phi, torque_dist, u1, u2, vx, "
        "vx_des, vy, vy_des, wind_fx, wind_fy, x, x_des, y, y_des)"]
    problems = check_scenario({"name": "t", "duration": 1.0, "controller": {"type": "mpc", "horizon": 0},
                               "setpoint": {"x": 1.0, "trajectory": {"type": "circle", "period": 2.0, "size": 1.0}}})
    assert any(p.startswith("controller.horizon") for p in problems)
    assert "setpoint: give one of x/y, steps, waypoints or trajectory, not trajectory and x/y" in problems


def test_committed_controller_results_hold_no_timings():
    """MPC solve times and wall times go to the uncommitted run log: a regeneration with the same numbers leaves
    results/controllers as it is."""
    from pathlib import Path

    from cosim.studies.controllers_benchmark import solve_time_lines, split_timings

    data = {"random": {"nominal": {"MPC": {"success_5cm": 100, "solve_time_median_ms": 0.4, "solve_cpu_p99_ms": 1.0}}},
            "step_1_1": {"MPC": {"overshoot_x_pct": 1.5, "solve_time_p99_ms": 12.0}}, "runs": [{"solve_cpu_median_ms": 3}]}
    timings = split_timings(data)
    assert data == {"random": {"nominal": {"MPC": {"success_5cm": 100}}}, "step_1_1": {"MPC": {"overshoot_x_pct": 1.5}},
                    "runs": [{}]}
    assert timings == {"random.nominal.MPC.solve_time_median_ms": 0.4, "random.nominal.MPC.solve_cpu_p99_ms": 1.0,
                       "step_1_1.MPC.solve_time_p99_ms": 12.0, "runs[0].solve_cpu_median_ms": 3}
    assert solve_time_lines({"step_1_1.MPC.solve_time_median_ms": 0.25, "step_1_1.MPC.solve_time_p99_ms": 2.0,
                             "step_1_1.MPC.solve_cpu_median_ms": 0.2, "step_1_1.MPC.solve_cpu_p99_ms": 1.5}) == \
        ["step_1_1.MPC: wall 0.250 / 2.000 ms, CPU 0.200 / 1.500 ms"]
    root = Path(__file__).resolve().parent.parent / "results" / "controllers"
    import re

    stored = (root / "results.json").read_text()
    assert not re.search(r'"(solve_time_|solve_cpu_|wall_time)', stored)
    assert not re.search(r"(wall|CPU) [0-9.]+ */ *[0-9.]+ ms", (root / "README.md").read_text())
