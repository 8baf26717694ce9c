"""State-space and transfer-function views of a linear model (python-control).

H(s) = C (sI - A)^-1 B + D of the paper (inputs u1, u2, g; outputs x, y), poles and zeros,
controllability and observability ranks, and a stability verdict that distinguishes
asymptotic, marginal (simple poles on the imaginary axis) and unstable (a pole in the
open right half-plane, or a repeated, defective pole on the imaginary axis).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

#: relative size below which a polynomial coefficient produced by ss2tf is rounding noise
COEFF_RTOL = 1e-12
#: distance from the imaginary axis below which a pole counts as on it (1/s)
AXIS_TOL = 1e-9


def clean_poly(c, rtol=COEFF_RTOL):
    """Zero the coefficients smaller than ``rtol`` times the largest; strip leading zeros."""
    c = np.array(np.atleast_1d(c), dtype=float)
    big = np.max(np.abs(c)) if c.size else 0.0
    c[np.abs(c) < rtol * big] = 0.0
    nz = np.flatnonzero(c)
    return c[nz[0]:] if nz.size else np.zeros(1)


def siso_tf(sys, output, input, rtol=COEFF_RTOL):
    """The (output, input) entry of ``sys`` as a reduced SISO TransferFunction (numerator and
    denominator coefficients below ``rtol`` times their largest are dropped as noise)."""
    sub = sys[sys.output_labels.index(output), sys.input_labels.index(input)]
    g = ct.ss2tf(sub)
    num, den = clean_poly(g.num[0][0], rtol), clean_poly(g.den[0][0], rtol)
    if not np.any(num):
        return ct.tf([0.0], [1.0], inputs=[input], outputs=[output])
    # cancel common factors s^k exactly (ss2tf keeps the full state order)
    while num[-1] == 0.0 and den[-1] == 0.0:
        num, den = num[:-1], den[:-1]
    tf = ct.tf(num, den).minreal(1e-9)
    return ct.tf(tf.num[0][0], tf.den[0][0], inputs=[input], outputs=[output], name=f"{output}/{input}")


def transfer_matrix(sys, rtol=COEFF_RTOL):
    """{(output, input): reduced SISO TransferFunction} for every entry."""
    return {(o, i): siso_tf(sys, o, i, rtol) for o in sys.output_labels for i in sys.input_labels}


def format_tf(tf, digits=6):
    """A one-line rendering such as ``-3.92e+04 / s^4`` or ``0``."""

    def poly(c):
        c = clean_poly(c)
        n = len(c) - 1
        terms = []
        for k, a in enumerate(c):
            if a == 0.0:
                continue
            p = n - k
            coef = f"{a:.{digits}g}"
            terms.append(coef if p == 0 else (f"{coef} s" if p == 1 else f"{coef} s^{p}"))
        return " + ".join(terms).replace("+ -", "- ") or "0"

    num, den = tf.num[0][0], tf.den[0][0]
    if not np.any(num):
        return "0"
    d = clean_poly(den)
    if len(d) == 1:
        return poly(np.asarray(num) / d[0])
    n_txt = poly(num)
    n_txt = n_txt if len(clean_poly(num)) == 1 else f"({n_txt})"
    if d[0] == 1.0 and not np.any(d[1:]):  # monic monomial s^k
        return f"{n_txt} / s^{len(d) - 1}" if len(d) > 2 else f"{n_txt} / s"
    return f"{n_txt} / ({poly(d)})"


@dataclass(frozen=True)
class StabilityVerdict:
    stable: bool  # asymptotically stable
    marginal: bool  # bounded but not asymptotically stable
    verdict: str  # "asymptotically stable", "marginally stable" or "unstable"
    reason: str


def stability(A, tol=AXIS_TOL) -> StabilityVerdict:
    """Lyapunov stability of dx = A x from its eigenvalues and their Jordan structure."""
    A = np.asarray(A, float)
    ev = np.linalg.eigvals(A)
    rhp = ev[ev.real > tol]
    if rhp.size:
        return StabilityVerdict(False, False, "unstable",
                                f"{rhp.size} pole(s) in the right half-plane, max Re = {rhp.real.max():.4g} 1/s")
    axis = ev[np.abs(ev.real) <= tol]
    if not axis.size:
        return StabilityVerdict(True, False, "asymptotically stable",
                                f"all {ev.size} poles in the left half-plane, max Re = {ev.real.max():.4g} 1/s")
    n = A.shape[0]
    # a pole on the axis is harmless only if it is semi-simple (geometric = algebraic multiplicity)
    for lam in np.unique(np.round(axis, 9)):
        alg = int(np.sum(np.abs(ev - lam) <= max(tol, 1e-6)))
        geo = n - np.linalg.matrix_rank(A - lam * np.eye(n), tol=1e-9)
        if geo < alg:
            # the longest Jordan chain k: the free response grows like t^(k-1)
            N = A - lam * np.eye(n)
            k, P = 1, N.copy()
            while k < n and np.linalg.matrix_rank(P @ N, tol=1e-9) < np.linalg.matrix_rank(P, tol=1e-9):
                P, k = P @ N, k + 1
            return StabilityVerdict(False, False, "unstable",
                                    f"pole {lam:.4g} on the imaginary axis with algebraic multiplicity {alg} "
                                    f"but only {geo} eigenvector(s) (Jordan chain of length {k}): "
                                    f"free responses grow like t^{k - 1}")
    return StabilityVerdict(False, True, "marginally stable",
                            f"{axis.size} simple pole(s) on the imaginary axis")


@dataclass(frozen=True)
class OpenLoopAnalysis:
    tf: dict  # (output, input) -> TransferFunction
    poles: np.ndarray
    zeros: dict  # (output, input) -> zeros of that entry
    controllability_rank: int  # with the control inputs u1, u2
    observability_rank: int  # with the outputs x, y
    n_states: int
    stability: StabilityVerdict

    @property
    def controllable(self):
        return self.controllability_rank == self.n_states

    @property
    def observable(self):
        return self.observability_rank == self.n_states


def analyse_open_loop(model, control_inputs=("u1", "u2"), coeff_rtol=COEFF_RTOL) -> OpenLoopAnalysis:
    """Transfer matrix, poles, zeros, controllability/observability and stability of ``model``."""
    sys = model.ss()
    tfs = transfer_matrix(sys, coeff_rtol)
    iu = [list(model.inputs).index(n) for n in control_inputs]
    n = model.A.shape[0]
    return OpenLoopAnalysis(
        tf=tfs,
        poles=np.linalg.eigvals(model.A),
        zeros={k: (g.zeros() if np.any(g.num[0][0]) else np.array([])) for k, g in tfs.items()},
        controllability_rank=int(np.linalg.matrix_rank(ct.ctrb(model.A, model.B[:, iu]))),
        observability_rank=int(np.linalg.matrix_rank(ct.obsv(model.A, model.C))),
        n_states=n,
        stability=stability(model.A),
    )
