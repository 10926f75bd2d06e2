"""The general linear loop (device effects, local damping) against an independent loop written
here: the device's ODEs discretised with scipy.linalg.expm, the law stepped sample by sample, its
closed-loop matrix read off by stepping unit vectors, and the Z-width by a brute-force eigenvalue
scan."""

import numpy as np
import pytest
from scipy import linalg, signal

from hapticsim import Params, simulate
from hapticsim.analysis.stability import (characteristic_polynomial, closed_loop_matrix,
                                          spectral_radius, stable, stable_over_uncertainty)
from hapticsim.analysis.stability_map import boundary_stiffness, trace_boundary
from hapticsim.plants.loop_model import loop_model

CASES = {
    "first-order": dict(velocity_filter="first-order", velocity_cutoff=60.0),
    "butterworth2": dict(velocity_filter="butterworth2", velocity_cutoff=80.0, delay=0.002),
    "amplifier": dict(amplifier_bandwidth=80.0, delay=0.0),
    "amplifier-delay": dict(amplifier_bandwidth=200.0, delay=0.003),
    "transmission": dict(motor_mass=0.004, transmission_stiffness=3e3, transmission_damping=0.02,
                         motor_damping=0.005, delay=0.003),
    "local-damping": dict(passivity_control="local-damping"),
    "everything": dict(motor_mass=0.004, transmission_stiffness=8e3, transmission_damping=0.5,
                       amplifier_bandwidth=300.0, velocity_filter="first-order",
                       velocity_cutoff=150.0, passivity_control="local-damping",
                       local_damping=0.5, delay=0.002, wall_position=0.001,
                       initial_position=-0.002, hand_mass=0.02, hand_damping=0.1),
}


class Loop:
    """The loop of docs/loop.md ("The loop", "Device effects") written from its definitions."""

    def __init__(self, p: Params, k: float, c: float):
        self.p, self.k, self.c = p, k, c
        m, b = p.effective_mass + p.hand_mass, p.effective_damping + p.hand_damping
        if p.motor_mass is None:
            a = [[0, 1], [0, -b / m]]
            bf, bh = [0, -1 / m], [0, 1 / m]
            self.sensed, self.handle = 0, 0
        else:
            mm, bm = p.motor_mass, p.motor_damping
            kt, bt = p.transmission_stiffness, p.transmission_damping
            # motor: mm xm'' = -F - bm vm + kt (xh - xm) + bt (vh - vm); handle: the rest
            a = [[0, 1, 0, 0], [-kt / mm, -(bm + bt) / mm, kt / mm, bt / mm],
                 [0, 0, 0, 1], [kt / m, bt / m, -kt / m, -(b + bt) / m]]
            bf, bh = [0, -1 / mm, 0, 0], [0, 0, 0, 1 / m]
            self.sensed, self.handle = 0, 2
        a, bf, bh = np.array(a, float), np.array(bf, float), np.array(bh, float)
        if p.amplifier_bandwidth is not None:
            w = 2 * np.pi * p.amplifier_bandwidth
            n = a.shape[0]
            a = np.block([[a, bf[:, None]], [np.zeros((1, n)), -w * np.ones((1, 1))]])
            bf, bh = np.r_[np.zeros(n), w], np.r_[bh, 0.0]
        n = a.shape[0]
        big = np.zeros((n + 2, n + 2))
        big[:n, :n], big[:n, n], big[:n, n + 1] = a, bf, bh
        e = linalg.expm(big * p.period)                 # the exact ZOH of both inputs
        self.ad, self.bdf, self.bdh = e[:n, :n], e[:n, n], e[:n, n + 1]
        self.n = n

    def start(self):
        p = self.p
        s = np.zeros(self.n)
        s[self.sensed] = s[self.handle] = p.initial_position
        if p.velocity_filter == "first-order":
            ab = np.exp(-2 * np.pi * p.velocity_cutoff * p.period)
            filt = ([1 - ab], [1.0, -ab])
        elif p.velocity_filter == "butterworth2":
            filt = signal.butter(2, p.velocity_cutoff, fs=1 / p.period)
        else:
            filt = ([1.0], [1.0])
        d = p.delay_samples
        # state: device, y_{k-1}, filter input and output histories, the commands u_{k-1..k-d},
        # the low-pass
        return {"s": s, "y": p.initial_position, "vin": [0.0, 0.0], "vout": [0.0, 0.0],
                "u": [0.0] * d, "lp": 0.0, "filt": filt}

    def step(self, st, drive):
        """One period: returns (next state, handle x_k, held force F_k)."""
        p, T = self.p, self.p.period
        y = st["s"][self.sensed]
        v = (y - st["y"]) / T
        b, a = (np.r_[np.asarray(x, float), 0, 0][:3] for x in st["filt"])
        vf = (b[0] * v + b[1] * st["vin"][0] + b[2] * st["vin"][1]
              - a[1] * st["vout"][0] - a[2] * st["vout"][1]) / a[0]
        u = self.k * (y - p.wall_position) + self.c * vf
        line = [u] + st["u"]
        held = line[-1]
        lp = st["lp"]
        if p.passivity_control == "local-damping":
            keep = np.exp(-2 * np.pi * p.local_cutoff * T)
            lp = keep * lp + (1 - keep) * held
            force = lp + p.local_damper * vf
        else:
            force, lp = held, 0.0                        # no low-pass: a spare zero state
        s = self.ad @ st["s"] + self.bdf * force + self.bdh * drive
        nxt = {"s": s, "y": y, "vin": [v, st["vin"][0]], "vout": [vf, st["vout"][0]],
               "u": line[:-1], "lp": lp, "filt": st["filt"]}
        return nxt, st["s"][self.handle], force

    def run(self, n):
        st, xs, fs = self.start(), [], []
        for _ in range(n):
            st, x, f = self.step(st, self.p.force)
            xs.append(x)
            fs.append(f)
        return np.array(xs), np.array(fs)

    def matrix(self):
        """The closed-loop matrix, read off by stepping each unit state with no input."""
        st = self.start()
        keys = [("s", i) for i in range(self.n)] + [("y", None), ("vin", 0), ("vin", 1),
                                                     ("vout", 0), ("vout", 1)]
        keys += [("u", j) for j in range(len(st["u"]))] + [("lp", None)]
        p = self.p

        def flat(s):
            return np.array([s[key] if i is None else s[key][i] for key, i in keys])

        cols = []
        for j in range(len(keys)):
            z = np.zeros(len(keys))
            z[j] = 1.0
            s = {"s": z[:self.n].copy(), "y": z[self.n], "vin": list(z[self.n + 1:self.n + 3]),
                 "vout": list(z[self.n + 3:self.n + 5]), "u": list(z[self.n + 5:-1]),
                 "lp": z[-1], "filt": st["filt"]}
            saved = p.wall_position
            object.__setattr__(p, "wall_position", 0.0)      # the linear part, no offset
            try:
                cols.append(flat(self.step(s, 0.0)[0]))
            finally:
                object.__setattr__(p, "wall_position", saved)
        return np.array(cols).T


def _stable_gains(p):
    b = trace_boundary(p)
    return 0.6 * b.max_stable_stiffness, b.damping_at_max


@pytest.mark.parametrize("name", list(CASES))
def test_the_exact_engine_is_the_loop_written_from_its_definitions(name):
    p = Params(uncertainty=0.5, **CASES[name])
    k, c = _stable_gains(p)
    x, f = Loop(p, k, c).run(600)
    tr = simulate(p, [(k, c)], engine="discrete", duration=0.6)
    scale = max(np.abs(x).max(), 1e-9)
    assert np.abs(tr.x[0] - x).max() <= 1e-10 * scale
    assert np.abs(tr.force[0] - f).max() <= 1e-10 * max(np.abs(f).max(), 1.0)
    if p.motor_mass is not None:
        assert tr.motor_position is not None and tr.motor_position.shape == tr.x.shape


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("k, c", [(50.0, 0.5), (700.0, 3.0), (5.0, 0.02)])
def test_the_closed_loop_has_the_eigenvalues_of_the_independent_loop(name, k, c):
    p = Params(uncertainty=1.0, **CASES[name])
    rho = float(spectral_radius(p, k, c))
    ev = np.linalg.eigvals(Loop(p, k, c).matrix())
    # the independent state carries spare zero states (unused filter taps): same nonzero spectrum
    assert rho == pytest.approx(np.max(np.abs(ev)), rel=1e-9)
    roots = np.roots(characteristic_polynomial(p, k, c))
    assert np.max(np.abs(roots)) == pytest.approx(rho, rel=1e-7)
    assert bool(stable(p, k, c)) == (rho < 1 - 1e-9)


def _rigid_closed_forms(p, k, c):
    """The rigid loop's A_cl and det(z I - A_cl) written from (Ad, Bd) and eq. (2): state
    (x_k, v_k, x_{k-1}, u_{k-1} .. u_{k-d}), u_k = (k + c/T) x_k - (c/T) x_{k-1}."""
    ad, bd = signal.cont2discrete((np.array([[0.0, 1.0], [0.0, -p.plant_damping / p.plant_mass]]),
                                   np.array([[0.0], [1.0 / p.plant_mass]]), np.eye(2),
                                   np.zeros((2, 1))), p.period, method="zoh")[:2]
    bd = bd[:, 0]
    d, T = p.delay_samples, p.period
    n = 3 + d
    gain = np.array([k + c / T, 0.0, -c / T] + [0.0] * d)
    force = gain if d == 0 else np.eye(n)[n - 1]
    a = np.zeros((n, n))
    a[:2, :2] = ad
    a[:2] -= bd[:, None] * force[None, :]
    a[2, 0] = 1.0
    if d:
        a[3] = gain
        for j in range(4, n):
            a[j, j - 1] = 1.0
    # z^(d+1) det(zI - Ad) + (P z + Q) N_x(z), N_x = adj(zI - Ad)[0] Bd
    nx = np.array([bd[0], ad[0, 1] * bd[1] - ad[1, 1] * bd[0]])
    poly = np.polymul(np.r_[1.0, np.zeros(d + 1)], np.poly(ad))
    poly = np.polyadd(poly, np.polymul([k + c / T, -c / T], nx))
    return a, poly


@pytest.mark.parametrize("delay", [0.0, 0.004, 0.01])
def test_the_rigid_loop_is_the_models_smallest_instance(delay):
    # the model on the plain law is the rigid loop's closed forms, written here
    p = Params(delay=delay, uncertainty=1.0)
    model = loop_model(p)
    assert model.size == 3 + p.delay_samples and not model.general
    for k, c in ((30.0, 0.8), (700.0, 4.0)):
        a, poly = _rigid_closed_forms(p, k, c)
        np.testing.assert_allclose(model.matrix(k, c), a, rtol=0, atol=1e-12 * np.abs(a).max())
        np.testing.assert_allclose(closed_loop_matrix(p, k, c), a, rtol=0,
                                   atol=1e-12 * np.abs(a).max())
        np.testing.assert_allclose(characteristic_polynomial(p, k, c), poly, rtol=0,
                                   atol=1e-12 * np.abs(poly).max())


@pytest.mark.parametrize("name, damping", [("first-order", 0.3), ("amplifier", 2.0),
                                           ("transmission", 0.05), ("local-damping", 5.0),
                                           ("butterworth2", 0.5)])
def test_the_zwidth_is_a_brute_force_eigenvalue_scan(name, damping):
    # the largest stable k at fixed c, scanned here on the independent loop's matrix
    p = Params(uncertainty=1.0, **CASES[name])
    top = float(boundary_stiffness(p, [damping])[0])
    ks = np.linspace(top * 0.2, top * 1.2, 401)
    step = ks[1] - ks[0]
    # the law is affine in k: two matrices of the independent loop give every k of the scan
    a0, a1 = Loop(p, 0.0, damping).matrix(), Loop(p, 1.0, damping).matrix()
    rho = np.max(np.abs(np.linalg.eigvals(a0 + ks[:, None, None] * (a1 - a0))), axis=-1)
    assert np.isfinite(top) and top > 0
    scanned = ks[rho < 1 - 1e-9].max()
    assert abs(scanned - top) <= step


def test_the_robust_test_holds_at_every_delta():
    p = Params(uncertainty=1.0, **CASES["first-order"])
    k, c = np.array([20.0, 40.0, 5.0]), np.array([0.6, 0.6, 0.1])
    each = np.all([stable(p.with_(uncertainty=float(d)), k, c)
                   for d in np.linspace(-1, 1, 41)], axis=0)
    np.testing.assert_array_equal(stable_over_uncertainty(p, k, c), each)
