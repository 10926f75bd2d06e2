"""Genes to gains and back: the corner-frequency encoding and the paper's linear one."""

import numpy as np
import pytest
from hapticsim.tuning.encoding import C_DECADES, K_DECADES, Encoding
from hapticsim.tuning.result import as_bounds

BOXES = {
    "from zero": [(0.0, 72.5), (0.0, 2.2)],
    "table3": [(300.0, 2000.0), (3.0, 8.0)],
    "narrow": [(10.0, 50.0), (0.5, 1.5)],
}


@pytest.mark.parametrize("box", BOXES.values(), ids=BOXES.keys())
@pytest.mark.parametrize("kind", ["corner", "linear"])
def test_every_gene_decodes_inside_the_box(box, kind):
    enc = Encoding(as_bounds(box), kind)
    g = enc.decode(np.random.default_rng(0).random((5000, 2)))
    (klo, khi), (clo, chi) = box
    assert np.all((g[:, 0] >= max(klo, enc.k_floor) - 1e-12) & (g[:, 0] <= khi * (1 + 1e-12)))
    assert np.all((g[:, 1] >= max(clo, enc.c_floor) * (1 - 1e-12)) & (g[:, 1] <= chi * (1 + 1e-12)))


@pytest.mark.parametrize("box", BOXES.values(), ids=BOXES.keys())
@pytest.mark.parametrize("kind", ["corner", "linear"])
def test_encode_inverts_decode_inside_the_box(box, kind):
    enc = Encoding(as_bounds(box), kind)
    (klo, khi), (clo, chi) = box
    rng = np.random.default_rng(1)
    gains = np.column_stack([rng.uniform(max(klo, enc.k_floor), khi, 200),
                             rng.uniform(max(clo, enc.c_floor), chi, 200)])
    u = enc.encode(gains)
    assert np.all((u >= -1e-12) & (u <= 1 + 1e-12))
    np.testing.assert_allclose(enc.decode(u), gains, rtol=1e-10)


def test_corner_genes_are_log_damping_and_log_corner_frequency():
    enc = Encoding(as_bounds([(0.0, 100.0), (0.0, 2.0)]))
    assert enc.k_floor == pytest.approx(100.0 * 10 ** -K_DECADES)
    assert enc.c_floor == pytest.approx(2.0 * 10 ** -C_DECADES)
    # Genes on one line of constant k/c: the same second gene whatever c.
    c = np.array([0.01, 0.1, 1.0])
    u = enc.encode(np.column_stack([2.2 * c, c]))
    assert np.ptp(u[:, 1]) < 1e-12 and np.all(np.diff(u[:, 0]) > 0)
    # Equal steps of the first gene are equal factors of c.
    g = enc.decode([[0.25, 0.5], [0.5, 0.5], [0.75, 0.5]])
    assert g[1, 1] / g[0, 1] == pytest.approx(g[2, 1] / g[1, 1])


def test_genes_beyond_a_stiffness_bound_decode_onto_it():
    enc = Encoding(as_bounds([(10.0, 50.0), (0.5, 1.5)]))
    c = 1.0
    lo, hi = enc.encode([[10.0, c]])[0], enc.encode([[50.0, c]])[0]
    over = enc.decode([[hi[0], min(1.0, hi[1] + 0.05)]])[0]
    under = enc.decode([[lo[0], max(0.0, lo[1] - 0.05)]])[0]
    assert over[0] == pytest.approx(50.0) and under[0] == pytest.approx(10.0)
    assert over[1] == pytest.approx(c) and under[1] == pytest.approx(c)


def test_linear_encoding_is_the_box_scaled():
    enc = Encoding(as_bounds([(300.0, 2000.0), (3.0, 8.0)]), "linear")
    np.testing.assert_allclose(enc.decode([[0.0, 0.0], [1.0, 1.0], [0.5, 0.2]]),
                               [[300.0, 3.0], [2000.0, 8.0], [1150.0, 4.0]])


def test_unknown_encoding_is_refused():
    with pytest.raises(ValueError, match="encoding must be one of"):
        Encoding(as_bounds([(0.0, 1.0), (0.0, 1.0)]), "polar")
