"""The hardware report's figures: the held stiffness against the velocity cut-off under
quantisation, and the root test's Z-width against cut-off, amplifier bandwidth and transmission
stiffness (hapticsim.reports.hardware)."""

from __future__ import annotations

import numpy as np

from hapticsim.output.plotting import figure_png, subplots

__all__ = ["plot_cutoff_study", "plot_zwidth_hardware"]


def _none_as_nan(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def plot_cutoff_study(curves: list, *, rigid: float, title: str = "") -> bytes:
    """PNG bytes: the largest held stiffness against the cut-off, a panel per encoder step.

    Parameters
    ----------
    curves : list of dict
        :meth:`hapticsim.studies.velocity_cutoff.CutoffCurve.to_dict` rows.
    rigid : float
        The rigid, unfiltered, unquantised loop's Z-width (root test), N/m: a line.
    """
    qs = sorted({c["quantization"] for c in curves})
    fig, axes = subplots(1, len(qs), figsize=(5.2 * len(qs), 4.4), sharey=True,
                             squeeze=False)
    for ax, q in zip(axes[0], qs):
        plain = None
        for i, cv in enumerate(c for c in curves if c["quantization"] == q):
            color = f"C{i}"
            fc = [p["cutoff"] for p in cv["points"]]
            ax.plot(fc, [p["stiffness"] for p in cv["points"]], "-o", color=color, ms=4,
                    label=f"{cv['velocity_filter']}: held on rollouts")
            ax.plot(fc, [p["linear_stiffness"] for p in cv["points"]], ":", color=color,
                    lw=1.2, label=f"{cv['velocity_filter']}: root test, q = 0")
            if cv["best_cutoff"] is not None:
                ax.plot([cv["best_cutoff"]], [cv["best_stiffness"]], "*", color=color, ms=13)
            plain = cv["unfiltered"]
        if plain is not None:
            ax.axhline(plain["stiffness"], color="0.3", ls="--", lw=1.2,
                       label="unfiltered: held on rollouts")
            window = cv.get("adaptive")
            if window:
                ax.axhline(window["stiffness"], color="C2", ls=(0, (5, 2, 1, 2)), lw=1.2,
                           label="adaptive window: held on rollouts")
        ax.axhline(rigid, color="k", lw=1.0, ls="-.", label="unfiltered: root test, q = 0")
        ax.set_xscale("log")
        ax.set_xlabel("velocity cut-off f_v (Hz)")
        ax.set_title(f"encoder step q = {q * 1e3:g} mm", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("largest held stiffness k (N/m)")
    axes[0][-1].legend(fontsize=7, loc="upper left")
    if title:
        fig.suptitle(title, fontsize=9)
    return figure_png(fig)


def plot_zwidth_hardware(zwidth: dict, *, title: str = "") -> bytes:
    """PNG bytes: the root test's largest stable stiffness against the velocity cut-off, the
    amplifier bandwidth and the transmission stiffness, three panels, each against the rigid
    ideal device's Z-width.

    Parameters
    ----------
    zwidth : dict
        hapticsim.reports.hardware's ``zwidth`` section: ``rigid`` (N/m), ``cutoff`` {filter:
        {"cutoff": [...], "stiffness": [...]}}, ``amplifier`` {"bandwidth", "stiffness"},
        ``transmission`` {"stiffness_t", "stiffness", "rigid_with_motor", "nyquist_k_t"}.
    """
    fig, axes = subplots(1, 3, figsize=(15, 4.4))
    rigid = zwidth["rigid"]
    ax = axes[0]
    for name, cv in zwidth["cutoff"].items():
        ax.plot(cv["cutoff"], _none_as_nan(cv["stiffness"]), "-o", ms=3, label=name)
    ax.set_xlabel("velocity cut-off f_v (Hz)")
    ax = axes[1]
    amp = zwidth["amplifier"]
    ax.plot(amp["bandwidth"], _none_as_nan(amp["stiffness"]), "-o", ms=3, color="C2",
            label="first-order amplifier")
    ax.set_xlabel("amplifier bandwidth f_a (Hz)")
    ax = axes[2]
    tr = zwidth["transmission"]
    ax.plot(tr["stiffness_t"], _none_as_nan(tr["stiffness"]), "-o", ms=3, color="C3",
            label=f"flexible transmission, m_m = {tr['motor_mass'] * 1e3:g} g")
    ax.axhline(tr["rigid_with_motor"], color="0.4", ls="--", lw=1.0,
               label="rigid, handle + motor mass")
    ax.axvline(tr["nyquist_k_t"], color="0.6", ls=":", lw=1.0,
               label="transmission mode at 1/(2T)")
    ax.set_xlabel("transmission stiffness k_t (N/m)")
    for ax in axes:
        ax.axhline(rigid, color="k", lw=1.0, ls="-.", label="rigid ideal device")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("largest stable stiffness, root test (N/m)")
    if title:
        fig.suptitle(title, fontsize=9)
    return figure_png(fig)
