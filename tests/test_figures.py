"""Readable figures, checked on the drawn figure (matplotlib's boxes in pixels): the map's
labels spread apart and off every marker, its legend outside the axes, stable and unstable shaded
apart, its passivity curve drawn inside the axes (and left out where the test does not apply);
coinciding curves that all show and say so, legends with no empty entry, overshoot bars on an
axis with no 0 tick, the rendered-impedance bands listed, the sweep's key compact and its device
named, the workspace's bars from 0; the video's colour key."""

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
    # Pairs that coincide at the figure's scale share a label, their names joined by commas.
    named = {n for text in boxes for n in text.replace(",\n", ", ").split(", ")}
    assert {lbl for lbl, _, _ in CLUMP} <= named
    frame = ax.get_window_extent(renderer)
    for (a, ba), (b, bb) in itertools.combinations(boxes.items(), 2):
        assert not ba.overlaps(bb), (a, b)
    for text, box in boxes.items():
        if text != "passive region":
            assert frame.x0 <= box.x0 and box.x1 <= frame.x1, text


def test_labels_without_a_leader_line_clump_when_forced_beside():
    # The check above can fail: the same clump labelled beside each marker overlaps.
    fig, ax = plotting.subplots(figsize=(8, 6))
    ax.set_xlim(0, 6000)
    ax.set_ylim(0, 46)
    texts = [ax.annotate(lbl, (k, c), xytext=(5, 4), textcoords="offset points", fontsize=8)
             for lbl, k, c in CLUMP]
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    assert any(a.get_window_extent(r).overlaps(b.get_window_extent(r))
               for a, b in itertools.combinations(texts, 2))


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


def _label_boxes(fig, ax):
    renderer = fig.canvas.get_renderer()
    return {t.get_text(): matplotlib.text.Text.get_window_extent(t, renderer) for t in ax.texts}


def _rollout_map(points):
    k, c = np.meshgrid(np.linspace(500, 5500, 9), np.linspace(3, 43, 9))
    regime = np.where(k < 3500, "settles", "diverges")
    rho = 0.9 + 0.3 * np.meshgrid(np.linspace(0, 1, 20), np.linspace(0, 1, 20))[0]
    kk, cc = np.meshgrid(np.linspace(0, 6000, 20), np.linspace(0, 46, 20))
    c_line = np.linspace(0.0, 46.0, 50)
    return plotting.plot_stability_map(
        [("a", c_line, 4700 * np.sin(np.pi * c_line / 46))], field=(kk, cc, rho),
        empirical=(k, c, regime), points=points, xlim=(0, 6000), ylim=(0, 46))


def test_map_labels_keep_off_every_marker_and_the_legend_off_the_axes(drawn):
    pts = CLUMP + [("paper ga twin", 3000, 23), ("beside a rollout", 1750, 18)]
    _rollout_map(pts)
    fig = drawn[0]
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    legend = ax.get_legend().get_window_extent(renderer)
    assert not legend.overlaps(ax.get_window_extent(renderer))
    markers = np.concatenate([ax.transData.transform(coll.get_offsets())
                              for coll in ax.collections if len(coll.get_offsets())
                              and coll.get_offsets().shape[0] < 100])
    assert len(markers) >= 81
    for text, box in _label_boxes(fig, ax).items():
        inside = ((markers[:, 0] > box.x0 - 2) & (markers[:, 0] < box.x1 + 2)
                  & (markers[:, 1] > box.y0 - 2) & (markers[:, 1] < box.y1 + 2))
        assert not inside.any(), text


def test_map_shades_stable_and_unstable_apart(drawn):
    _rollout_map([])
    mesh = drawn[0].axes[0].collections[0]
    below, above = mesh.cmap(mesh.norm([0.97, 1.03]))
    assert mesh.norm(1.0) == pytest.approx(0.5)
    assert below[2] > below[0] and above[0] > above[2]      # blue below 1, red above


def test_a_passive_region_at_c_0_only_is_said_so(drawn):
    c = np.linspace(0.0, 46.0, 100)
    kp = np.where(c == 0.0, 3.14, np.nan)
    plotting.plot_stability_map([("a", c, 4700 * np.sin(np.pi * c / 46))],
                                analytic={"passive": (c, kp)}, xlim=(0, 6000), ylim=(0, 46))
    labels = [ln.get_label() for ln in drawn[0].axes[0].get_lines()]
    passive = [lbl for lbl in labels if lbl.startswith("passivity")]
    assert passive == ["passivity (exact, with delay): k < 3.14 N/m at c = 0 only"]


def test_map_leaves_out_passivity_where_it_does_not_apply(run_cli, drawn):
    rc, out, err = run_cli("map", "--empirical", "0", "--amplifier-bandwidth", "200",
                           "--mass", "0.04", "--device-damping", "0.03", "--delay", "0.0015",
                           "--period", "0.0005", "--png", "m.png")
    assert rc in (0, None), err
    labels = [t.get_text() for t in drawn[0].axes[0].get_legend().get_texts()]
    assert labels and not any("passiv" in lbl for lbl in labels)
    assert "passivity  not applicable" in out


def _trajectory(k, c, engine="discrete"):
    from hapticsim import Params, simulate

    return simulate(Params(uncertainty=0.0, delay=0.002), [[k, c]], engine=engine,
                    duration=0.1)


def test_coinciding_responses_all_show_and_say_so(drawn):
    a, b, far = _trajectory(300.0, 2.0), _trajectory(300.0, 2.0), _trajectory(80.0, 2.0)
    plotting.plot_responses({"one": a, "two": b, "three": far},
                            legend={"one": "one: k = 300 N/m", "two": "two: k = 300 N/m"})
    fig = drawn[0]
    lines = [ln for ln in fig.axes[0].get_lines() if ln.get_xdata().size > 1]
    styles = [(ln.get_linestyle(), ln.get_linewidth(), ln.get_marker()) for ln in lines]
    assert len(set(styles)) == len(styles) == 3
    assert lines[1].get_linewidth() < lines[0].get_linewidth()   # drawn over, it leaves it seen
    labels = [t.get_text() for t in fig.axes[2].get_legend().get_texts()]
    assert labels[:3] == ["one: k = 300 N/m", "two: k = 300 N/m (coincides with one)", "three"]
    assert all(labels)
    legend = fig.axes[2].get_legend().get_window_extent(fig.canvas.get_renderer())
    for ax in fig.axes:
        assert not legend.overlaps(ax.get_window_extent(fig.canvas.get_renderer()))


def test_coincidence_is_a_figure_tolerance_that_can_fail():
    a, b = _trajectory(300.0, 2.0), _trajectory(300.0 * 1.01, 2.0)
    assert plotting.coincident(a, a) and not plotting.coincident(a, b)


def test_the_tf_curve_s_jump_at_t_0_is_explained():
    from hapticsim.cli.simulate import _engine_legend

    words = _engine_legend(["mujoco", "discrete", "tf"],
                           {"delay_model": "taylor", "pade_order": 3, "zoh_delay": False})
    assert words["mujoco"] == "MuJoCo" and "jump at t = 0" in words["tf"]
    lag = _engine_legend(["tf"], {"delay_model": "lag", "pade_order": 3, "zoh_delay": False})
    assert "jump" not in lag["tf"]      # 1 / (1 + td s) passes no step at once
    # The jump it explains is there: the Taylor model's F_f starts below 0, the lag's at 0.
    from hapticsim import Params, simulate

    p = Params(uncertainty=1.0, delay=0.01)
    taylor = simulate(p, [[30.0, 0.8]], engine="tf", duration=0.01)
    lagged = simulate(p, [[30.0, 0.8]], engine="tf", duration=0.01,
                      options={"delay_model": "lag"})
    assert taylor.force[0, 0] < -1.0 and abs(lagged.force[0, 0]) < 1e-9


def test_convergence_has_no_empty_legend_entry(drawn):
    plotting.plot_convergence({"ga": [{"nfev": 10, "best": 2.0}, {"nfev": 20, "best": 1.0}],
                               "stiffest": [{"nfev": 0, "best": 0.5}], "zn": [],
                               "odd": [{"nfev": 5, "best": -1.0}]})
    ax = drawn[0].axes[0]
    handles, labels = ax.get_legend_handles_labels()
    assert labels == ["ga", "stiffest (one value, no search)"]
    for h in handles:
        assert np.isfinite(np.asarray(h.get_ydata(), float)).sum() >= 1
    assert "odd" in ax.get_title() and "zn" not in ax.get_title()


@pytest.mark.parametrize("overshoot, log", [([5.0, 0.0, 1e5], True), ([5.0, 0.0, 20.0], False)])
def test_overshoot_bars_have_no_zero_on_a_log_axis(drawn, overshoot, log):
    plotting.plot_bars(["a", "b", "c"], [0.1, None, 0.2], overshoot, horizon=0.3)
    ax = drawn[0].axes[1]
    assert (ax.get_yscale() == "log") is log
    if log:
        assert ax.get_ylim()[0] > 0
        assert all(t > 0 for t in ax.get_yticks())
    values = [t.get_text() for t in ax.texts]
    assert values == [f"{v:.3g}" for v in overshoot]
    zero = ax.patches[1]
    assert zero.get_hatch() == "//"


def test_negative_damping_bands_are_listed_with_their_gaps():
    f = np.linspace(1.0, 100.0, 100)
    values = np.where((f > 20) & (f < 40) | (f > 60) & (f < 70), -1.0, 1.0)
    bands = plotting.negative_bands(f, values)
    assert bands == [(21.0, 39.0), (61.0, 69.0)]
    assert plotting._bands_words(bands) == "21-39 Hz, 61-69 Hz"
    assert plotting.negative_bands(f, np.ones_like(f)) == []


def test_sweep_key_is_compact_and_names_a_fixed_amplifier(drawn):
    from hapticsim import Params
    from hapticsim.cli import sweep

    rows = [{"period": T, "uncertainty": dl, "delay": d, "max_stable_stiffness": 100.0 / T,
             "condition5_stiffness": 120.0 / T}
            for T in (0.0005, 0.001, 0.002) for dl in (-1.0, 0.0, 1.0) for d in (0.0, 0.002)]
    fixed = sweep._fixed_effects(Params(uncertainty=0.0, delay=0.002,
                                        amplifier_bandwidth=500.0), {})
    sweep._plot(rows, fixed)
    ax = drawn[0].axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == 9 + 2 and all(labels)
    assert "amplifier bandwidth 500 Hz" in ax.get_title()
    renderer = drawn[0].canvas.get_renderer()
    assert not ax.get_legend().get_window_extent(renderer).overlaps(
        ax.get_window_extent(renderer))
    assert sweep._fixed_effects(Params(uncertainty=0.0, delay=0.002,
                                       amplifier_bandwidth=500.0),
                                {"amplifier_bandwidth": [100.0]}) == ""


def test_workspace_bars_start_at_0_with_the_points_named(drawn):
    plotting.plot_workspace(["1", "2", "3"], [7000.0, 8000.0, 6100.0],
                            [1900.0, 2200.0, 1700.0], [0.048, 0.054, 0.042], robust=1880.0)
    a1, a2 = drawn[0].axes
    assert a1.get_yscale() == "linear" and a1.get_ylim()[0] == 0.0
    assert a1.get_xlabel() == a2.get_xlabel() == "workspace point"


def test_video_key_names_the_handle_and_the_wall():
    from hapticsim import Params
    from hapticsim.output.render import SPRING_RGBA, colour_key
    from hapticsim.plants.mjcf import load_model

    key = colour_key(load_model(Params(uncertainty=0.0, delay=0.001)))
    assert [name for _, name in key] == ["handle", "wall"]
    handle = dict((n, rgb) for rgb, n in key)["handle"]
    assert handle[2] > handle[0]                              # blue
    flexible = colour_key(load_model(Params(uncertainty=0.0, delay=0.001, motor_mass=0.003,
                                            transmission_stiffness=2e4)))
    assert [n for _, n in flexible] == ["handle", "motor side", "spring", "wall"]
    assert dict((n, rgb) for rgb, n in flexible)["spring"] == tuple(
        int(round(255 * v)) for v in SPRING_RGBA[:3])
