"""The learning curve of a training run as a figure: success rate against wall time (and steps).

``quadcosim train`` writes ``<out>/logs/learning_curve.json`` (one entry per evaluation: wall time since
training started, steps, success rate, mean reward; the starting policy first) and the same list under
``result.learning_curve`` of ``<out>/config.json``; either file can be given. Usage::

    python -m rl.learning_curve results/ppo/track/config.json results/ppo/track/learning_curve.png
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def plot_learning_curve(curve_json, out_png, title: str = "") -> Path:
    """Write the figure of ``curve_json`` to ``out_png`` (PNG, no timestamps in its metadata)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curve = json.loads(Path(curve_json).read_text())
    if isinstance(curve, dict):  # a run's config.json: its result.learning_curve
        curve = curve["result"]["learning_curve"]
    wall = [c["wall_s"] / 60.0 for c in curve]
    rate = [100.0 * c["success_rate"] for c in curve]
    steps = [c["timesteps"] for c in curve]
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    ax.plot(wall, rate, "o-", color="tab:orange")
    for w, r, s in zip(wall, rate, steps):
        ax.annotate(f"{s / 1e3:.0f}k", (w, r), textcoords="offset points", xytext=(0, 6), ha="center", fontsize=7)
    ax.set_xlabel("wall time of training (min)")
    ax.set_ylabel("evaluation success (%)")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax.set_title(title or "success rate against wall time (labels: environment steps)", fontsize=9)
    fig.tight_layout()
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp.png")
    fig.savefig(tmp, metadata={"Software": None})
    plt.close(fig)
    tmp.replace(out)
    return out


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) not in (2, 3):
        print(__doc__, file=sys.stderr)
        return 2
    plot_learning_curve(*args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
