"""Readable figures: the map's labels spread apart, its passivity curve drawn inside the axes,
a condition range that rounds to 0 % said in words, the sweep figure titled."""

import itertools

import matplotlib.text
import numpy as np
import pytest

from matplotlib.backends.backend_agg import FigureCanvasAgg

import hapticsim.output.plotting as plotting

CLUMP = [("paper zn", 1000, 12), ("paper ga", 810, 4.26), ("paper mpso", 1245, 10.04),
         ("tuned m-PSO ITAE", 1020, 11.5), ("tuned GA ITAE", 1060, 12.3),
         ("tuned global ITAE", 990, 11.9), ("tuned stiffest", 1100, 11)]


@pytest.fixture
def drawn(monkeypatch):
    """The figure a plot function built, drawn as its PNG is (the renderer's boxes in pixels)."""
    figs = []
    real = plotting.figure_png

    def keep(fig, **kw):
        png = real(fig, **kw)      # closes the figure: give it a canvas again
        FigureCanvasAgg(fig).draw()
        figs.append(fig)
        return png

    monkeypatch.setattr(plotting, "figure_png", keep)
    return figs


def _map(points):
    c = np.union1d(np.linspace(0.0, 46.0, 300), np.linspace(0.0, 0.075, 30, endpoint=False))
    kp = np.where(c < 0.075, 30.0 * (1 - c / 0.075), np.nan)
    return plotting.plot_stability_map([("a", c, 4700 * np.sin(np.pi * c / 46))],
                                       analytic={"passive": (c, kp)}, points=points,
                                       xlim=(0, 6000), ylim=(0, 46))


def test_clumped_labels_do_not_overlap(drawn):
    _map(CLUMP)
    ax = drawn[0].axes[0]
    renderer = drawn[0].canvas.get_renderer()
    boxes = {t.get_text(): matplotlib.text.Text.get_window_extent(t, renderer)
             for t in ax.texts}
    assert {lbl for lbl, _, _ in CLUMP} <= set(boxes)
    frame = ax.get_window_extent(renderer)
    for (a, ba), (b, bb) in itertools.combinations(boxes.items(), 2):
        assert not ba.overlaps(bb), (a, b)
    for lbl, _, _ in CLUMP:
        box = boxes[lbl]
        assert frame.x0 <= box.x0 and box.x1 <= frame.x1, lbl


def test_labels_without_a_leader_line_clump_when_forced_beside():
    # The check above can fail: the same clump labelled beside each marker overlaps.
    fig, ax = plotting.plt.subplots(figsize=(8, 6))
    ax.set_xlim(0, 6000)
    ax.set_ylim(0, 46)
    texts = [ax.annotate(lbl, (k, c), xytext=(5, 4), textcoords="offset points", fontsize=8)
             for lbl, k, c in CLUMP]
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    assert any(a.get_window_extent(r).overlaps(b.get_window_extent(r))
               for a, b in itertools.combinations(texts, 2))
    plotting.plt.close(fig)


def test_passivity_curve_lies_inside_the_axes_and_is_labelled(drawn):
    _map(CLUMP[:2])
    ax = drawn[0].axes[0]
    (line,) = [ln for ln in ax.get_lines() if ln.get_label().startswith("passivity")]
    k, c = (np.asarray(a, float) for a in line.get_data())
    ok = np.isfinite(k) & np.isfinite(c)
    assert ok.sum() >= 2
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert ((k[ok] >= x0) & (k[ok] <= x1) & (c[ok] >= y0) & (c[ok] <= y1)).all()
    assert f"k < {np.nanmax(k):.3g} N/m" in line.get_label()
    assert any(t.get_text() == "passive region" for t in ax.texts)


def test_map_says_where_a_zero_range_holds(run_cli, tmp_path):
    rc, out, err = run_cli("map", "--empirical", "0", "--mass", "0.05", "--device-damping",
                           "0.05", "--delay", "0.002", "--png", "m.png")
    assert rc in (0, None), err
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("passivity"))
    assert "-0.0 % to -0.0 %" not in line and "within 0.05 % of the exact boundary" in line
    assert (tmp_path / "m.png").read_bytes()[:4] == b"\x89PNG"


def test_sweep_figure_has_a_title(drawn, monkeypatch):
    from hapticsim.cli import sweep

    rows = [{"period": 0.001, "uncertainty": 1.0, "delay": d, "max_stable_stiffness": 100.0,
             "condition5_stiffness": 120.0} for d in (0.0, 0.002)]
    sweep._plot(rows)
    assert drawn[0].axes[0].get_title()
