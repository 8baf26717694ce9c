"""Flight animations (GIF, or MP4 when imageio-ffmpeg is installed) of recorded runs.

Every frame is drawn by :func:`cosim.viz.drawing.draw_quadrotor`, the same code as the RL
environment's ``rgb_array`` rendering: the quadrotor to scale (body of span L, two rotors,
thrust arrows scaled by F1 and F2), its trail and the setpoint, in one fixed view that
holds the whole flight (a thrust of m g is drawn two spans long, so a hovering rotor's
arrow is one span; arrows are capped at 3 m g), over a grid every :func:`~cosim.viz.drawing.nice_step`
metres (whole metres darker) with a labelled scale bar in the bottom left corner. A second (third...)
result is drawn tinted over the first, with a legend; a time stamp is written on every frame.

Needs imageio and Pillow, the ``studies`` extra (``pip install "quadcosim[studies]"``); without them
:func:`animate` raises :class:`MissingExtraError` saying so.

Frame ``k`` shows simulated time ``t0 + k * speed / fps``; there are ``round(duration *
fps / speed)`` frames for ``duration`` seconds of flight (default: the whole first
result), so the file plays at ``fps`` frames per second, ``speed`` times real time.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmikit.errors import QuadcosimError

#: tints of the overlaid flights (the first flight keeps the drawing's own colours)
OVERLAY_TINTS = ((160, 40, 200), (230, 140, 0), (0, 150, 160))
TEXT = (20, 20, 20)


#: what to install for the animations
EXTRA_HINT = 'pip install "quadcosim[studies]"'
#: frame sizes accepted (pixels)
MIN_SIZE, MAX_SIZE = 32, 4096
#: bounds on the work and memory of one animation (the frames are held in memory, then encoded)
MAX_FRAMES = 20_000
MAX_FRAME_BYTES = 2_000_000_000
#: the highest frame rate each format can play (a GIF's frame delay is a whole number of centiseconds)
MAX_FPS = {".gif": 100.0, ".mp4": 240.0}


class AnimationError(QuadcosimError, ValueError):
    """Bad animation options or a result that cannot be animated."""


class MissingExtraError(QuadcosimError, ImportError):
    """An optional dependency of the animations is not installed."""


def require_imaging():
    """Import Pillow and imageio, or raise :class:`MissingExtraError` naming the extra to install."""
    for module, dist in (("PIL", "Pillow"), ("imageio", "imageio")):
        try:
            __import__(module)
        except ImportError:
            raise MissingExtraError(f"animations need {dist}, which is not installed: {EXTRA_HINT}",
                                    name=module) from None


@dataclass
class Flight:
    """The signals an animation needs, as arrays on the result's time grid."""

    label: str
    time: np.ndarray
    x: np.ndarray
    y: np.ndarray
    phi: np.ndarray
    F1: np.ndarray
    F2: np.ndarray
    x_des: np.ndarray | None
    y_des: np.ndarray | None
    span: float
    weight: float  # m g of the plant: the thrust drawn one span long per rotor x 2

    def at(self, t: float):
        """(state (x, y, phi), (F1, F2), goal or None) interpolated at time ``t``."""
        tt = self.time

        def f(a):
            return float(np.interp(t, tt, a))

        goal = None
        if self.x_des is not None and self.y_des is not None:
            k = int(np.searchsorted(tt, t, side="right")) - 1  # setpoints are held, not interpolated
            k = min(max(k, 0), len(tt) - 1)
            goal = (float(self.x_des[k]), float(self.y_des[k]))
        return (f(self.x), f(self.y), f(self.phi)), (f(self.F1), f(self.F2)), goal

    def trail(self, t: float, max_points: int = 400):
        k = int(np.searchsorted(self.time, t, side="right"))
        idx = np.unique(np.linspace(0, max(k - 1, 0), min(max(k, 1), max_points)).astype(int))
        pts = [(float(self.x[i]), float(self.y[i])) for i in idx]
        if k:
            s, _, _ = self.at(t)
            pts.append((s[0], s[1]))
        return pts


def _column(result, name):
    try:
        return np.asarray(result[name], dtype=float)
    except (KeyError, IndexError, TypeError, ValueError):
        return None


def flight_from_result(result, label=None, span=None) -> Flight:
    """A :class:`Flight` from a :class:`cosim.result.Result` (F1, F2 from u1, u2 when absent)."""
    from controllers.actuator import inputs_to_thrusts

    meta = dict(getattr(result, "metadata", {}) or {})
    time = np.asarray(result.time, dtype=float)
    cols = {}
    for name in ("x", "y", "phi"):
        cols[name] = _column(result, name)
        if cols[name] is None:
            raise AnimationError(f"result {label or ''}: no column {name!r} to animate")
    if len(time) < 1:
        raise AnimationError(f"result {label or ''}: no samples")
    params = _plant_params(meta)
    if span is None:
        span = params.L
    F1, F2 = _column(result, "F1"), _column(result, "F2")
    if F1 is None or F2 is None:
        u1, u2 = _column(result, "u1"), _column(result, "u2")
        if u1 is None or u2 is None:
            F1 = F2 = np.zeros_like(time)
        else:  # the actuator's mapping, rotors cannot push down
            F1, F2 = (np.maximum(f, 0.0) for f in inputs_to_thrusts(np.asarray(u1, float), np.asarray(u2, float), span))
    label = label or str(meta.get("scenario_name") or meta.get("name") or "flight")
    return Flight(label=label, time=time, x=cols["x"], y=cols["y"], phi=cols["phi"], F1=F1, F2=F2,
                  x_des=_column(result, "x_des"), y_des=_column(result, "y_des"), span=float(span),
                  weight=params.hover_thrust)


def _plant_params(meta):
    """The run's PlantParams, from the scenario recorded in the result's metadata."""
    from fmu_plant.core.params import PlantParams

    scen = meta.get("scenario")
    params = ((scen or {}).get("plant") or {}).get("params") if isinstance(scen, dict) else None
    try:
        return PlantParams.from_mapping(params or {})
    except (ValueError, TypeError):
        return PlantParams()


def load_flight(result_dir, label=None) -> Flight:
    """Load the result in ``result_dir`` (written by ``quadcosim run``) as a :class:`Flight`."""
    from cosim.result import Result

    p = Path(result_dir)
    if not p.exists():
        raise AnimationError(f"{p}: no such result folder")
    try:
        result = Result.load(p)
    except (OSError, ValueError, KeyError) as e:
        raise AnimationError(f"{p}: cannot load the result: {e}") from e
    return flight_from_result(result, label=label or p.name)


def auto_view(flights, margin=None):
    """A square view (xmin, xmax, ymin, ymax) holding every flight and setpoint."""
    xs, ys = [], []
    for f in flights:
        ok = np.isfinite(f.x) & np.isfinite(f.y)
        xs += [f.x[ok].min(), f.x[ok].max()]
        ys += [f.y[ok].min(), f.y[ok].max()]
        for d, acc in ((f.x_des, xs), (f.y_des, ys)):
            if d is not None and np.isfinite(d).any():
                acc += [np.nanmin(d), np.nanmax(d)]
    span = max(f.span for f in flights)
    margin = 2.5 * span if margin is None else margin
    xmin, xmax, ymin, ymax = min(xs) - margin, max(xs) + margin, min(ys) - margin, max(ys) + margin
    half = 0.5 * max(xmax - xmin, ymax - ymin)
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    return (cx - half, cx + half, cy - half, cy + half)


def frame_times(flight: Flight, fps: float, duration: float | None = None, speed: float = 1.0,
                start: float | None = None):
    """Simulated times of the frames (see the module docstring)."""
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise AnimationError(f"--fps: must be > 0, got {fps!r}")
    if not (math.isfinite(speed) and speed > 0):
        raise AnimationError(f"--speed: must be > 0, got {speed!r}")
    t0 = float(flight.time[0]) if start is None else float(start)
    if duration is None:
        duration = float(flight.time[-1]) - t0
    if not (math.isfinite(duration) and duration > 0):
        raise AnimationError(f"--duration: must be > 0 s, got {duration!r}")
    n = duration * fps / speed
    if not n <= MAX_FRAMES:
        raise AnimationError(f"{duration:g} s of flight at --fps {fps:g} and --speed {speed:g} make {n:.3g} frames, "
                             f"more than {MAX_FRAMES}: lower --fps or --duration, or raise --speed")
    n = max(1, int(round(n)))
    return t0 + np.arange(n) * (speed / fps)


#: thrusts above this many times the weight are drawn at that length (derivative kicks)
ARROW_CLIP = 3.0


def _thrust_scale(flights):
    """Thrust drawn with an arrow of two spans: the weight m g (a hovering rotor: one span)."""
    return max(f.weight for f in flights)


def render_frame(flights, t, view, size=(480, 480), thrust_max=None, trail=True, stamp=True, scale=True):
    """One frame (uint8 H x W x 3) of all ``flights`` at time ``t`` (``scale``: grid and scale bar)."""
    from PIL import Image, ImageDraw

    from .drawing import BACKGROUND, draw_quadrotor, font

    thrust_max = thrust_max or _thrust_scale(flights)
    frame = None
    for i, f in enumerate(flights):
        state, thrusts, goal = f.at(t)
        thrusts = tuple(min(v, ARROW_CLIP * thrust_max) for v in thrusts)
        img = draw_quadrotor(state, f.span, thrusts, thrust_max, goal=goal, view=view, size=size,
                             trail=f.trail(t) if trail else None, arrow_length=2.0 * f.span,
                             grid=scale and i == 0, scale_bar=scale and i == 0)
        if frame is None:
            frame = img.copy()
            continue
        mask = np.any(img != np.asarray(BACKGROUND, dtype=np.uint8), axis=2)
        tint = np.asarray(OVERLAY_TINTS[(i - 1) % len(OVERLAY_TINTS)], dtype=float)
        frame[mask] = (0.45 * img[mask] + 0.55 * tint).astype(np.uint8)
    if stamp:
        im = Image.fromarray(frame)
        d = ImageDraw.Draw(im)
        px = max(11, size[1] // 28)
        fnt = font(px)
        d.text((8, 6), f"t = {t:6.2f} s", fill=TEXT, font=fnt)
        if len(flights) > 1:
            for i, f in enumerate(flights):
                color = (40, 40, 40) if i == 0 else OVERLAY_TINTS[(i - 1) % len(OVERLAY_TINTS)]
                d.text((8, 8 + round(1.3 * px) * (i + 1)), f"- {f.label}", fill=color, font=fnt)
        frame = np.asarray(im, dtype=np.uint8)
    return frame


def check_options(out, fps=20.0, duration=None, speed=1.0, size=(480, 480), view=None):
    """Raise :class:`AnimationError` naming the first bad option (the CLI's names)."""
    ext = Path(out).suffix.lower()
    if ext not in (".gif", ".mp4"):
        raise AnimationError(f"--out: expected a .gif or .mp4 file, got {str(out)!r}")
    for n in size:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not MIN_SIZE <= n <= MAX_SIZE:
            raise AnimationError(f"--size: must be a whole number of pixels from {MIN_SIZE} to {MAX_SIZE}, "
                                 f"got {n!r}")
    for name, v in (("--fps", fps), ("--speed", speed), ("--duration", duration)):
        if v is None and name == "--duration":
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise AnimationError(f"{name}: must be > 0{' s' if name == '--duration' else ''}, got {v!r}")
    top = MAX_FPS[ext]
    if not fps <= top:
        raise AnimationError(f"--fps: at most {top:g} for a {ext} file (" + ("GIF frame delays are whole "
                             "hundredths of a second" if ext == ".gif" else "players drop faster frames")
                             + f"), got {fps!r}")
    if view is not None:
        view = tuple(view)
        if len(view) != 4 or not all(math.isfinite(v) for v in view) or not (view[1] > view[0]
                                                                             and view[3] > view[2]):
            raise AnimationError(f"--view: expected xmin xmax ymin ymax with max > min, got {view!r}")


def animate(flights, out, fps=20.0, duration=None, speed=1.0, size=(480, 480), view=None, start=None,
            trail=True):
    """Write the animation of ``flights`` (first one sets the time span) to ``out``; return
    the number of frames. ``.gif`` always works; ``.mp4`` needs imageio-ffmpeg."""
    if not flights:
        raise AnimationError("nothing to animate")
    check_options(out, fps, duration, speed, size, view)
    require_imaging()
    import imageio.v3 as iio

    out = Path(out)
    ext = out.suffix.lower()
    if ext == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise AnimationError("--out: .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); "
                                 "use a .gif") from None
    times = frame_times(flights[0], fps, duration, speed, start)
    if len(times) * size[0] * size[1] * 3 > MAX_FRAME_BYTES:
        raise AnimationError(f"{len(times)} frames of {size[0]} x {size[1]} pixels need "
                             f"{len(times) * size[0] * size[1] * 3 / 1e9:.1f} GB, more than "
                             f"{MAX_FRAME_BYTES / 1e9:.1f} GB: lower --size, --fps or --duration")
    view = tuple(view) if view is not None else auto_view(flights)
    thrust_max = _thrust_scale(flights)
    frames = [render_frame(flights, t, view, size, thrust_max, trail) for t in times]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{os.getpid()}{ext}")
    try:
        if ext == ".gif":
            # GIF delays are whole centiseconds; the frame count is exact
            iio.imwrite(tmp, np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
        else:
            iio.imwrite(tmp, np.stack(frames), extension=".mp4", fps=fps)
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return len(frames)
