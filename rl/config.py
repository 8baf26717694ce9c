"""Configuration of the RL environment: one frozen, validated dataclass.

The same :class:`EnvConfig` is saved beside a trained policy (``config.json``) so that
the policy block rebuilds exactly the observation and action mapping of training.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass

from fmikit.errors import QuadcosimError
from fmu_plant.core.params import PlantParams
from fmu_plant.core.params import dataclass_from_mapping as _from_mapping


class EnvConfigError(QuadcosimError, ValueError):
    """An RL environment or training setting is invalid."""


def _positive(name, v):
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise EnvConfigError(f"{name}: must be a finite number > 0, got {v!r}")


def _non_negative(name, v):
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
        raise EnvConfigError(f"{name}: must be a finite number >= 0, got {v!r}")


def dataclass_from_mapping(cls, mapping, what="setting"):
    """``cls(**mapping)`` for a frozen settings dataclass; unknown keys are EnvConfigError."""
    return _from_mapping(cls, mapping, EnvConfigError, what)


@dataclass(frozen=True)
class EnvConfig:
    """Settings of :class:`rl.env.PlanarQuadrotorEnv`.

    Timing: ``dt`` is the control step (one FMU doStep), integrated inside the FMU with
    sub-steps of at most ``max_substep``. Actuators: each motor gives 0 .. ``motor_max``
    where ``motor_max = thrust_to_weight * m g / 2`` of the nominal plant (2.0: each motor
    up to twice its share of the hover thrust, so action 0 is exactly hover). Boxes are
    half-widths around the origin (m). Randomisation ranges are relative (mass, inertia)
    or absolute maxima (wind force in N, disturbance torque in N m), drawn per episode.
    """

    dt: float = 0.02
    max_substep: float = 1e-3
    integrator: str = "rk4"
    episode_time: float = 5.0
    thrust_to_weight: float = 2.0
    # flight box (terminated outside) and the boxes initial positions and goals are drawn from
    flight_box: float = 3.0
    start_box: float = 1.0
    goal_box: float = 1.0
    max_tilt: float = math.pi / 2
    # initial state spread (a fraction of episodes starts at rest)
    rest_start_prob: float = 0.3
    v0_max: float = 0.5
    phi0_max: float = 0.3
    omega0_max: float = 1.0
    # success: within success_radius with |phi| < success_tilt for the last success_time
    success_radius: float = 0.05
    success_tilt: float = 0.1
    success_time: float = 1.0
    # the goal error in the observation is scaled down to at most this length (m): a far
    # goal looks like one obs_error_clip away in its direction ("carrot"), so goals beyond
    # the training distribution are approached as trained
    obs_error_clip: float = 1.5
    # integral of the position error (conditional integration inside int_radius, clipped)
    int_radius: float = 0.3
    int_limit: float = 0.2
    # reward weights (per control step)
    w_alive: float = 1.0
    w_dist: float = 0.5
    w_precision: float = 0.5
    precision_scale: float = 0.05
    w_tilt: float = 1.0
    w_rate: float = 0.005
    w_vel: float = 0.02
    w_effort: float = 0.05
    w_smooth: float = 0.05
    crash_penalty: float = 50.0
    # overshoot: w_overshoot * sum over the axes of max(0, -sign(e_i) (v_i - v_ref_i))^2, the speed away
    # from the goal along each axis (an axis moving past its goal) relative to the reference (0: off)
    w_overshoot: float = 0.0
    reward_scale: float = 0.1
    # domain randomisation (0: off)
    mass_range: float = 0.0
    inertia_range: float = 0.0
    wind_max: float = 0.0
    torque_dist_max: float = 0.0
    # 1 - cos gusts (probability per episode; amplitudes uniform in +-gust_max_x / +-gust_max_y N,
    # start uniform in [0.5, 3] s, duration uniform in [0.5, 1.5] s), through wind_fx / wind_fy
    gust_prob: float = 0.0
    gust_max_x: float = 0.3
    gust_max_y: float = 0.2
    # the tracking observation (the reference's velocity and acceleration, controllers.policy.Observer)
    tracking_obs: bool = False
    accel_scale: float = 0.5
    accel_limit: float = 3.0
    # moving references: the probability of an episode following a circle or a figure eight
    # (controllers.trajectory.Trajectory, starting at t = 0 from its first point, feed-forward on),
    # period and size uniform in the ranges, centre uniform in the goal box
    track_prob: float = 0.0
    track_period_min: float = 3.0
    track_period_max: float = 10.0
    track_size_min: float = 0.2
    track_size_max: float = 1.0
    # nominal plant
    m: float = PlantParams().m
    g: float = PlantParams().g
    L: float = PlantParams().L
    J: float = PlantParams().J

    def __post_init__(self):
        for name in ("dt", "max_substep", "episode_time", "thrust_to_weight", "flight_box", "start_box",
                     "goal_box", "max_tilt", "success_radius", "success_tilt", "success_time",
                     "int_radius", "int_limit", "obs_error_clip", "precision_scale", "reward_scale",
                     "accel_scale", "accel_limit", "track_period_min", "track_period_max", "track_size_min",
                     "track_size_max"):
            _positive(name, getattr(self, name))
        for name in ("v0_max", "phi0_max", "omega0_max", "w_alive", "w_dist", "w_precision", "w_tilt",
                     "w_rate", "w_vel", "w_effort", "w_smooth", "crash_penalty", "w_overshoot", "mass_range",
                     "inertia_range", "wind_max", "torque_dist_max", "gust_max_x", "gust_max_y"):
            _non_negative(name, getattr(self, name))
        for name in ("rest_start_prob", "gust_prob", "track_prob"):
            if not (isinstance(getattr(self, name), (int, float)) and 0.0 <= getattr(self, name) <= 1.0):
                raise EnvConfigError(f"{name}: must be in [0, 1], got {getattr(self, name)!r}")
        if not isinstance(self.tracking_obs, bool):
            raise EnvConfigError(f"tracking_obs: must be true or false, got {self.tracking_obs!r}")
        for lo, hi in (("track_period_min", "track_period_max"), ("track_size_min", "track_size_max")):
            if getattr(self, lo) > getattr(self, hi):
                raise EnvConfigError(f"{lo} ({getattr(self, lo)!r}) is larger than {hi} ({getattr(self, hi)!r})")
        if self.integrator not in ("rk4", "euler"):
            raise EnvConfigError(f"integrator: expected 'rk4' or 'euler', got {self.integrator!r}")
        if self.thrust_to_weight <= 1.0:
            raise EnvConfigError(
                f"thrust_to_weight: must be > 1 (the motors must lift the weight), got {self.thrust_to_weight!r}")
        for rng in ("mass_range", "inertia_range"):
            if getattr(self, rng) >= 1.0:
                raise EnvConfigError(f"{rng}: relative range must be < 1, got {getattr(self, rng)!r}")
        if max(self.start_box, self.goal_box) >= self.flight_box:
            raise EnvConfigError(
                f"start_box ({self.start_box!r}) and goal_box ({self.goal_box!r}) must lie inside "
                f"flight_box ({self.flight_box!r})")
        if self.success_time > self.episode_time:
            raise EnvConfigError(
                f"success_time: {self.success_time!r} s is longer than episode_time {self.episode_time!r} s")
        if abs(round(self.episode_time / self.dt) * self.dt - self.episode_time) > 1e-9:
            raise EnvConfigError(f"episode_time {self.episode_time!r} s is not a multiple of dt {self.dt!r} s")
        PlantParams(m=self.m, g=self.g, L=self.L, J=self.J)  # validates the nominal plant

    # ------------------------------------------------------------ derived
    @property
    def params(self) -> PlantParams:
        return PlantParams(m=self.m, g=self.g, L=self.L, J=self.J)

    @property
    def motor_max(self) -> float:
        """Largest thrust of one motor (N)."""
        return self.thrust_to_weight * self.m * self.g / 2.0

    @property
    def max_steps(self) -> int:
        return int(round(self.episode_time / self.dt))

    @property
    def success_steps(self) -> int:
        return int(round(self.success_time / self.dt))

    # -------------------------------------------------------- (de)serialise
    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_mapping(cls, mapping) -> EnvConfig:
        return dataclass_from_mapping(cls, mapping, "environment setting")

    def to_json(self) -> str:
        return json.dumps(self.as_dict(), indent=2, sort_keys=True)
