"""PythonFMU model script: a first-order lag whose model keeps part of its state in an attribute it never
registers (``self.memory``), so pythonfmu's FMU state (--handle-state) leaves it out. The FMUEnv restore
check must find this (tests/test_rl_fmu_env_restore.py). y' = (u - y) / tau + memory, memory += 0.1 y h.
"""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment


class HiddenState(Fmi2Slave):
    author = "quadcosim developers"
    license = "MIT"
    description = "A lag with an unregistered state (restore-check test model)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.u = 1.0
        self.tau = 0.5
        self.memory = 0.0  # NOT registered: not in the FMU state
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact))
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("tau", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                                    initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        self.memory += 0.1 * self.y * step_size
        self.y += step_size * ((self.u - self.y) / self.tau + self.memory)
        return True
