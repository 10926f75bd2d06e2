"""Response figures in the layout of the paper's figures 4-6: e(t), x(t) and F_f(t)."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")  # files only: no display is needed or used
import matplotlib.pyplot as plt  # noqa: E402

from .trajectory import Trajectory  # noqa: E402

__all__ = ["plot_responses"]


def plot_responses(runs: dict[str, Trajectory], *, title: str = "") -> bytes:
    """PNG bytes of e(t), x(t) and F_f(t), one curve per labelled run (run 0 of each trajectory).

    Held signals of the sampled engines are drawn as steps over each period.
    """
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    for label, traj in runs.items():
        t_ms = traj.t * 1e3
        style = {"where": "post"} if traj.held else {}
        draw = "step" if traj.held else "plot"
        getattr(axes[0], draw)(t_ms, traj.error[0], label=label, **style)
        axes[1].plot(t_ms, traj.x[0] * 1e3, label=label)
        getattr(axes[2], draw)(t_ms, traj.force[0], label=label, **style)
        at = traj.diverged_at(0)
        if at is not None:
            for ax in axes:
                ax.axvline(at * 1e3, color="0.5", lw=0.8, ls=":")
    fh = next(iter(runs.values())).params.force
    axes[2].axhline(fh, color="0.4", lw=0.8, ls="--", label="F_h")
    axes[0].set_ylabel("error e (N)")
    axes[1].set_ylabel("position x (mm)")
    axes[2].set_ylabel("feedback force F_f (N)")
    axes[2].set_xlabel("time (ms)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()
