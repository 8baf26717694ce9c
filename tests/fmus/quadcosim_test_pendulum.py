"""PythonFMU model script of a damped pendulum (FMI 2.0 co-simulation): the second FMU of the
FMUEnv tests (tests/test_rl_fmu_env.py builds it in the test session).

theta'' = (u - damping * theta' - m g l sin(theta)) / (m l^2), theta = 0 hanging down; the
torque u is held over each communication step, integrated with fixed RK4 sub-steps of at most
``max_substep``. The file name is unique on purpose: pythonfmu caches the model module by file
name inside a host process.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment


class Pendulum(Fmi2Slave):
    author = "quadcosim developers"
    license = "MIT"
    description = "Damped pendulum driven by a torque (FMUEnv test model)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.theta = 0.0
        self.omega = 0.0
        self.u = 0.0
        self.theta0 = 0.0
        self.omega0 = 0.0
        self.m = 1.0
        self.l = 1.0
        self.g = 9.81
        self.damping = 0.1
        self.max_substep = 1e-3
        for name, desc in (("theta", "Angle from hanging down (rad)"), ("omega", "Angular rate (rad/s)")):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.calculated, description=desc))
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description="Torque (N m)"))
        for name in ("m", "l", "g", "damping"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable, initial=Fmi2Initial.exact))
        for name in ("theta0", "omega0", "max_substep"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, initial=Fmi2Initial.exact))

    def exit_initialization_mode(self):
        self.theta = float(self.theta0)
        self.omega = float(self.omega0)

    def _rate(self, theta, omega):
        ml2 = self.m * self.l * self.l
        return omega, (self.u - self.damping * omega - self.m * self.g * self.l * math.sin(theta)) / ml2

    def do_step(self, current_time, step_size):
        n = max(1, math.ceil(step_size / self.max_substep - 1e-9))
        h = step_size / n
        th, om = self.theta, self.omega
        f = self._rate
        for _ in range(n):
            k1 = f(th, om)
            k2 = f(th + 0.5 * h * k1[0], om + 0.5 * h * k1[1])
            k3 = f(th + 0.5 * h * k2[0], om + 0.5 * h * k2[1])
            k4 = f(th + h * k3[0], om + h * k3[1])
            th += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            om += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        if not (math.isfinite(th) and math.isfinite(om)):
            return False
        self.theta, self.omega = th, om
        return True
