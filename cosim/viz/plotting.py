"""The standard plot of a run: positions with setpoints, the angle, and the inputs."""

from __future__ import annotations

from pathlib import Path


def plot_result(result, path, title=None) -> Path:
    """Write a PNG with three panels (x, y and setpoints; phi; u1, u2) to ``path``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    t = result.time
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    try:
        ax = axes[0]
        for s, c in (("x", "C0"), ("y", "C1")):
            ax.plot(t, result[s], color=c, label=s)
            if f"{s}_des" in result:
                ax.plot(t, result[f"{s}_des"], color=c, ls="--", lw=1, label=f"{s}_des")
        ax.set_ylabel("position (m)")
        ax.legend(loc="best", fontsize="small")
        axes[1].plot(t, result["phi"], color="C2", label="phi")
        axes[1].set_ylabel("phi (rad)")
        ax = axes[2]
        ax.plot(t, result["u1"], color="C3", label="u1 (N)")
        ax.set_ylabel("u1 (N)")
        ax2 = ax.twinx()
        ax2.plot(t, result["u2"], color="C4", lw=1, label="u2 (N m)")
        ax2.set_ylabel("u2 (N m)")
        ax.set_xlabel("time (s)")
        lines = ax.get_lines() + ax2.get_lines()
        ax.legend(lines, [ln.get_label() for ln in lines], loc="best", fontsize="small")
        for a in axes:
            a.grid(True, alpha=0.3)
        name = title or result.metadata.get("scenario_name", "")
        if not result.complete:
            name += " (INCOMPLETE: " + str(result.error)[:80] + ")"
        fig.suptitle(name)
        fig.subplots_adjust(left=0.1, right=0.88, top=0.94, bottom=0.07, hspace=0.12)  # tight_layout costs 0.2 s
        fig.savefig(path, dpi=100, format="png")
    finally:
        plt.close(fig)
    return Path(path)
