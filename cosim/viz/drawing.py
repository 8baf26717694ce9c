"""Draw the planar quadrotor to scale into an RGB image (numpy uint8, H x W x 3).

:func:`draw_quadrotor` is used by the RL environment's ``render()`` and by the flight
animations (:mod:`cosim.viz.animate`): it draws one frame in world coordinates (metres) with a
uniform scale (pixels per metre are the same on both axes), so the body span ``L``, the
rotors and the thrust arrows are to scale with the view. Optionally a grid (lines every
:func:`nice_step` metres, whole metres darker) and a labelled scale bar give the scale.
Needs numpy and Pillow only.
"""

from __future__ import annotations

import math

import numpy as np

BACKGROUND = (250, 250, 250)
BODY = (40, 40, 40)
ROTOR = (30, 90, 200)
THRUST = (220, 60, 30)
GOAL = (20, 160, 60)
TRAIL = (150, 150, 150)
BOX = (180, 180, 180)
GRID = (228, 228, 228)
GRID_METRE = (190, 190, 190)
SCALE = (60, 60, 60)

#: the vehicle's geometry, in spans L (body frame: x along the arm, y the body's up axis): each rotor sits on
#: a mast ROTOR_MAST high at the arm's end (+-L/2) and is 2 ROTOR_HALF_WIDTH wide; the body is drawn
#: BODY_LINE thick and the centre as a disc of radius CENTRE_RADIUS (used by the HTML viewer, cosim.viz.view)
ROTOR_MAST = 0.15
ROTOR_HALF_WIDTH = 0.35
BODY_LINE = 0.08
CENTRE_RADIUS = 0.06
#: a thrust arrow of length a (from the rotor's top along the body's up axis) has a head of
#: ARROW_HEAD * min(a, the arrow length of the full-scale thrust), ARROW_HEAD_HALF_WIDTH of that to each side
ARROW_HEAD = 0.25
ARROW_HEAD_HALF_WIDTH = 0.5


def vehicle_outline(span):
    """The vehicle's line segments in the body frame (metres; origin at the centre of mass, x along the arm).

    A list of ``(name, [(x0, y0), (x1, y1)])``: the body (arm), then for the right rotor (F1, at +L/2) and
    the left one (F2) its mast and its rotor bar, with the proportions :func:`draw_quadrotor` draws.
    """
    half, mast, rotor = 0.5 * span, ROTOR_MAST * span, ROTOR_HALF_WIDTH * span
    parts = [("body", [(-half, 0.0), (half, 0.0)])]
    for side, hx in (("right", half), ("left", -half)):
        parts.append((f"mast_{side}", [(hx, 0.0), (hx, mast)]))
        parts.append((f"rotor_{side}", [(hx - rotor, mast), (hx + rotor, mast)]))
    return parts


def nice_step(width_m, divisions=4):
    """The largest of 1, 2, 5 x 10^k metres not longer than ``width_m / divisions``."""
    if not (width_m > 0 and math.isfinite(width_m)):
        raise ValueError(f"view width must be > 0 m, got {width_m!r}")
    target = width_m / divisions
    k = math.floor(math.log10(target))
    for m in (5, 2, 1):
        if m * 10 ** k <= target * (1 + 1e-9):
            return m * 10 ** k
    return 10 ** k  # pragma: no cover - m = 1 always fits


def font(size):
    """Pillow's default font at ``size`` px (a scalable one with Pillow >= 10.1, else the bitmap one)."""
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def format_metres(v):
    return f"{v:g} m" if v >= 1 else f"{v * 100:g} cm"


def follow_view(x, y, half_width=0.4):
    """A square view (xmin, xmax, ymin, ymax) of ``2 * half_width`` metres centred on (x, y)."""
    return (x - half_width, x + half_width, y - half_width, y + half_width)


def draw_quadrotor(state, span, thrusts=(0.0, 0.0), thrust_max=1.0, goal=None, view=(-3, 3, -3, 3),
                   size=(400, 400), trail=None, flight_box=None, arrow_length=None, grid=False,
                   scale_bar=False):
    """Return one frame as a uint8 array of shape (height, width, 3).

    Args:
        state: (x, y, phi, ...) in m, m, rad (phi counter-clockwise, F1 at +L/2 in the body frame)
        span: distance L between the rotors (m)
        thrusts: (F1, F2) in N, drawn as arrows along the body's up axis
        thrust_max: thrust drawn with ``arrow_length`` (default: one span)
        goal: (x, y) of the goal, drawn as a cross
        view: (xmin, xmax, ymin, ymax) in m; the scale is the smaller of the two axes' scales
        size: (width, height) in pixels
        trail: optional sequence of (x, y) points drawn as a line
        flight_box: optional half-width of the flight box drawn as a rectangle
        grid: draw grid lines every :func:`nice_step` metres of the view (whole metres darker)
        scale_bar: draw a bar of :func:`nice_step` metres, labelled, in the bottom left corner
    """
    from PIL import Image, ImageDraw

    width, height = size
    xmin, xmax, ymin, ymax = view
    scale = min(width / (xmax - xmin), height / (ymax - ymin))
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)

    def px(wx, wy):
        return (width / 2 + (wx - cx) * scale, height / 2 - (wy - cy) * scale)

    img = Image.new("RGB", (width, height), BACKGROUND)
    d = ImageDraw.Draw(img)
    step = nice_step(min(width / scale, height / scale)) if (grid or scale_bar) else None
    if grid:
        _draw_grid(d, px, step, (cx, cy), scale, size)
    if flight_box is not None:
        d.rectangle([px(-flight_box, flight_box), px(flight_box, -flight_box)], outline=BOX, width=2)
    if trail is not None and len(trail) > 1:
        d.line([px(p[0], p[1]) for p in trail], fill=TRAIL, width=1)
    if goal is not None:
        gx, gy = px(goal[0], goal[1])
        r = max(4.0, 0.03 * scale)
        d.line([(gx - r, gy - r), (gx + r, gy + r)], fill=GOAL, width=2)
        d.line([(gx - r, gy + r), (gx + r, gy - r)], fill=GOAL, width=2)
    _draw_vehicle(d, px, state, span, thrusts, thrust_max, span if arrow_length is None else arrow_length, scale)
    if scale_bar:
        draw_scale_bar(d, step, scale, height)
    return np.asarray(img, dtype=np.uint8)


def _draw_grid(d, px, step, centre, scale, size):
    """Grid lines every ``step`` metres over the view (whole metres in GRID_METRE)."""
    (cx, cy), (width, height) = centre, size
    wx0, wx1 = cx - width / (2 * scale), cx + width / (2 * scale)
    wy0, wy1 = cy - height / (2 * scale), cy + height / (2 * scale)
    for vertical, lo, hi in ((True, wx0, wx1), (False, wy0, wy1)):
        for i in range(math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9) + 1):
            v = i * step
            color = GRID_METRE if abs(v - round(v)) < 1e-9 else GRID
            if vertical:
                c = round(px(v, cy)[0])
                d.line([(c, 0), (c, height)], fill=color, width=1)
            else:
                r = round(px(cx, v)[1])
                d.line([(0, r), (width, r)], fill=color, width=1)


def _draw_vehicle(d, px, state, span, thrusts, thrust_max, length, scale):
    """The body, both rotors with their thrust arrows (``length`` for ``thrust_max``), and the centre."""
    x, y, phi = float(state[0]), float(state[1]), float(state[2])
    c, s = math.cos(phi), math.sin(phi)
    half = 0.5 * span
    bx, by = c, s          # body x axis in the world
    ux, uy = -s, c         # body up axis
    lw = max(2, int(round(BODY_LINE * span * scale)))
    right = (x + half * bx, y + half * by)
    left = (x - half * bx, y - half * by)
    d.line([px(*left), px(*right)], fill=BODY, width=lw)
    rotor_h = ROTOR_MAST * span
    rotor_w = ROTOR_HALF_WIDTH * span
    for (hx, hy), f in ((right, thrusts[0]), (left, thrusts[1])):
        top = (hx + rotor_h * ux, hy + rotor_h * uy)
        d.line([px(hx, hy), px(*top)], fill=BODY, width=max(1, lw // 2))
        d.line([px(top[0] - rotor_w * bx, top[1] - rotor_w * by), px(top[0] + rotor_w * bx, top[1] + rotor_w * by)],
               fill=ROTOR, width=lw)
        a = length * max(0.0, float(f)) / thrust_max
        if a > 0:
            _draw_arrow(d, px, top, a, length, (bx, by), (ux, uy), max(1, lw // 2))
    cxp, cyp = px(x, y)
    r = max(2.0, CENTRE_RADIUS * span * scale)
    d.ellipse([cxp - r, cyp - r, cxp + r, cyp + r], fill=BODY)


def _draw_arrow(d, px, top, a, length, body_x, body_up, width):
    """A thrust arrow of ``a`` metres from ``top`` along the body's up axis, its head at most ``length / 4``."""
    (bx, by), (ux, uy) = body_x, body_up
    tip = (top[0] + a * ux, top[1] + a * uy)
    d.line([px(*top), px(*tip)], fill=THRUST, width=width)
    head = ARROW_HEAD * min(a, length)
    for sgn in (1, -1):
        hx2 = tip[0] - head * ux + sgn * ARROW_HEAD_HALF_WIDTH * head * bx
        hy2 = tip[1] - head * uy + sgn * ARROW_HEAD_HALF_WIDTH * head * by
        d.line([px(*tip), px(hx2, hy2)], fill=THRUST, width=width)


def scale_bar_box(step, scale, height):
    """Pixel box (left, top, right, bottom) of the scale bar's bar (without ticks and label)."""
    margin = max(8, height // 40)
    thick = max(3, height // 120)
    left, bottom = margin, height - margin
    return left, bottom - thick + 1, left + round(step * scale) - 1, bottom


def draw_scale_bar(d, step, scale, height):
    """A bar ``step`` metres long with end ticks and its length written above it."""
    left, top, right, bottom = scale_bar_box(step, scale, height)
    tick = 2 * (bottom - top + 1)
    d.rectangle([left, top, right, bottom], fill=SCALE)
    for c in (left, right):
        d.line([(c, bottom - tick), (c, bottom)], fill=SCALE, width=2)
    f = font(max(11, height // 30))
    label = format_metres(step)
    _, t0, _, t1 = d.textbbox((0, 0), label, font=f)
    d.text((left, bottom - tick - 3 - t1), label, fill=SCALE, font=f)
