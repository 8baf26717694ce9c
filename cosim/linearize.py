"""Linearisation of the plant about hover, three ways, and the controllers' hover model.

* :func:`analytic_linearization` evaluates the Jacobians generated from the one sympy
  definition (:func:`fmu_plant.dynamics.jacobians`); gravity becomes the paper's third
  input through the parameter Jacobian d f / d g.
* :func:`fmu_linearization` treats the plant FMU as a black box. Input (and gravity)
  perturbations start from one saved FMU state (fmi2GetFMUstate / fmi2SetFMUstate);
  initial-state perturbations re-initialise the instance (fmi2Reset) with perturbed start
  values. Central differences of the outputs after one communication step ``h`` give the
  discrete map ``x+ = Phi x + Gamma u``; the continuous-time A, B follow from the matrix
  logarithm of the block matrix [[Phi, Gamma], [0, I]] divided by ``h`` (exact for a
  zero-order hold; the FMU's RK4 reproduces exp(M h) exactly here because the hover
  linearisation is nilpotent, M^5 = 0). C and D are read from the outputs before any step.
* :func:`directional_linearization` asks the native FMU (FMI 2.0 or 3.0, Co-Simulation) for its
  directional derivatives (``fmi2GetDirectionalDerivative``: exact, from the C Jacobians generated
  from the sympy model) of the derivatives der(x).. and the outputs with respect to the states, the
  inputs and g, at the operating point set as start values: no differences, no step, no logarithm.

All three return a :class:`LinearModel` with the paper's inputs (u1, u2, g) and, by default,
the paper's outputs (x, y); ``outputs="state"`` gives the full state instead.
:mod:`analysis.linearize` offers them to the analysis (its errors as AnalysisError); this module is
the one implementation, here in the co-simulation layer so that the LQR and MPC blocks of a scenario
can design on the plant FMU (:mod:`cosim.controller_model`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmikit.errors import QuadcosimError
from fmu_plant.core.params import PlantParams
from fmu_plant.dynamics import INPUT_NAMES, STATE_NAMES, hover_input, jacobians


class LinearizationError(QuadcosimError, ValueError):
    """A linearisation cannot be done as asked (unknown output, bad step, an FMU without derivatives)."""


#: the paper's inputs: thrust, moment and gravity (Eq. 6)
PAPER_INPUTS = ("u1", "u2", "g")
#: the paper's outputs (Eq. 12)
PAPER_OUTPUTS = ("x", "y")


@dataclass(frozen=True)
class LinearModel:
    """dx = A dx + B du, dy = C dx + D du about an operating point."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple
    inputs: tuple
    outputs: tuple
    x0: np.ndarray
    u0: np.ndarray
    params: PlantParams
    method: str

    def ss(self, name=None):
        """The model as a python-control StateSpace with named signals."""
        import control as ct

        return ct.ss(self.A, self.B, self.C, self.D, states=list(self.states),
                     inputs=list(self.inputs), outputs=list(self.outputs),
                     name=name or f"linear_{self.method}")


def _index(names, name, what):
    try:
        return tuple(names).index(name)
    except ValueError:
        raise LinearizationError(f"unknown {what} {name!r} (has: {', '.join(names)})") from None


def _output_rows(outputs):
    if outputs == "state":
        return tuple(STATE_NAMES)
    outputs = tuple(outputs)
    for n in outputs:
        _index(STATE_NAMES, n, "output")
    return outputs


def hover_point(params=None, position=(0.0, 0.0)):
    """(x0, u0): the hover state at ``position`` and the input [u1, u2, g] = [m g, 0, g]."""
    p = PlantParams.from_mapping(params) if params is not None else PlantParams()
    x0 = np.array([position[0], position[1], 0.0, 0.0, 0.0, 0.0])
    return x0, np.array([*hover_input(p), p.g])


def analytic_linearization(params=None, x0=None, u0=None, outputs=PAPER_OUTPUTS) -> LinearModel:
    """A, B, C, D from the generated Jacobians; inputs (u1, u2, g).

    ``x0``, ``u0`` ([u1, u2]) default to hover; the operating point need not be an
    equilibrium (the Jacobians are simply evaluated there).
    """
    p = PlantParams.from_mapping(params) if params is not None else PlantParams()
    hx, hu = hover_point(p)
    x0 = hx if x0 is None else np.asarray(x0, float)
    u0 = hu[:2] if u0 is None else np.asarray(u0, float)[:2]
    A, B_all, dfdp = jacobians(x0, [*u0, 0.0, 0.0, 0.0], p)
    B = np.column_stack([B_all[:, INPUT_NAMES.index("u1")], B_all[:, INPUT_NAMES.index("u2")],
                         dfdp[:, 1]])  # dfdp columns: m, g, L, J
    outs = _output_rows(outputs)
    C = np.eye(len(STATE_NAMES))[[STATE_NAMES.index(n) for n in outs]]
    D = np.zeros((len(outs), 3))
    return LinearModel(A, B, C, D, tuple(STATE_NAMES), PAPER_INPUTS, outs, x0,
                       np.array([*u0, p.g]), p, "analytic")


def _discrete_to_continuous(Phi, Gamma, h):
    n, m = Gamma.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = Phi
    M[:n, n:] = Gamma
    M[n:, n:] = np.eye(m)
    import scipy.linalg  # (here: importing the module costs no scipy; start-up, docs/decisions.md)

    L = scipy.linalg.logm(M)
    if np.iscomplexobj(L):
        if np.max(np.abs(L.imag)) > 1e-9:
            raise LinearizationError("matrix logarithm of the discrete map is not real: step h too long")
        L = L.real
    return L[:n, :n] / h, L[:n, n:] / h


def _state_columns(fmu, start_values, x0, base_inputs, h, eps):
    """C and Phi columns: fmi2Reset + re-initialisation with each state perturbed by +-eps."""
    n = len(x0)
    C, Phi = np.zeros((n, n)), np.zeros((n, n))
    for i in range(n):
        cols = []
        for sign in (1.0, -1.0):
            xi = np.array(x0, float)
            xi[i] += sign * eps
            fmu.reset(start_values(xi))
            y_init = np.array(fmu.outputs())
            y_next = np.array(fmu.step(base_inputs, 0.0, h))
            cols.append((y_init, y_next))
        C[:, i] = (cols[0][0] - cols[1][0]) / (2 * eps)
        Phi[:, i] = (cols[0][1] - cols[1][1]) / (2 * eps)
    return C, Phi


def _input_columns(fmu, g0, base_inputs, h, eps):
    """D and Gamma columns (u1, u2, g): each input perturbed by +-eps from one saved FMU state."""
    from fmu_plant.plant_fmu import PLANT_INPUTS

    n = len(fmu.outputs())
    D, Gamma = np.zeros((n, len(PAPER_INPUTS))), np.zeros((n, len(PAPER_INPUTS)))
    saved = fmu.get_state()
    try:
        for j, name in enumerate(PAPER_INPUTS):
            res = []
            for sign in (1.0, -1.0):
                fmu.set_state(saved, time=0.0)
                ins = list(base_inputs)
                if name == "g":
                    fmu.set({"g": g0 + sign * eps})
                else:
                    ins[PLANT_INPUTS.index(name)] += sign * eps
                    fmu.set({name: ins[PLANT_INPUTS.index(name)]})
                y_now = np.array(fmu.outputs())  # direct feedthrough (before any step)
                y_next = np.array(fmu.step(ins, 0.0, h))
                res.append((y_now, y_next))
                if name == "g":
                    fmu.set({"g": g0})
            D[:, j] = (res[0][0] - res[1][0]) / (2 * eps)
            Gamma[:, j] = (res[0][1] - res[1][1]) / (2 * eps)
    finally:
        fmu.free_state(saved)
    return D, Gamma


def fmu_linearization(fmu_path, params=None, x0=None, u0=None, h=1e-2, eps=1e-4,
                      outputs=PAPER_OUTPUTS, integrator="rk4", max_substep=1e-3) -> LinearModel:
    """Black-box linearisation of the plant FMU at (x0, u0) (default hover).

    Exact (up to the finite differences) at an equilibrium. Away from one the perturbed
    steps follow a moving trajectory and the logarithm of their map differs from the
    Jacobian by O(h): use a short ``h`` there.

    Args:
        fmu_path: the plant FMU
        h: communication step of the perturbed steps (s)
        eps: perturbation of each state, input and of g (central differences); the
            truncation error is O(eps^2) (the dynamics are smooth), the rounding error
            about 1e-16 / (eps h), both far below 1e-5 for the defaults
    """
    from fmu_plant.plant_fmu import PLANT_OUTPUTS

    from .plants import acquire_plant

    if not (h > 0 and eps > 0):
        raise LinearizationError(f"h and eps must be > 0, got h={h!r}, eps={eps!r}")
    p = PlantParams.from_mapping(params) if params is not None else PlantParams()
    hx, hu = hover_point(p)
    x0 = hx if x0 is None else np.asarray(x0, float)
    u0 = hu[:2] if u0 is None else np.asarray(u0, float)[:2]
    base_inputs = [float(u0[0]), float(u0[1]), 0.0, 0.0, 0.0]

    def start_values(x_init):
        return {**p.as_dict(), **{s + "0": float(v) for s, v in zip(PLANT_OUTPUTS, x_init)},
                "integrator": integrator, "max_substep": float(max_substep)}

    # the process's pooled FMU instance (re-initialised by fmi2Reset), as the master uses it
    fmu, release = acquire_plant(fmu_path, p, x0, integrator, max_substep)
    ok = False
    try:
        C_full, Phi = _state_columns(fmu, start_values, x0, base_inputs, h, eps)
        fmu.reset(start_values(x0))
        D_full, Gamma = _input_columns(fmu, p.g, base_inputs, h, eps)
        fmu.reset(start_values(x0))  # leave it as acquired
        ok = True
    finally:
        release(fmu, ok)
    # the start values x0 set the state, the outputs measure C x: map the measured
    # output responses back to the state (C is the identity for this FMU, but measured)
    Cinv = np.linalg.inv(C_full)
    A, B = _discrete_to_continuous(Cinv @ Phi, Cinv @ Gamma, h)
    outs = _output_rows(outputs)
    rows = [PLANT_OUTPUTS.index(o) for o in outs]
    return LinearModel(A, B, C_full[rows], D_full[rows], tuple(STATE_NAMES), PAPER_INPUTS, outs, x0,
                       np.array([*u0, p.g]), p, "fmu")


def provides_directional_derivatives(fmu_path) -> bool:
    """Whether the Co-Simulation FMU declares directional derivatives (the native FMUs do, pythonfmu's not)."""
    from fmikit.archive import read_model_description

    md = read_model_description(fmu_path)
    if md.fmiVersion.startswith("3."):  # fmpy 0.3 does not read FMI 3.0's providesDirectionalDerivatives
        from fmikit.archive import parse_xml, read_member

        path = Path(fmu_path)
        xml = (path / "modelDescription.xml").read_bytes() if path.is_dir() else read_member(path, "modelDescription.xml")
        cs = parse_xml(xml, path, "modelDescription.xml").find("CoSimulation")
        return cs is not None and cs.get("providesDirectionalDerivatives") in ("true", "1")
    return bool(md.coSimulation is not None and md.coSimulation.providesDirectionalDerivative)


def directional_linearization(fmu_path, params=None, x0=None, u0=None, outputs=PAPER_OUTPUTS) -> LinearModel:
    """A, B, C, D from the FMU's directional derivatives at (x0, u0) (default hover); inputs (u1, u2, g).

    The FMU must provide directional derivatives (the native FMUs, FMI 2.0 or 3.0) and declare the
    state derivatives ``der(x)``..; the pythonfmu FMU does neither (a LinearizationError says so).
    """
    from fmu_plant.plant_fmu import PLANT_OUTPUTS, PlantFMU

    if not provides_directional_derivatives(fmu_path):
        raise LinearizationError(f"{fmu_path}: the FMU provides no directional derivatives "
                                 "(providesDirectionalDerivative is false): use the native FMU")
    p = PlantParams.from_mapping(params) if params is not None else PlantParams()
    hx, hu = hover_point(p)
    x0 = hx if x0 is None else np.asarray(x0, float)
    u0 = hu[:2] if u0 is None else np.asarray(u0, float)[:2]
    ders = [f"der({n})" for n in STATE_NAMES]
    with PlantFMU(fmu_path, params=p, x0=x0) as fmu:
        missing = [n for n in ders if n not in fmu.variables]
        if missing:
            raise LinearizationError(f"{fmu_path}: no state derivative variables {missing}")
        fmu.set({"u1": float(u0[0]), "u2": float(u0[1])})
        unknowns = [fmu.vr(n) for n in (*ders, *PLANT_OUTPUTS)]

        def column(name):
            return np.array(fmu._call("GetDirectionalDerivative", fmu.slave.getDirectionalDerivative, unknowns,
                                      [fmu.vr(name)], [1.0]))

        states = np.column_stack([column(n) for n in PLANT_OUTPUTS])
        inputs = np.column_stack([column(n) for n in PAPER_INPUTS])
    n = len(STATE_NAMES)
    outs = _output_rows(outputs)
    rows = [n + PLANT_OUTPUTS.index(o) for o in outs]
    return LinearModel(states[:n], inputs[:n], states[rows], inputs[rows], tuple(STATE_NAMES), PAPER_INPUTS, outs,
                       x0, np.array([*u0, p.g]), p, "directional")
