"""Gymnasium environment: fly the planar quadrotor FMU to a goal.

The task (observation features, reward, goal and episode sampling, motor mixing, rendering) on
top of :class:`rl.fmu_env.FMUEnv`, which runs the FMU (one instance, value references resolved
once, resets by FMU state restore or fmi2Reset).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from fmu_plant.core.integrators import integrate
from fmu_plant.core.params import PlantParams
from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS, plant_parameters

from .config import EnvConfig, EnvConfigError
from .fmu_env import FMUEnv
from .interface import OBS_BOUND, Observer, action_to_thrusts, thrusts_to_inputs

ENV_ID = "quadcosim/PlanarQuadrotor-v0"


class DirectPlant:
    """The same integrator the FMU runs (``fmu_plant.core.integrators.integrate``), called
    directly in place of :class:`rl.fmu_session.FMUSession`; only for benchmarking the cost of the
    FMU boundary. ``start`` takes the FMU's start values (m, g, L, J, x0 ... omega0)."""

    kind = "direct"

    def __init__(self, base: dict, config: EnvConfig):
        self._h_max, self._method = config.max_substep, config.integrator
        self.base = dict(base)
        self.counts = {"direct": 0}
        self.start({})

    def start(self, values):
        v = {**self.base, **values}
        self._p = PlantParams(m=v["m"], g=v["g"], L=v["L"], J=v["J"]).as_tuple()
        self._s = tuple(float(v[n + "0"]) for n in PLANT_OUTPUTS)
        self.counts["direct"] += 1
        return list(self._s), "direct"

    def step(self, inputs, t, h):
        self._s = integrate(self._s, inputs, self._p, h, self._h_max, self._method)
        return list(self._s)

    def close(self):
        pass


PLANTS = ("fmu", "direct")


def draw_episode(rng: np.random.Generator, cfg: EnvConfig):
    """Draw one episode's (params, (wind_fx, wind_fy, torque_dist), initial state, goal).

    Always draws in the same order, so a seeded generator fixes the whole episode; the
    evaluation through the co-simulation master draws its episodes with this function too.
    """
    nominal = cfg.params
    m, J = nominal.m, nominal.J
    if cfg.mass_range:
        m *= 1.0 + rng.uniform(-cfg.mass_range, cfg.mass_range)
    if cfg.inertia_range:
        J *= 1.0 + rng.uniform(-cfg.inertia_range, cfg.inertia_range)
    params = nominal.replace(m=m, J=J)
    fx = fy = tau = 0.0
    if cfg.wind_max:
        r, a = cfg.wind_max * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
        fx, fy = r * math.cos(a), r * math.sin(a)
    if cfg.torque_dist_max:
        tau = rng.uniform(-cfg.torque_dist_max, cfg.torque_dist_max)
    x, y = rng.uniform(-cfg.start_box, cfg.start_box, size=2)
    if rng.uniform() < cfg.rest_start_prob:
        state = (float(x), float(y), 0.0, 0.0, 0.0, 0.0)
    else:
        vx, vy = rng.uniform(-cfg.v0_max, cfg.v0_max, size=2)
        phi = rng.uniform(-cfg.phi0_max, cfg.phi0_max)
        omega = rng.uniform(-cfg.omega0_max, cfg.omega0_max)
        state = tuple(float(v) for v in (x, y, phi, vx, vy, omega))
    goal = tuple(float(v) for v in rng.uniform(-cfg.goal_box, cfg.goal_box, size=2))
    return params, (float(fx), float(fy), float(tau)), state, goal


def draw_extras(rng: np.random.Generator, cfg: EnvConfig, state):
    """Draw one episode's gust and moving reference after :func:`draw_episode` (nothing is drawn
    when ``gust_prob`` and ``track_prob`` are 0, so older settings keep their episodes).

    Returns (gust or None: (amp_x, amp_y, start, duration)), (reference or None: a
    :class:`controllers.trajectory.Trajectory` with feed-forward), the initial state (a tracking
    episode starts within 0.2 m of the reference's first point)."""
    from controllers.trajectory import Trajectory

    gust = ref = None
    if cfg.gust_prob and rng.uniform() < cfg.gust_prob:
        ax, ay = rng.uniform(-1.0, 1.0, size=2) * (cfg.gust_max_x, cfg.gust_max_y)
        gust = (float(ax), float(ay), float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.5, 1.5)))
    if cfg.track_prob and rng.uniform() < cfg.track_prob:
        shape = "circle" if rng.uniform() < 0.5 else "lemniscate"
        period = float(rng.uniform(cfg.track_period_min, cfg.track_period_max))
        size = float(rng.uniform(cfg.track_size_min, cfg.track_size_max))
        cx, cy = rng.uniform(-0.5 * cfg.goal_box, 0.5 * cfg.goal_box, size=2)
        if rng.uniform() < 0.5:  # clockwise / mirrored: the same shape run backwards in time
            period = -period
        ref = _Reference(Trajectory(shape, abs(period), size, (float(cx), float(cy)), feed_forward=True), period < 0)
        x0, y0, _, _ = ref.state(0.0)
        dx, dy = rng.uniform(-0.2, 0.2, size=2)
        state = (x0 + float(dx), y0 + float(dy), *state[2:])
    return gust, ref, state


class _Reference:
    """A trajectory, optionally mirrored in x (clockwise circle, mirrored figure eight)."""

    def __init__(self, traj, mirror: bool):
        self.traj, self.mirror = traj, mirror

    def state(self, t):
        x, y, vx, vy = self.traj.state(t)
        if self.mirror:
            x, vx = 2.0 * self.traj.cx - x, -vx
        return x, y, vx, vy


def gust_value(gust, t: float) -> tuple[float, float]:
    """The 1 - cos gust's (fx, fy) at time t (0 outside its window)."""
    if gust is None:
        return 0.0, 0.0
    ax, ay, start, dur = gust
    tau = t - start
    if tau < 0.0 or tau > dur:
        return 0.0, 0.0
    s = 0.5 * (1.0 - math.cos(2.0 * math.pi * tau / dur))
    return ax * s, ay * s


class PlanarQuadrotorEnv(FMUEnv):
    """
    ## Description

    A planar quadrotor (the paper "Analysis and Control of a Planar Quadrotor", corrected)
    must fly from an initial state to a goal position and hover there. The plant is the
    project's FMI 2.0 co-simulation FMU, stepped through fmpy: one ``fmi2DoStep`` of
    ``dt`` = 0.02 s per control step, integrated inside the FMU with RK4 sub-steps of at
    most 1 ms, the motor thrusts held over the step.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: the two motor thrusts, F_i = motor_max (a_i + 1) / 2,
    with ``motor_max = thrust_to_weight * m g / 2`` (default ``thrust_to_weight`` = 2: each
    motor up to twice its share of the hover thrust, 1.76 N; total thrust-to-weight 2, a
    realistic small quadrotor). Action (0, 0) is hover. F1 is the right rotor (+L/2),
    u1 = F1 + F2, u2 = (L/2)(F1 - F2).

    ## Observation Space

    ``Box(-10, 10, (11,), float32)``:

    | index | observation | unit / scaling |
    |---|---|---|
    | 0, 1 | goal minus position (ex, ey), scaled to a length <= 1.5 m | m |
    | 2, 3 | velocity (vx, vy) | 0.5 s/m |
    | 4, 5 | sin(phi), cos(phi) | - |
    | 6 | angular rate omega | 0.1 s/rad |
    | 7, 8 | integral of (ex, ey) while within 0.3 m of the goal, clipped to +-0.2 m s | / 0.2 |
    | 9, 10 | previous action | - |

    ## Rewards

    Per step, times ``reward_scale`` (0.1): ``w_alive`` - ``w_dist`` |e| +
    ``w_precision`` exp(-|e| / 0.05 m) - ``w_tilt`` phi^2 - ``w_rate`` omega^2 -
    ``w_vel`` |v|^2 - ``w_effort`` |a|^2 - ``w_smooth`` |a - a_prev|^2, and
    -``crash_penalty`` on termination; with ``w_overshoot`` > 0 also - ``w_overshoot`` sum_i max(0,
    -sign(e_i) (v_i - v_ref_i))^2, the speed away from the goal along each axis (past it). The step
    is rewarded for being close to the goal, level and calm, with little effort (deviation from hover)
    and smooth commands.

    ## Starting State

    Position uniform in the start box (+-1 m), goal uniform in the goal box (+-1 m). With
    probability ``rest_start_prob`` the quadrotor starts at rest, otherwise with velocities
    up to 0.5 m/s, tilt up to 0.3 rad and rate up to 1 rad/s. ``reset(options=...)``
    accepts ``{"state": [6 values], "goal": [x, y]}`` to fix either.

    ## Episode End (Termination and Truncation)

    * Termination: leaving the flight box (|x| or |y| > 3 m) or flipping (|phi| > pi/2).
    * Truncation: the time limit ``episode_time`` (5 s, 250 steps).

    ``info["is_success"]`` at the end of an episode: within 5 cm of the goal with
    |phi| < 0.1 rad for the last second (False when terminated).

    ## Arguments

    ``gymnasium.make("quadcosim/PlanarQuadrotor-v0", render_mode="rgb_array", config=EnvConfig(...),
    fmu_path=None, plant="fmu", fmu="python")``. ``fmu`` picks the plant FMU built by
    :func:`fmu_plant.build.ensure_fmu` when no ``fmu_path`` is given: ``"python"`` (pythonfmu)
    or ``"native"`` (the same plant compiled to C, bit-identical trajectories, faster). ``config`` may also be a mapping of :class:`rl.config.EnvConfig`
    fields. ``plant="direct"`` steps the same integrator directly instead of the FMU (for
    benchmarks only). Domain randomisation: ``mass_range``, ``inertia_range`` (relative),
    ``wind_max`` (N, constant per episode, through the FMU's wind_fx/wind_fy inputs),
    ``torque_dist_max`` (N m, through torque_dist).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, config=None, fmu_path=None, plant="fmu", render_mode=None, render_size=(400, 400),
                 fmu="python"):
        self.config = cfg = EnvConfig.from_mapping(config)
        if plant not in PLANTS:
            raise EnvConfigError(f"plant: expected one of {', '.join(PLANTS)}, got {plant!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvConfigError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        if plant == "fmu" and fmu_path is None:
            from fmu_plant.build import ensure_fmu

            fmu_path = ensure_fmu(fmu)  # in default_build_dir(): $QUADCOSIM_BUILD_DIR honoured
        self.nominal = cfg.params
        self.rest_state = (0.0,) * 6
        # the start values of the FMU's saved state: at rest at the origin, nominal plant. An
        # episode from rest restores it (fmi2SetFMUstate; m and J are tunable), any other fmi2Reset
        base = plant_parameters(self.nominal, self.rest_state, cfg.integrator, cfg.max_substep)
        super().__init__(None if plant == "direct" else fmu_path, inputs=PLANT_INPUTS, observations=PLANT_OUTPUTS,
                         step_size=cfg.dt, episode_time=cfg.episode_time, base_start_values=base,
                         instance_name="rl_env", plant=DirectPlant(base, cfg) if plant == "direct" else None)
        self.render_mode = render_mode
        self.render_size = tuple(render_size)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / cfg.dt))}
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observer = Observer(cfg)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(len(self.observer.spec.features),),
                                            dtype=np.float32)
        self.motor_max = cfg.motor_max
        self._dist = (0.0, 0.0, 0.0)
        self.params = self.nominal
        self.state = list(self.rest_state)
        self.goal = (0.0, 0.0)
        self.ref_velocity = (0.0, 0.0)
        self.reference = None  # a moving reference of this episode (None: the fixed goal)
        self.gust = None
        self.thrusts = (0.5 * self.motor_max, 0.5 * self.motor_max)
        self._prev = (0.0, 0.0)
        self._recent_ok = 0
        self._trail = []

    # ------------------------------------------------------- FMUEnv hooks
    def episode_start_values(self, options):
        unknown = sorted(set(options) - {"state", "goal", "restore"})
        if unknown:
            raise EnvConfigError(f"reset options: unknown key(s) {', '.join(unknown)}")
        params, dist, state, goal = draw_episode(self.np_random, self.config)
        self.gust, self.reference, state = draw_extras(self.np_random, self.config, state)
        if options.get("restore"):
            state = self.rest_state
        if "state" in options:
            state = tuple(float(v) for v in options["state"])
            if len(state) != 6 or not all(math.isfinite(v) for v in state):
                raise EnvConfigError(f"reset options: 'state' must be 6 finite numbers, got {options['state']!r}")
        if "goal" in options:
            goal = tuple(float(v) for v in options["goal"])
            if len(goal) != 2 or not all(math.isfinite(v) for v in goal):
                raise EnvConfigError(f"reset options: 'goal' must be 2 finite numbers, got {options['goal']!r}")
        self.params, self._dist, self.goal = params, dist, goal
        self.ref_velocity = (0.0, 0.0)
        if "goal" in options:
            self.reference = None
        self._set_reference(self.start_time)
        return plant_parameters(params, state)

    def _set_reference(self, t):
        """The goal and the reference velocity at time t (a moving reference's, else the fixed goal at rest)."""
        if self.reference is not None:
            x, y, vx, vy = self.reference.state(t)
            self.goal, self.ref_velocity = (x, y), (vx, vy)

    def action_to_inputs(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        if not np.all(np.isfinite(a)):
            raise EnvConfigError(f"action: must be finite, got {action!r}")
        self._prev = self.observer.prev_action
        f1, f2 = action_to_thrusts(a, self.motor_max)
        u1, u2 = thrusts_to_inputs(f1, f2, self.nominal.L)
        self.thrusts = (f1, f2)
        if self.gust is None:
            return a, (u1, u2, *self._dist)
        gx, gy = gust_value(self.gust, self.t)
        return a, (u1, u2, self._dist[0] + gx, self._dist[1] + gy, self._dist[2])

    def observe(self, values, action=None):
        if action is None:  # a new episode
            self.state = list(values)
            self.thrusts = (0.5 * self.motor_max, 0.5 * self.motor_max)
            self._recent_ok = 0
            self._trail = [(self.state[0], self.state[1])]
            self.observer.reset()
        else:
            self.state = values
            self.observer.record_action(action)
            self._trail.append((values[0], values[1]))
            self._set_reference(self.t)
        return self.observer.observe(values, self.goal, self.ref_velocity)

    def is_terminated(self, obs, action, info):
        cfg = self.config
        x, y, phi = self.state[:3]
        return bool(abs(x) > cfg.flight_box or abs(y) > cfg.flight_box or abs(phi) > cfg.max_tilt)

    def step_reward(self, obs, a, info, terminated):
        cfg = self.config
        x, y, phi, vx, vy, omega = self.state
        prev = self._prev
        ex, ey = self.goal[0] - x, self.goal[1] - y
        dist = math.hypot(ex, ey)
        da0, da1 = a[0] - prev[0], a[1] - prev[1]
        evx, evy = vx - self.ref_velocity[0], vy - self.ref_velocity[1]
        r = (cfg.w_alive - cfg.w_dist * dist + cfg.w_precision * math.exp(-dist / cfg.precision_scale)
             - cfg.w_tilt * phi * phi - cfg.w_rate * omega * omega - cfg.w_vel * (evx * evx + evy * evy)
             - cfg.w_effort * float(a[0] * a[0] + a[1] * a[1]) - cfg.w_smooth * float(da0 * da0 + da1 * da1))
        if cfg.w_overshoot:  # speed away from the goal along each axis (past it), relative to the reference
            ox = max(0.0, -evx if ex > 0 else evx) if ex else 0.0
            oy = max(0.0, -evy if ey > 0 else evy) if ey else 0.0
            r -= cfg.w_overshoot * (ox * ox + oy * oy)
        if terminated:
            r -= cfg.crash_penalty
        ok = dist < cfg.success_radius and abs(phi) < cfg.success_tilt
        self._recent_ok = self._recent_ok + 1 if ok else 0
        return float(r * cfg.reward_scale)

    def end_info(self, info, terminated, truncated):
        info["is_success"] = bool(truncated and self._recent_ok >= self.config.success_steps)

    def step_info(self):
        return {"state": np.array(self.state, dtype=np.float64), "goal": np.array(self.goal),
                "t": self.t, "thrusts": self.thrusts, "mass": self.params.m}

    # -------------------------------------------------------------- render
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; use render_mode='rgb_array'")
            return None
        from cosim.viz.drawing import draw_quadrotor, follow_view

        # to scale: a 1 m wide window following the quadrotor (L = 8.6 cm is ~34 px of 400)
        return draw_quadrotor(self.state, self.nominal.L, self.thrusts, self.motor_max, goal=self.goal,
                              view=follow_view(self.state[0], self.state[1], 0.5), size=self.render_size,
                              trail=self._trail, flight_box=self.config.flight_box)
