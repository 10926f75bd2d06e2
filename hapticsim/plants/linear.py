"""The device between two samples: the exact zero-order-hold discretisation of eq. (1).

Between samples the force is constant, so the plant m x'' + b x' + k_h x = F (the device's m_D
and b_D of eq. (4), plus a hand's mass, damping and spring when one is modelled) advances
exactly by (Ad, Bd), computed once per parameter set by ``scipy.signal.cont2discrete``. The
discrete engine integrates with it and the root test of :mod:`hapticsim.analysis.stability` builds
its characteristic polynomial and closed-loop matrix from it, so both work on one plant.

With an amplifier lag or a flexible transmission (docs/loop.md, "Device effects") the device has
more states: :func:`linear_device` gives its continuous model and the same exact ZOH
discretisation, with the coupling force and the user's drive as separate inputs, and
:func:`continuous_polynomials` its continuous transfer functions as polynomials (the tf
engine's device).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
from numpy.polynomial import polynomial as P
from scipy import signal

from hapticsim.loop.params import Params

__all__ = ["phi", "held_segment", "held_step", "plant_matrices", "zoh_plant", "LinearDevice",
           "continuous_device", "linear_device", "continuous_polynomials"]

#: Below this u = t/tau, phi(u) = u - 1 + e^{-u} is summed from its series (the closed form
#: loses digits to cancellation there).
_SERIES_BELOW = 1e-2


def phi(u) -> np.ndarray:
    """phi(u) = u - 1 + e^{-u} for u >= 0, accurate to round-off also for small u."""
    u = np.atleast_1d(np.asarray(u, dtype=float))
    out = u + np.expm1(-u)
    small = u < _SERIES_BELOW
    if small.any():
        s = u[small]
        out[small] = s * s * (0.5 - s * (1 / 6 - s * (1 / 24 - s * (1 / 120 - s / 720))))
    return out


def held_segment(mass: float, damping: float, x0, v0, net, t):
    """Position and velocity after time ``t`` under the constant force ``net`` (N): the rigid
    device without a spring in closed form, m x'' + b x' = net, from (x0, v0). Arrays broadcast
    (to at least 1-D); ``t`` >= 0, s.

    With tau = m / b, u = t / tau and v_inf = net / b:
    v(t) = v_inf + (v_0 - v_inf) e^{-u}, x(t) = x_0 + v_inf tau phi(u) + v_0 tau (1 - e^{-u});
    with b = 0 the constant acceleration net / m.
    """
    x0, v0, net, t = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, dtype=float))
                                           for a in (x0, v0, net, t)))
    if damping > 0.0:
        tau = mass / damping
        u = t / tau
        decay = -np.expm1(-u)                         # 1 - e^{-u}
        v_inf = net / damping
        x = x0 + v_inf * tau * phi(u) + v0 * tau * decay
        v = v_inf + (v0 - v_inf) * (1.0 - decay)
        return x, v
    a = net / mass
    return x0 + v0 * t + 0.5 * a * t * t, v0 + a * t


def held_step(mass: float, damping: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of m x'' + b x' = F over one period from :func:`held_segment` (no spring: the
    first column of Ad is (1, 0)), without a matrix exponential: for the fits and the event
    integrator, which need it for many (m, b) or once per run; :func:`zoh_plant` is the same
    step by ``scipy.signal.cont2discrete``, with the hand's spring."""
    (ad01, ad11), (bd0, bd1) = (np.concatenate(held_segment(mass, damping, 0.0, 1.0, 0.0,
                                                            period)),
                                np.concatenate(held_segment(mass, damping, 0.0, 0.0, 1.0,
                                                            period)))
    return np.array([[1.0, ad01], [0.0, ad11]]), np.array([bd0, bd1])


@functools.lru_cache(maxsize=64)
def zoh_plant(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of ``params``, cached and shared: read them, never write them (see
    :func:`plant_matrices` for copies)."""
    m, b, kh = params.plant_mass, params.plant_damping, params.hand_stiffness
    a = np.array([[0.0, 1.0], [-kh / m, -b / m]])
    bvec = np.array([[0.0], [1.0 / m]])
    ad, bd, *_ = signal.cont2discrete((a, bvec, np.eye(2), np.zeros((2, 1))), params.period,
                                      method="zoh")
    ad, bd = ad, bd[:, 0]
    ad.flags.writeable = bd.flags.writeable = False
    return ad, bd


def plant_matrices(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd): the exact ZOH discretisation of m x'' + b x' + k_h x = F, state (x, v), period T.

    m and b are the device's m_D and b_D plus the hand's, k_h the hand's spring (0 without one).
    """
    ad, bd = zoh_plant(params)
    return ad.copy(), bd.copy()


class LinearDevice(NamedTuple):
    """The device with its amplifier and transmission as a continuous linear system, and its
    exact ZOH discretisation (docs/loop.md, "Device effects").

    The state is (x, v) for a rigid device, (x_m, v_m, x_h, v_h) with a flexible transmission
    (motor side first), with the amplifier's output force F appended when it has a lag. Inputs:
    the held coupling force F_f (positive pushes out of the wall) and the user's drive
    F_h + k_h x_w (into the wall), both constant over each period.

    Attributes
    ----------
    a : ndarray, shape (n, n)
        Continuous state matrix.
    b_force, b_drive : ndarray, shape (n,)
        Continuous input vectors of F_f and of the drive.
    ad : ndarray, shape (n, n)
        exp(a T).
    bd_force, bd_drive : ndarray, shape (n,)
        The ZOH input vectors over one period.
    sensed, sensed_velocity : int
        The state indices the encoder reads (the motor side's position and velocity).
    handle, handle_velocity : int
        The handle's position and velocity (the same as the sensed ones on a rigid device).
    """

    a: np.ndarray
    b_force: np.ndarray
    b_drive: np.ndarray
    ad: np.ndarray
    bd_force: np.ndarray
    bd_drive: np.ndarray
    sensed: int
    sensed_velocity: int
    handle: int
    handle_velocity: int

    @property
    def size(self) -> int:
        return self.a.shape[0]


def continuous_device(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b_force, b_drive) of the device in continuous time (see :class:`LinearDevice`).

    Rigid: m x'' + b x' + k_h x = drive - F. With a transmission the motor side (m_m, b_m)
    carries the force and the handle (m = m_D + hand, b = b_D + hand, spring k_h) the drive:
    m_m x_m'' + b_m x_m' = -F + k_t (x_h - x_m) + b_t (v_h - v_m),
    m x_h'' + b x_h' + k_h x_h = drive - k_t (x_h - x_m) - b_t (v_h - v_m).
    With an amplifier F is a state, F' = (F_f - F) / tau, tau = 1 / (2 pi f_a); else F = F_f.
    """
    m, b, kh = params.plant_mass, params.plant_damping, params.hand_stiffness
    if params.has_transmission:
        mm, bm = params.motor_mass, params.motor_damping
        kt, bt = params.transmission_stiffness, params.transmission_damping
        a = np.array([[0.0, 1.0, 0.0, 0.0],
                      [-kt / mm, -(bm + bt) / mm, kt / mm, bt / mm],
                      [0.0, 0.0, 0.0, 1.0],
                      [kt / m, bt / m, -(kt + kh) / m, -(b + bt) / m]])
        force = np.array([0.0, -1.0 / mm, 0.0, 0.0])
        drive = np.array([0.0, 0.0, 0.0, 1.0 / m])
    else:
        a = np.array([[0.0, 1.0], [-kh / m, -b / m]])
        force = np.array([0.0, -1.0 / m])
        drive = np.array([0.0, 1.0 / m])
    if params.has_amplifier:
        rate = 2.0 * np.pi * params.amplifier_bandwidth          # 1 / tau
        n = a.shape[0]
        big = np.zeros((n + 1, n + 1))
        big[:n, :n] = a
        big[:n, n] = force                                       # the body feels -F
        big[n, n] = -rate
        a = big
        force = np.zeros(n + 1)
        force[n] = rate
        drive = np.append(drive, 0.0)
    return a, force, drive


@functools.lru_cache(maxsize=64)
def linear_device(params: Params) -> LinearDevice:
    """The :class:`LinearDevice` of ``params``, cached and shared (read it, never write it).

    The ZOH discretisation is ``scipy.signal.cont2discrete`` of (A, [b_force, b_drive]): exact
    for inputs held over each period; on the rigid device without an amplifier it is
    :func:`zoh_plant` (the force and the drive enter as one net force).
    """
    a, force, drive = continuous_device(params)
    flex = params.has_transmission
    if flex or params.has_amplifier:
        ad, bd, *_ = signal.cont2discrete((a, np.stack([force, drive], axis=1),
                                           np.eye(a.shape[0]), np.zeros((a.shape[0], 2))),
                                          params.period, method="zoh")
        bd_force, bd_drive = bd[:, 0], bd[:, 1]
    else:
        ad, bd_drive = zoh_plant(params)
        bd_force = -bd_drive
    for arr in (a, force, drive, ad, bd_force, bd_drive):
        arr.flags.writeable = False
    return LinearDevice(a=a, b_force=force, b_drive=drive, ad=ad, bd_force=bd_force,
                       bd_drive=bd_drive, sensed=0, sensed_velocity=1,
                       handle=2 if flex else 0, handle_velocity=3 if flex else 1)


#: A coefficient within this fraction of the sum of its terms' magnitudes is their cancellation
#: (a free device's det(-A) = 0, say): left an exact zero rather than round-off.
_CANCELLED = 1e-12


def _determinant(entries: list) -> np.ndarray:
    """The determinant of a square matrix of polynomials (``entries[i][j]``, lowest power first),
    by Laplace expansion over the minors of the last rows (one per set of columns), each
    coefficient within ``_CANCELLED`` of its terms' magnitudes left an exact zero."""
    n = len(entries)
    minors = {0: (np.ones(1), np.ones(1))}         # column set (bit mask) -> (minor, magnitude)
    for row in range(n - 1, -1, -1):
        wider = {}
        for used, (minor, size) in minors.items():
            for col in range(n):
                entry = entries[row][col]
                if used >> col & 1 or not entry.any():
                    continue
                sign = -1.0 if bin(used & ((1 << col) - 1)).count("1") % 2 else 1.0
                term, mag = P.polymul(sign * entry, minor), P.polymul(np.abs(entry), size)
                key = used | 1 << col
                if key in wider:
                    term, mag = P.polyadd(wider[key][0], term), P.polyadd(wider[key][1], mag)
                wider[key] = (term, mag)
        minors = wider
    if not minors:                                  # a zero column or row
        return np.zeros(1)
    det, size = minors[(1 << n) - 1]
    det = det.copy()
    det[np.abs(det) <= _CANCELLED * size] = 0.0
    return det


def continuous_polynomials(device: LinearDevice) -> tuple[np.ndarray, np.ndarray]:
    """The device's continuous transfer functions as polynomials, lowest power first.

    Delta(s) = det(s I - A), and N_ij(s) = row i of adj(s I - A) times input j, which by Cramer's
    rule is det(s I - A with column i replaced by the input vector): both by Laplace expansion,
    so a structural zero (the free device's Delta(0)) stays exact.

    Returns
    -------
    delta : ndarray, shape (n + 1,)
        Delta(s), monic.
    nums : ndarray, shape (n, 2, n)
        N_ij for input j = 0 (the coupling force F_f) and 1 (the drive): state i per unit input
        j is N_ij / Delta.
    """
    a = np.asarray(device.a)
    n = a.shape[0]
    entries = [[np.array([-a[i, j], float(i == j)]) for j in range(n)] for i in range(n)]
    delta = np.zeros(n + 1)
    det = _determinant(entries)
    delta[:det.size] = det
    nums = np.zeros((n, 2, n))
    for j, vec in enumerate((device.b_force, device.b_drive)):
        for i in range(n):
            cols = [row[:i] + [np.array([vec[r]])] + row[i + 1:] for r, row in enumerate(entries)]
            det = _determinant(cols)[:n]
            nums[i, j, :det.size] = det
    return delta, nums
