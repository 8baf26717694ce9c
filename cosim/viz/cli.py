"""``quadcosim animate``."""

from __future__ import annotations


def _animate(args) -> int:
    from .animate import animate, check_options, load_flight

    check_options(args.out, fps=args.fps, duration=args.duration, speed=args.speed, size=(args.size, args.size),
                  view=args.view)
    labels = args.label or []
    flights = [load_flight(d, label=labels[i] if i < len(labels) else None)
               for i, d in enumerate([args.result, *(args.overlay or [])])]
    n = animate(flights, args.out, fps=args.fps, duration=args.duration, speed=args.speed,
                size=(args.size, args.size), view=args.view, start=args.start, trail=not args.no_trail)
    print(f"wrote {args.out} ({n} frames at {args.fps:g} fps)")
    return 0


def register(sub):
    p = sub.add_parser("animate", help="animate a recorded flight (GIF, or MP4 with imageio-ffmpeg); "
                                       'needs the studies extra: pip install "quadcosim[studies]"',
                       description="Animate recorded flights to scale (grid and scale bar in metres, thrust "
                                   "arrows, trail, setpoint), several overlaid. Needs imageio and Pillow, the "
                                   'studies extra: pip install "quadcosim[studies]" (MP4 also imageio-ffmpeg).')
    p.add_argument("result", help="result folder written by `quadcosim run`")
    p.add_argument("--overlay", action="append", metavar="RESULT_DIR",
                   help="another result drawn over the first (repeatable), e.g. the PPO flight")
    p.add_argument("--label", action="append", help="legend label of each result, in order (repeatable)")
    p.add_argument("--out", default="runs/flight.gif", help="output .gif or .mp4 (default runs/flight.gif)")
    p.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20)")
    p.add_argument("--duration", type=float, default=None,
                   help="seconds of flight to show (default: the whole first result)")
    p.add_argument("--start", type=float, default=None, help="first simulated time shown (default: the start)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, x real time (default 1)")
    p.add_argument("--size", type=int, default=480, help="frame width and height in pixels, 32 to 4096 (default 480)")
    p.add_argument("--view", type=float, nargs=4, metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
                   help="fixed view in metres (default: holds the whole flight)")
    p.add_argument("--no-trail", action="store_true", help="do not draw the trail")
    p.set_defaults(func=_animate)
