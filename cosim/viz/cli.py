"""``quadcosim animate`` and ``quadcosim view``."""

from __future__ import annotations

from fmikit.arguments import real, whole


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


def _view(args) -> int:
    from . import view as viewer

    out, content = viewer.view(args.paths, args.out)
    runs = content.get("runs") or [content]
    notes = [p for r in runs for p in r.get("problems", [])]
    print(f"wrote {out} ({content['kind']} page, {out.stat().st_size / 1e6:.1f} MB)"
          + (f"; {len(notes)} problem(s) shown on the page" if notes else ""))
    if args.open:
        import webbrowser

        webbrowser.open(out.resolve().as_uri())
    return 0


def register(sub):
    v = sub.add_parser("view", help="an interactive HTML page of a run, runs overlaid, a sweep, the report or "
                                    "the controller benchmark (one self-contained file, no network)",
                       description="Write one self-contained HTML page (plotly.js inside, no network when opened) "
                                   "of a run folder, several run folders (overlaid), a sweep folder, the report "
                                   "folder or the controller benchmark folder (docs/viewer.md).")
    v.add_argument("paths", nargs="+", metavar="PATH", help="result folder(s)")
    v.add_argument("--out", metavar="FILE.html",
                   help="the page (default runs/view/<folder name>.html); an existing file is replaced only if "
                        "quadcosim view wrote it")
    v.add_argument("--open", action="store_true", help="open the page in the default web browser")
    v.set_defaults(func=_view)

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
    p.add_argument("--fps", type=real(0.0, above=True), default=20.0, help="frames per second (default 20)")
    p.add_argument("--duration", type=real(0.0, above=True), default=None,
                   help="seconds of flight to show (default: the whole first result)")
    p.add_argument("--start", type=real(), default=None, help="first simulated time shown (default: the start)")
    p.add_argument("--speed", type=real(0.0, above=True), default=1.0, help="playback speed, x real time (default 1)")
    p.add_argument("--size", type=whole(1), default=480, help="frame width and height in pixels, 32 to 4096 (default 480)")
    p.add_argument("--view", type=real(), nargs=4, metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
                   help="fixed view in metres (default: holds the whole flight)")
    p.add_argument("--no-trail", action="store_true", help="do not draw the trail")
    p.set_defaults(func=_animate)
