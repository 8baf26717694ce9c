"""Constrained linear MPC on the hover model, solved with OSQP.

Model: the hover linearisation of :mod:`controllers.lqr` (states z = (x, y, phi, vx, vy, omega),
input deviations du = (u1 - m g, u2)), or a given continuous-time (A, B) such as the plant FMU's
(:mod:`cosim.controller_model`; ``model_info`` says which), discretised with a zero-order hold at
the MPC's sample period T. At every sample the QP over the horizon N is::

    min  sum_{k<N} (z_k - r_k)' Q (z_k - r_k) + du_k' R du_k  +  (z_N - r_N)' P (z_N - r_N)
         + sum_k  w2 |s_k|^2 + w1 sum(s_k)
    s.t. z_0 = measured state,   z_{k+1} = Ad z_k + Bd du_k
         f_min <= (m g + du1_k)/2 +- du2_k / L <= f_max          (hard, per motor; if limits are given)
         -b_j - s_{k,j} <= z_k[j] <= b_j + s_{k,j},  s >= 0      (soft state limits, e.g. |phi| <= 0.6)

with the reference r_k = (x_des + k T vx_des, y_des + k T vy_des, 0, vx_des, vy_des, 0)
(vx_des = vy_des = 0 without feed-forward). P is the discrete Riccati solution of (Q, R)
(``terminal: dare``, so the unconstrained MPC is the LQR) or Q (``terminal: q``).

**Offset-free action** (``offset_free``): a disturbance observer estimates a constant
acceleration disturbance d = (a_x, a_y) entering the velocity equations (what an unmodelled mass,
a wind force or a model error leaves): at each sample the one-step prediction
z^_k = Ad z_{k-1} + Bd du_{k-1} + Ed d of the previous state and applied input is compared with the
measured z_k and d <- d + ``disturbance_gain`` pinv(Ed) (z_k - z^_k) (each component clipped to
+-``disturbance_limit`` m/s^2; Ed: d's zero-order-hold input matrix). The QP then predicts with the
disturbance (z_{k+1} = Ad z_k + Bd du_k + Ed d) and steers to the steady state that holds the reference
against it: the tilt phi_ss and input du_ss solving (Ad - I) (0, 0, phi_ss, 0, 0, 0) + Bd du_ss + Ed d = 0
become the references of phi and du (cost (du_k - du_ss)' R (du_k - du_ss)), so a constant disturbance
leaves no position offset. Scenarios use it by default (``controller.offset_free``).

**Motor limits hold exactly**: OSQP meets the thrust constraints only to its tolerance (1.764289 N
against 1.764 N was seen); the command is clipped per motor into [f_min, f_max] (less a few ulps, so
that F = u1/2 +- u2/L recomputed from the outputs stays inside) before it is output.

The sparse QP (OSQP's P and A) is built and factorised once; per step only the initial
state (the bounds of the first equality rows) and the reference (the linear cost q) are
updated, and OSQP warm-starts from the previous solution.

**Safe command**: when OSQP does not return ``solved`` (infeasible, iteration limit, an
exception), the block applies the next input of the last feasible plan (shifted by the
samples since it was computed); when that plan is used up, hover thrust m g and zero moment
(clipped to the motor limits). Such a sample is counted (``stats['fallbacks']``, and the
output ``mpc_fallbacks``). A controller that never solved is not MPC: when the first
:data:`MAX_INITIAL_FALLBACKS` solves of a run all fail, the block stops the run with a
:class:`~fmikit.errors.SimulationError` naming OSQP's status (instead of flying the fallback and
saying so only in a column); after one solve succeeded it never raises. The output ``mpc_solve_time``
is the wall time (s) of the last update + solve, ``mpc_solve_cpu_time`` its CPU time in this
thread (which leaves out waiting for a core on a busy machine); ``stats`` keeps both for every solve.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence

import numpy as np

from fmikit.errors import SimulationError
from fmu_plant.core.params import PlantParams

from .base import Block
from .lqr import (
    DEFAULT_Q,
    DEFAULT_R,
    FF_INPUTS,
    LQR_INPUTS,
    array_key,
    designed_once,
    discretize,
    hover_model,
    model_description,
)

STATE_NAMES = ("x", "y", "phi", "vx", "vy", "omega")
MPC_OUTPUTS = ("mpc_solve_time", "mpc_solve_cpu_time", "mpc_fallbacks")
#: a run whose first this many solves all fail is stopped (a controller that never solved is not MPC)
MAX_INITIAL_FALLBACKS = 10
DEFAULT_SOFT_LIMITS = {"phi": 0.6}
TERMINALS = ("dare", "q")
#: OSQP settings (besides the tolerances and the iteration limit)
OSQP_SETTINGS = {"warm_starting": True, "polishing": False}


class MPCError(ValueError):
    """An invalid MPC setting (the message names the setting and the value)."""


def _diag(name, values, n):
    v = np.asarray(values, float).ravel()
    if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise MPCError(f"{name}: expected {n} finite values >= 0, got {values!r}")
    return np.diag(v)


def _check_options(horizon, sample_period, terminal) -> None:
    if not (isinstance(horizon, int) and 1 <= horizon <= 500):
        raise MPCError(f"horizon: expected an integer in 1..500, got {horizon!r}")
    if not (math.isfinite(sample_period) and sample_period > 0):
        raise MPCError(f"sample_period: must be > 0 s, got {sample_period!r}")
    if terminal not in TERMINALS:
        raise MPCError(f"terminal: expected one of {', '.join(TERMINALS)}, got {terminal!r}")


def _check_motor_limits(motor_limits):
    """(f_min, f_max) as floats with 0 <= f_min < f_max, or None."""
    if motor_limits is None:
        return None
    f_min, f_max = float(motor_limits[0]), float(motor_limits[1])
    if not 0.0 <= f_min < f_max:
        raise MPCError(f"motor_limits: need 0 <= f_min < f_max, got {motor_limits!r}")
    return (f_min, f_max)


class MPC(Block):
    """Linear MPC with hard per-motor thrust limits and soft state limits (see the module docstring).

    Args:
        params: the controller's model (m, g, L, J; nominal by default)
        sample_period: T (s)
        horizon: N samples
        Q, R: diagonal weights (6 and 2)
        terminal: ``"dare"`` or ``"q"``
        motor_limits: (f_min, f_max) per motor (N), or None for no input constraint
        soft_limits: {state name: bound} of the soft state constraints
        slack_weight: (quadratic, linear) penalty of the slacks
        feed_forward: read ``vx_des, vy_des`` and extrapolate the reference with them
        eps: OSQP's absolute and relative tolerance; max_iter: its iteration limit
        A, B: a continuous-time hover model instead of the analytic one; model_info: where it came from
        osqp_settings: further OSQP settings (override :data:`OSQP_SETTINGS`)
    """

    def __init__(self, params: PlantParams | None = None, sample_period: float = 0.02, horizon: int = 20,
                 Q=None, R=None, terminal: str = "dare", motor_limits: tuple[float, float] | None = None,
                 soft_limits: Mapping[str, float] | None = None, slack_weight=(1e4, 1e3),
                 feed_forward: bool = False, eps: float = 1e-4, max_iter: int = 4000, name: str = "mpc",
                 outputs: Sequence[str] = ("u1", "u2"), A=None, B=None, osqp_settings: Mapping | None = None,
                 model_info: Mapping | None = None, offset_free: bool = False, disturbance_gain: float = 0.2,
                 disturbance_limit: float = 5.0):
        import osqp

        _check_options(horizon, sample_period, terminal)
        self.params = p = params if params is not None else PlantParams()
        self.sample_period = T = float(sample_period)
        self.N = N = horizon
        self.name = name
        self.feed_forward = bool(feed_forward)
        self.inputs = LQR_INPUTS + (FF_INPUTS if self.feed_forward else ())
        self.outputs = (*outputs, *MPC_OUTPUTS)
        self.model_info = model_description(p, A, B, model_info)
        if A is None or B is None:
            A, B = hover_model(p)
        # the design (discretisation, Riccati, the QP's matrices) computed once per process for the same inputs
        # (lqr.designed_once); the solver is set up anew for every block
        Ad, Bd = designed_once(("zoh", array_key(A), array_key(B), T), lambda: discretize(A, B, T))
        self.Ad, self.Bd = Ad, Bd = Ad.copy(), Bd.copy()
        nx, nu = Bd.shape
        self.offset_free = bool(offset_free)
        if not (0.0 < disturbance_gain <= 1.0 and math.isfinite(disturbance_limit) and disturbance_limit > 0):
            raise MPCError(f"disturbance_gain: must be in (0, 1] and disturbance_limit > 0, got {disturbance_gain!r}, "
                           f"{disturbance_limit!r}")
        self._dgain, self._dlim = float(disturbance_gain), float(disturbance_limit)
        E = np.zeros((nx, 2))
        E[3, 0] = E[4, 1] = 1.0  # accelerations on vx, vy
        self.Ed = designed_once(("zoh", array_key(A), array_key(E), T), lambda: discretize(A, E, T))[1].copy()
        self._Ed_pinv = np.linalg.pinv(self.Ed)
        # the steady state holding a disturbance: (phi_ss, du1_ss, du2_ss) = -ss_map @ (Ed d)
        self._ss_map = np.linalg.pinv(np.column_stack([(Ad - np.eye(nx))[:, 2], Bd]))
        self.Q = Qm = _diag("Q", DEFAULT_Q if Q is None else Q, nx)
        self.R = Rm = _diag("R", DEFAULT_R if R is None else R, nu)
        if np.any(np.diag(Rm) <= 0):
            raise MPCError(f"R: must be > 0, got {R!r}")
        import scipy.linalg  # (here: importing the module costs no scipy; start-up, docs/decisions.md)

        self.P = Qm if terminal == "q" else designed_once(
            ("dare", array_key(Ad), array_key(Bd), array_key(Qm), array_key(Rm)),
            lambda: scipy.linalg.solve_discrete_are(Ad, Bd, Qm, Rm)).copy()
        soft = dict(DEFAULT_SOFT_LIMITS if soft_limits is None else soft_limits)
        for k, v in soft.items():
            if k not in STATE_NAMES or not (math.isfinite(v) and v > 0):
                raise MPCError(f"soft_limits.{k}: expected a state name and a bound > 0, got {v!r}")
        self.soft = [(STATE_NAMES.index(k), float(v)) for k, v in soft.items()]
        ns = len(self.soft)
        self.u_hover = np.array([p.hover_thrust, 0.0])
        self.motor_limits = motor_limits = _check_motor_limits(motor_limits)
        w2, w1 = (float(v) for v in slack_weight)

        qp_key = ("mpc-qp", array_key(Qm), array_key(Ad), array_key(Bd), array_key(self.P), array_key(Rm), p.L,
                  p.hover_thrust, N, tuple(self.soft), motor_limits, w2, w1)
        Pq, Acon, built = designed_once(qp_key, lambda: self._build_qp(Qm, Ad, Bd, p, N, nx, nu, ns, motor_limits,
                                                                       w2, w1))
        for k, v in built.items():  # (copies: the bounds change per sample)
            setattr(self, k, v.copy() if isinstance(v, np.ndarray) else v)
        self._solver = osqp.OSQP()
        self._solver.setup(P=Pq, q=np.zeros(Pq.shape[0]), A=Acon, l=self._l, u=self._u, verbose=False,
                           **{**OSQP_SETTINGS, "eps_abs": eps, "eps_rel": eps, "max_iter": int(max_iter),
                              **(osqp_settings or {})})
        self._solved = osqp.SolverStatus.OSQP_SOLVED
        self._k = np.arange(N + 1)[:, None]
        self.stats = {"solves": 0, "fallbacks": 0, "fallback_plan": 0, "fallback_hover": 0, "solve_times": [],
                      "solve_cpu_times": []}
        self.reset()

    def _build_qp(self, Qm, Ad, Bd, p, N, nx, nu, ns, motor_limits, w2, w1):
        """The sparse QP: v = [z_0..z_N, du_0..du_{N-1}, s_1..s_N]; returns (P, A, the block's attributes it
        sets: sizes, bounds, cost terms)."""
        import scipy.sparse as sparse

        nz, nuv, nsv = nx * (N + 1), nu * N, ns * N
        Pq = sparse.block_diag([sparse.kron(sparse.eye(N), Qm), self.P, sparse.kron(sparse.eye(N), self.R),
                                w2 * sparse.eye(nsv)], format="csc")
        q_slack = np.full(nsv, w1)
        Ax = sparse.kron(sparse.eye(N + 1), -sparse.eye(nx)) + sparse.kron(sparse.eye(N + 1, k=-1), Ad)
        Bu = sparse.kron(sparse.vstack([sparse.csc_matrix((1, N)), sparse.eye(N)]), Bd)
        rows = [sparse.hstack([Ax, Bu, sparse.csc_matrix((nz, nsv))])]
        lo, hi = [np.zeros(nz)], [np.zeros(nz)]
        if motor_limits is not None:
            f_min, f_max = motor_limits
            M = np.array([[0.5, 1.0 / p.L], [0.5, -1.0 / p.L]])
            rows.append(sparse.hstack([sparse.csc_matrix((2 * N, nz)), sparse.kron(sparse.eye(N), M),
                                       sparse.csc_matrix((2 * N, nsv))]))
            half = 0.5 * p.hover_thrust
            lo.append(np.full(2 * N, f_min - half))
            hi.append(np.full(2 * N, f_max - half))
        if ns:
            S = np.zeros((ns, nx))
            for i, (j, _) in enumerate(self.soft):
                S[i, j] = 1.0
            bound = np.tile([b for _, b in self.soft], N)
            sel = sparse.hstack([sparse.csc_matrix((N * ns, nx)), sparse.kron(sparse.eye(N), S)])
            eye_s = sparse.eye(nsv)
            zero_u = sparse.csc_matrix((nsv, nuv))
            rows += [sparse.hstack([sel, zero_u, -eye_s]), sparse.hstack([sel, zero_u, eye_s]),
                     sparse.hstack([sparse.csc_matrix((nsv, nz + nuv)), eye_s])]
            lo += [np.full(nsv, -np.inf), -bound, np.zeros(nsv)]
            hi += [bound, np.full(nsv, np.inf), np.full(nsv, np.inf)]
        Acon = sparse.vstack(rows, format="csc")
        return Pq, Acon, {"_nz": nz, "_nu": nuv, "_ns": nsv, "_q_slack": q_slack, "_l": np.concatenate(lo),
                          "_u": np.concatenate(hi), "_Qdiag": np.diag(Qm), "_Pterm": self.P}

    def reset(self, t0: float = 0.0) -> None:
        self._plan = None
        self._plan_age = 0
        self.disturbance = np.zeros(2)
        self._last = None  # (z, applied du) of the previous sample
        self.stats = {"solves": 0, "fallbacks": 0, "fallback_plan": 0, "fallback_hover": 0, "solve_times": [],
                      "solve_cpu_times": []}

    # ------------------------------------------------------------------ the QP
    def reference(self, x_des, y_des, vx_des=0.0, vy_des=0.0) -> np.ndarray:
        """(N + 1, 6) reference states over the horizon."""
        tk = self._k[:, 0] * self.sample_period
        r = np.zeros((self.N + 1, 6))
        r[:, 0] = x_des + vx_des * tk
        r[:, 1] = y_des + vy_des * tk
        r[:, 3] = vx_des
        r[:, 4] = vy_des
        return r

    def linear_cost(self, r: np.ndarray, du_ref=None) -> np.ndarray:
        qz = -(r[:-1] * self._Qdiag).ravel()
        qN = -(self._Pterm @ r[-1])
        qu = np.zeros(self._nu) if du_ref is None else np.tile(-(self.R @ du_ref), self.N)
        return np.concatenate([qz, qN, qu, self._q_slack])

    def steady_state(self, d) -> tuple[float, np.ndarray]:
        """(phi_ss, du_ss) holding the reference against the acceleration disturbance d."""
        sol = -self._ss_map @ (self.Ed @ np.asarray(d, float))
        return float(sol[0]), sol[1:]

    def _estimate(self, z0) -> None:
        """The disturbance observer's update from the measured state (see the module docstring)."""
        if self._last is not None:
            z_prev, du_prev = self._last
            pred = self.Ad @ z_prev + self.Bd @ du_prev + self.Ed @ self.disturbance
            self.disturbance = np.clip(self.disturbance + self._dgain * (self._Ed_pinv @ (z0 - pred)),
                                       -self._dlim, self._dlim)

    def solve(self, z0, r, d=None):
        """(du plan of shape (N, 2) or None, OSQP status string) for the state z0, reference r and the
        acceleration disturbance d (None: none; then r is tracked with du around hover)."""
        nx = 6
        lo, hi = self._l, self._u
        lo[:nx] = -np.asarray(z0, float)
        hi[:nx] = lo[:nx]
        du_ref = None
        if d is not None:
            w = self.Ed @ d
            lo[nx:self._nz] = np.tile(-w, self.N)
            hi[nx:self._nz] = lo[nx:self._nz]
            phi_ss, du_ref = self.steady_state(d)
            r = r.copy()
            r[:, 2] += phi_ss
        self._solver.update(q=self.linear_cost(r, du_ref), l=lo, u=hi)
        res = self._solver.solve(raise_error=False)
        if res.info.status_val != self._solved or res.x is None or not np.all(np.isfinite(res.x)):
            return None, res.info.status
        return res.x[self._nz:self._nz + self._nu].reshape(self.N, 2), res.info.status

    def _safe(self):
        """The fallback command (du) and which one was used."""
        if self._plan is not None and self._plan_age < self.N:
            self.stats["fallback_plan"] += 1
            return self._plan[self._plan_age]
        self.stats["fallback_hover"] += 1
        du = np.zeros(2)
        if self.motor_limits is not None:  # hover thrust clipped into the limits, zero moment
            u1 = min(max(self.u_hover[0], 2 * self.motor_limits[0]), 2 * self.motor_limits[1])
            du[0] = u1 - self.u_hover[0]
        return du

    def step(self, t, u):
        x_des, y_des = u[0], u[1]
        z0 = np.asarray(u[2:8], float)
        vxd, vyd = (u[8], u[9]) if self.feed_forward else (0.0, 0.0)
        t0, c0 = time.perf_counter(), time.thread_time()
        if self.offset_free:
            self._estimate(z0)
        try:
            plan, status = self.solve(z0, self.reference(x_des, y_des, vxd, vyd),
                                      self.disturbance if self.offset_free else None)
        except Exception as e:  # fall back and count it
            plan, status = None, f"{type(e).__name__}: {e}"
        dt = time.perf_counter() - t0
        self.stats["solves"] += 1
        self.stats["solve_times"].append(dt)
        cpu = time.thread_time() - c0
        self.stats["solve_cpu_times"].append(cpu)
        self._plan_age += 1
        if plan is None:
            self.stats["fallbacks"] += 1
            if self.stats["fallbacks"] == self.stats["solves"] >= MAX_INITIAL_FALLBACKS:
                raise SimulationError(f"{self.name}: none of the first {self.stats['solves']} MPC solves succeeded "
                                      f"(OSQP: {status}) at t = {float(t)!r}: the QP cannot be solved from here "
                                      "(check the weights, the horizon and the motor limits); stopped instead of "
                                      "flying the fallback command", time=float(t))
            du = self._safe()
        else:
            self._plan, self._plan_age = plan, 0
            du = plan[0]
        u1, u2 = self._within_limits(float(self.u_hover[0] + du[0]), float(du[1]))
        self._last = (z0, np.array([u1 - self.u_hover[0], u2]))
        return (u1, u2, dt, cpu, float(self.stats["fallbacks"]))

    def run_warnings(self) -> list[str]:
        """The fallbacks of the run (the samples answered by the last plan or hover, not by a solve): one
        line when there was any, with their share, so a run that solved once and then kept falling back is
        not taken for MPC control."""
        n, solves = self.stats["fallbacks"], self.stats["solves"]
        if not n:
            return []
        return [f"{self.name}: {n} of {solves} MPC solves ({100.0 * n / solves:.3g} %) did not solve and flew the "
                f"fallback command (the last plan's next input, then hover); see the mpc_fallbacks column"]

    def _within_limits(self, u1: float, u2: float) -> tuple[float, float]:
        """(u1, u2) with each motor's thrust F = u1/2 +- u2/L clipped into the limits (less a few ulps)."""
        if self.motor_limits is None:
            return u1, u2
        L = self.params.L
        f_min, f_max = self.motor_limits
        tiny = 8.0 * np.finfo(float).eps * max(1.0, f_max)
        lo, hi = f_min + tiny, f_max - tiny
        f1 = min(max(0.5 * u1 + u2 / L, lo), hi)
        f2 = min(max(0.5 * u1 - u2 / L, lo), hi)
        return f1 + f2, 0.5 * L * (f1 - f2)
