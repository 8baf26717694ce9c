"""PythonFMU model script of the cascaded PD controller (FMI 2.0 co-simulation).

The file name is unique to this project on purpose: pythonfmu caches the model module by
file name inside a host process. The behaviour is not written here: ``quadcosim_pdcore``
is a verbatim copy of ``controllers/base.py``, ``controllers/pd.py`` and
``controllers/pd_law.py`` that the builder (``controllers/fmu_build.py``) puts beside this
script in the FMU's resources, and every sample calls the very block class the in-process
co-simulation uses, :class:`CascadedPD`.

Sampling: the law is evaluated in ``fmi2DoStep`` at the sample instants
``t0 + j * sample_period`` from the inputs set before that step, and the outputs ``u1, u2``
are held until the next sample (zero-order hold). A master that sets the measured state at
``t_k``, steps the controller and then the plant from ``t_k`` (Gauss-Seidel, controller
first) reproduces the in-process block exactly; a Jacobi master (libcosim) applies each
sample one communication step later. The communication step may be a divisor of
``sample_period`` but must not jump over a sample instant.

Sample instants are found robustly under floating-point time: the next sample is the instant
``t0 + j * sample_period`` of the sample counter ``j``, and a communication point within
``TIME_REL_TOL * sample_period`` of it counts as that instant (masters that add up ``t += h``
in floats drift by ~1e-10 s over 60 s at 1 ms). A step that starts after the instant or would
end beyond it is refused (fmi2Error with a log message naming both times), never a silent
freeze of the outputs. The native PD FMU (``controllers/native/pd_controller.c``) decides the
same way.

A pythonfmu slave must never raise (the wrapper would report fmi2Fatal and destroy the
instance): a bad value is refused with an error log naming it, and every later
``fmi2DoStep`` fails with that message until the instance is reset or its state restored
(``GuardedSlave``, shared with the plant FMU, from ``fmu_plant/core/slave_support.py``).
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status
from quadcosim_pdcore.pd import FIRST_SAMPLE_MODES, PD_INPUTS, CascadedPD
from quadcosim_pdcore.pd_law import (
    MODEL_DEFAULTS,
    PAPER_GAINS,
    PHIDOT_DES_MODES,
    X_LOOP_SIGNS,
    PDLaw,
    PDLawError,
)
from quadcosim_pdcore.slave_support import DEFAULT_EXPERIMENT, GuardedSlave

GAIN_DESCRIPTIONS = {
    "kp1": "Altitude loop proportional gain: u1 = m g + kp1 (y_des - y) - kd1 vy",
    "kd1": "Altitude loop derivative gain",
    "kp2": "x loop proportional gain: phi_des = -kp2 (x_des - x) + kd2 vx",
    "kd2": "x loop derivative gain",
    "kp3": "Attitude loop proportional gain: u2 = kp3 (phi_des - phi) + kd3 (phidot_des - omega)",
    "kd3": "Attitude loop derivative gain",
}
INPUT_DESCRIPTIONS = {
    "x_des": "Setpoint: horizontal position",
    "y_des": "Setpoint: vertical position",
    "x": "Measured horizontal position",
    "y": "Measured vertical position",
    "phi": "Measured roll angle",
    "vx": "Measured horizontal velocity",
    "vy": "Measured vertical velocity",
    "omega": "Measured angular rate",
}
#: tolerance on sample instants, relative to sample_period (floating-point time of the master)
TIME_REL_TOL = 1e-6


class PDController(GuardedSlave, Fmi2Slave):
    LOG_ERROR = Fmi2Status.error
    author = "quadcosim developers"
    license = "MIT"
    version = "0.1.0"
    description = (
        "Cascaded PD controller of the planar quadrotor (corrected x-loop sign, phidot_des by finite "
        "difference or analytic), sampled every sample_period with zero-order hold."
    )
    default_experiment = DefaultExperiment(*DEFAULT_EXPERIMENT)  # the same for every FMU of the project

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in PAPER_GAINS.items():
            setattr(self, name, value)
        for name, value in MODEL_DEFAULTS.items():
            setattr(self, name, value)
        self.phidot_des = PHIDOT_DES_MODES[0]
        self.x_loop_sign = X_LOOP_SIGNS[0]
        self.first_sample = FIRST_SAMPLE_MODES[0]
        for name in PD_INPUTS:
            setattr(self, name, 0.0)
        self.u1 = 0.0
        self.u2 = 0.0
        self._block = None
        self._t0 = 0.0
        self._samples = 0
        self._init_guard()

        for name in PD_INPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description=INPUT_DESCRIPTIONS[name], setter=self._input_setter(name)))
        self.register_variable(Real("u1", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                    initial=Fmi2Initial.exact,
                                    description="Total thrust command (0 before the first sample)"))
        self.register_variable(Real("u2", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                    initial=Fmi2Initial.exact,
                                    description="Moment command (0 before the first sample)"))
        for name, desc in GAIN_DESCRIPTIONS.items():
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable, initial=Fmi2Initial.exact,
                                        description=desc, setter=self._law_setter(name)))
        self.register_variable(Real("m", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                                    initial=Fmi2Initial.exact, description="Controller's model of the mass (hover feed-forward m g)",
                                    setter=self._law_setter("m")))
        self.register_variable(Real("g", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                                    initial=Fmi2Initial.exact, description="Controller's model of gravity",
                                    setter=self._law_setter("g")))
        self.register_variable(Real("sample_period", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, initial=Fmi2Initial.exact,
                                    description="Seconds between samples of the law (also the finite-difference step)",
                                    setter=self._law_setter("sample_period")))
        self.register_variable(String("phidot_des", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed, initial=Fmi2Initial.exact,
                                      description="phidot_des: " + " or ".join(PHIDOT_DES_MODES),
                                      setter=self._choice_setter("phidot_des", PHIDOT_DES_MODES)))
        self.register_variable(String("x_loop_sign", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed, initial=Fmi2Initial.exact,
                                      description="x-loop sign: 'corrected' (stable) or 'printed' (the paper's Eq. 17)",
                                      setter=self._choice_setter("x_loop_sign", X_LOOP_SIGNS)))
        self.register_variable(String("first_sample", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed, initial=Fmi2Initial.exact,
                                      description="'compute' the law at t0, or output 'zero' at t0 (the paper's code)",
                                      setter=self._choice_setter("first_sample", FIRST_SAMPLE_MODES)))
        self._fast_inputs = {v.value_reference: v.name for v in self.vars.values() if v.name in PD_INPUTS}
        # a restored FMU state must hold what the setters accept (GuardedSlave._set_fmu_state)
        self._state_checks = {name: _law_check(name) for name in (*PAPER_GAINS, *MODEL_DEFAULTS)}
        self._state_checks.update(phidot_des=_choice_check(PHIDOT_DES_MODES), x_loop_sign=_choice_check(X_LOOP_SIGNS),
                                  first_sample=_choice_check(FIRST_SAMPLE_MODES), _samples=_count_check)

    # ---------------------------------------------------------------- setters
    def _law_setter(self, name):
        """Gains, m, g and sample_period, validated by PDLaw itself; a tunable value also
        reaches the running law (fixed ones cannot change after initialisation)."""
        check = _law_check(name)

        def setter(value):
            problem = check(value)
            if problem:
                self._error(f"parameter {problem}; value refused")
                return
            v = float(value)
            setattr(self, name, v)
            if self._block is not None and name != "sample_period":
                setattr(self._block.law, name, v)
        return setter

    def _choice_setter(self, name, choices):
        def setter(value):
            v = str(value)
            if v not in choices:
                self._error(f"parameter {name} = {v!r} must be one of {', '.join(choices)}; value refused")
                return
            setattr(self, name, v)
        return setter

    # --------------------------------------------------------------- lifecycle
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t0 = float(start_time or 0.0)

    def _make_block(self):
        law = PDLaw(**{n: getattr(self, n) for n in (*PAPER_GAINS, *MODEL_DEFAULTS)},
                    phidot_des=self.phidot_des, x_loop_sign=self.x_loop_sign)
        block = CascadedPD(law, name=self.instance_name, first_sample=self.first_sample)
        block.reset(self._t0)
        return block

    def exit_initialization_mode(self):
        try:
            self._block = self._make_block()
        except ValueError as e:
            self._error(f"cannot build the PD law: {e}")
        self._samples = 0

    def do_step(self, current_time, step_size):
        if self._refuse_step(current_time, step_size):
            return False
        ts = self.sample_period
        t_next = self._t0 + self._samples * ts
        tol = TIME_REL_TOL * ts
        if abs(current_time - t_next) <= tol:
            u = self._block.step(current_time, [getattr(self, n) for n in PD_INPUTS])
            u1, u2 = float(u[0]), float(u[1])
            if not (math.isfinite(u1) and math.isfinite(u2)):
                self._error(f"the law gave non-finite outputs u1 = {u1!r}, u2 = {u2!r} at t = {current_time!r}")
                return False
            self.u1, self.u2 = u1, u2
            self._samples += 1
            t_next += ts
        elif current_time > t_next + tol:
            self.log(f"sample instant t = {t_next!r} was skipped (step from t = {current_time!r}); the "
                     f"communication step must divide sample_period = {ts!r}", Fmi2Status.error)
            return False
        if current_time + step_size > t_next + tol:
            self.log(f"the step from t = {current_time!r} of {step_size!r} s jumps over the sample instant "
                     f"t = {t_next!r}; use a communication step that divides sample_period = {ts!r}",
                     Fmi2Status.error)
            return False
        return True

    # ---------------------------------------------------------------- FMU state
    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_samples"] = self._samples
        state["_t0"] = self._t0
        block = self._block
        state["_prev_phi_des"] = None if block is None else block.law.prev_phi_des
        state["_skip"] = None if block is None else block._skip
        return state

    def _apply_fmu_state(self, state):  # a state that passed GuardedSlave's checks
        state = dict(state)
        prev = state.pop("_prev_phi_des", None)
        skip = state.pop("_skip", None)
        super()._apply_fmu_state(state)
        if prev is not None:
            if self._block is None:
                self._block = self._make_block()
            self._block.law.prev_phi_des = prev
            self._block._skip = skip


def _law_check(name):
    """Problem text of a gain, m, g or sample_period value (PDLaw's own validation), or None."""
    def check(value):
        try:
            PDLaw(**{name: value})
        except PDLawError as e:
            return str(e)
        return None
    return check


def _choice_check(choices):
    return lambda value: None if value in choices else f"must be one of {', '.join(choices)}"


def _count_check(value):
    return None if value >= 0 else "must be >= 0"
