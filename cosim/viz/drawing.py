"""Draw the planar quadrotor to scale into an RGB image (numpy uint8, H x W x 3).

:func:`draw_quadrotor` is used by the environment's ``render()`` and is meant to be
reused for flight animations: it draws one frame in world coordinates (metres) with a
uniform scale (pixels per metre are the same on both axes), so the body span ``L``, the
rotors and the thrust arrows are to scale with the view.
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


def follow_view(x, y, half_width=0.4):
    """A square view (xmin, xmax, ymin, ymax) of ``2 * half_width`` metres centred on (x, y)."""
    return (x - half_width, x + half_width, y - half_width, y + half_width)


def draw_quadrotor(state, span, thrusts=(0.0, 0.0), thrust_max=1.0, goal=None, view=(-3, 3, -3, 3),
                   size=(400, 400), trail=None, flight_box=None, arrow_length=None):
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
    if flight_box is not None:
        d.rectangle([px(-flight_box, flight_box), px(flight_box, -flight_box)], outline=BOX, width=2)
    if trail is not None and len(trail) > 1:
        d.line([px(p[0], p[1]) for p in trail], fill=TRAIL, width=1)
    if goal is not None:
        gx, gy = px(goal[0], goal[1])
        r = max(4.0, 0.03 * scale)
        d.line([(gx - r, gy - r), (gx + r, gy + r)], fill=GOAL, width=2)
        d.line([(gx - r, gy + r), (gx + r, gy - r)], fill=GOAL, width=2)

    x, y, phi = float(state[0]), float(state[1]), float(state[2])
    c, s = math.cos(phi), math.sin(phi)
    half = 0.5 * span
    bx, by = c, s          # body x axis in the world
    ux, uy = -s, c         # body up axis
    lw = max(2, int(round(0.08 * span * scale)))
    right = (x + half * bx, y + half * by)
    left = (x - half * bx, y - half * by)
    d.line([px(*left), px(*right)], fill=BODY, width=lw)
    rotor_h = 0.15 * span
    rotor_w = 0.35 * span
    length = span if arrow_length is None else arrow_length
    for (hx, hy), f in ((right, thrusts[0]), (left, thrusts[1])):
        top = (hx + rotor_h * ux, hy + rotor_h * uy)
        d.line([px(hx, hy), px(*top)], fill=BODY, width=max(1, lw // 2))
        d.line([px(top[0] - rotor_w * bx, top[1] - rotor_w * by), px(top[0] + rotor_w * bx, top[1] + rotor_w * by)],
               fill=ROTOR, width=lw)
        a = length * max(0.0, float(f)) / thrust_max
        if a > 0:
            tip = (top[0] + a * ux, top[1] + a * uy)
            d.line([px(*top), px(*tip)], fill=THRUST, width=max(1, lw // 2))
            head = 0.25 * min(a, length)
            for sgn in (1, -1):
                hx2 = tip[0] - head * ux + sgn * 0.5 * head * bx
                hy2 = tip[1] - head * uy + sgn * 0.5 * head * by
                d.line([px(*tip), px(hx2, hy2)], fill=THRUST, width=max(1, lw // 2))
    cxp, cyp = px(x, y)
    r = max(2.0, 0.06 * span * scale)
    d.ellipse([cxp - r, cyp - r, cxp + r, cyp + r], fill=BODY)
    return np.asarray(img, dtype=np.uint8)
