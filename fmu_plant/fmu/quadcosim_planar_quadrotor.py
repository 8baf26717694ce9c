"""PythonFMU model script of the planar quadrotor (FMI 2.0 co-simulation).

The file name is unique to this project on purpose: pythonfmu caches the model module
by file name inside a host process (and re-runs this script at every fmi2Instantiate:
``GuardedSlave``'s metaclass then hands back the class defined by the first import, see
``slave_support``). The physics comes from ``quadcosim_plantcore``, a
verbatim copy of ``fmu_plant/core`` that the builder puts beside this script inside the
FMU's resources, so the FMU needs nothing from this project at run time.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status
from quadcosim_plantcore import INTEGRATORS, PlantParameterError, PlantParams, integrate
from quadcosim_plantcore._generated import INPUT_NAMES, SIGNAL_DESCRIPTIONS, STATE_NAMES, inputs_of
from quadcosim_plantcore.params import DESCRIPTIONS, check_value
from quadcosim_plantcore.slave_support import DEFAULT_EXPERIMENT, GuardedSlave, callback_failed, guards_itself

_isfinite = math.isfinite

#: the state (the outputs) and the inputs, with their descriptions, as fmu_plant/symbolic.py defines them (the
#: generated code): an input added there is an input of this FMU, held over each step and passed to the
#: generated right-hand side in its order (``inputs_of``: the generated attribute reads, as fast as typed ones)
STATES = STATE_NAMES
STATE_DESCRIPTIONS = tuple(SIGNAL_DESCRIPTIONS[n] for n in STATES)
INPUTS = INPUT_NAMES
INPUT_DESCRIPTIONS = tuple(SIGNAL_DESCRIPTIONS[n] for n in INPUTS)


class PlanarQuadrotor(GuardedSlave, Fmi2Slave):
    LOG_ERROR = Fmi2Status.error
    author = "quadcosim developers"
    license = "MIT"
    version = "0.1.0"
    description = (
        "Nonlinear planar quadrotor (Analysis and Control of a Planar Quadrotor, corrected): "
        "inputs held over each communication step, fixed-step RK4 (or explicit Euler) sub-steps."
    )
    #: With every start value as it is (u1 = m g: the hover thrust, the other inputs 0, the vehicle at
    #: rest at the origin), a tool's default run shows the equilibrium, not a free fall; start with
    #: a tilt (phi0 = 0.1) to see the coupling: it drifts sideways and sinks. 5 s shows both.
    default_experiment = DefaultExperiment(*DEFAULT_EXPERIMENT)  # the same for every FMU of the project

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = PlantParams()
        self.m = defaults.m
        self.g = defaults.g
        self.L = defaults.L
        self.J = defaults.J
        self.max_substep = 1e-3
        self.integrator = "rk4"
        for name in INPUTS:
            setattr(self, name, 0.0)
        self.u1 = defaults.hover_thrust  # the start value: a default run hovers
        for name in STATES:
            setattr(self, name + "0", 0.0)
            setattr(self, name, 0.0)
        self._time = 0.0
        self._init_guard()

        for name, desc in zip(STATES, STATE_DESCRIPTIONS):
            self.register_variable(
                Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                     initial=Fmi2Initial.calculated, description=desc)
            )
        for name, desc in zip(INPUTS, INPUT_DESCRIPTIONS):
            self.register_variable(
                Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                     description=desc, setter=self._input_setter(name))
            )
        for name in ("m", "g", "L", "J"):
            self.register_variable(
                Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                     initial=Fmi2Initial.exact, description=DESCRIPTIONS[name],
                     setter=self._param_setter(name))
            )
        for name, desc in zip(STATES, STATE_DESCRIPTIONS):
            self.register_variable(
                Real(name + "0", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                     initial=Fmi2Initial.exact, description="Initial value: " + desc,
                     setter=self._input_setter(name + "0", "parameter"))
            )
        self.register_variable(
            Real("max_substep", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                 initial=Fmi2Initial.exact, description="Longest integrator sub-step",
                 setter=self._substep_setter)
        )
        self.register_variable(
            String("integrator", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                   initial=Fmi2Initial.exact, description="Fixed-step integrator: 'rk4' (default) or 'euler'",
                   setter=self._integrator_setter)
        )
        self._fast_exchange(INPUTS, STATES)  # (GuardedSlave.set_real/get_real: the per-step exchange)
        # a restored FMU state must hold what the setters accept (GuardedSlave._set_fmu_state)
        self._state_checks = {name: _check(name) for name in ("m", "g", "L", "J")}
        self._state_checks["max_substep"] = _check_substep
        self._state_checks["integrator"] = _check_integrator

    # ----------------------------------------------------------------- setters
    def _param_setter(self, name):
        def setter(value):
            try:
                v = check_value(name, value)
            except PlantParameterError as e:
                self._error(f"parameter {e}; value refused")
                return
            setattr(self, name, v)
        return setter

    def _substep_setter(self, value):
        v = float(value)
        problem = _check_substep(v)
        if problem:
            self._error(f"parameter max_substep = {v!r} {problem}; value refused")
            return
        self.max_substep = v

    def _integrator_setter(self, value):
        v = str(value)
        problem = _check_integrator(v)
        if problem:
            self._error(f"parameter integrator = {v!r} {problem}; value refused")
            return
        self.integrator = v

    # --------------------------------------------------------------- lifecycle
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._time = float(start_time or 0.0)

    def exit_initialization_mode(self):
        for name in STATES:
            setattr(self, name, getattr(self, name + "0"))

    @guards_itself  # (the per-step callback: the guard is its try/except, one Python call less)
    def do_step(self, current_time, step_size):
        try:
            if (self._failed or not step_size > 0.0 or step_size - step_size != 0.0) \
                    and self._refuse_step(current_time, step_size):  # (the checks, inlined first)
                return False
            state = (self.x, self.y, self.phi, self.vx, self.vy, self.omega)
            try:
                new = integrate(state, inputs_of(self), (self.m, self.g, self.L, self.J), step_size,
                                self.max_substep, self.integrator)
            except (ArithmeticError, ValueError) as e:
                self._error(f"integration failed at t = {current_time!r}: {e}")
                return False
            if not _isfinite(sum(new)):
                for name, value in zip(STATES, new):
                    if not _isfinite(value):
                        self._error(
                            f"state {name} became non-finite ({value!r}) in the step from t = {current_time!r} "
                            f"of {step_size!r} s; the state is kept at its last finite value"
                        )
                        return False
            self.x, self.y, self.phi, self.vx, self.vy, self.omega = new
            self._time = current_time + step_size
            return True
        except BaseException as e:  # noqa: B036 - the guard (slave_support.guards_itself)
            return callback_failed(self, "do_step", e, (current_time, step_size))

    # ---------------------------------------------------------------- FMU state
    # (restoring: GuardedSlave._set_fmu_state checks every entry, then sets them, _time included)
    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_time"] = self._time
        return state


def _check(name):
    def check(value):
        try:
            check_value(name, value)
        except PlantParameterError as e:
            return str(e)
        return None
    return check


def _check_substep(value):
    return None if math.isfinite(value) and value > 0.0 else "must be a finite number > 0 s"


def _check_integrator(value):
    return None if value in INTEGRATORS else f"must be one of {', '.join(INTEGRATORS)}"
