"""The project's error hierarchy, rooted in built-in exception types."""


class QuadcosimError(Exception):
    """Base class of every error raised on purpose by this project."""


class PlantParameterError(QuadcosimError, ValueError):
    """A plant parameter (mass, inertia, span, gravity, integrator setting) is invalid."""


class ScenarioError(QuadcosimError, ValueError):
    """A scenario (YAML file or mapping) is invalid.

    ``problems`` lists every problem found, each as ``"key.path: message"``.
    """

    def __init__(self, problems, source=None):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        self.source = source
        where = f"{source}: " if source else ""
        if len(self.problems) == 1:
            msg = f"{where}{self.problems[0]}"
        else:
            lines = "\n".join(f"  - {p}" for p in self.problems)
            msg = f"{where}{len(self.problems)} problems:\n{lines}"
        super().__init__(msg)


class SimulationError(QuadcosimError, RuntimeError):
    """A co-simulation failed (FMU error status, non-finite signal, divergence)."""

    def __init__(self, message, time=None, signal=None):
        self.time = time
        self.signal = signal
        super().__init__(message)


class FMUBuildError(QuadcosimError, RuntimeError):
    """Building or validating an FMU failed."""
