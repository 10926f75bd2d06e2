"""The paper's continuous transfer-function model (Figure 3, section 2).

The loop is closed in continuous time: the plant P(s) = 1 / (m_D s + b_D) of eq. (1) with the
uncertainty of eq. (4) maps the force error to velocity, the interface controller C(s) = c + k/s
(eq. 2, with docs/loop.md's reading of K and B) maps velocity to the coupling force, and the delay
e^{-tau s} is replaced by a rational approximation H(s) = Hn(s) / Hd(s):

- ``taylor``: the paper's first-order Taylor expansion, H = 1 - tau s;
- ``lag``: the same expansion taken in the denominator, H = 1 / (1 + tau s);
- ``pade``: a Pade approximation of chosen order (``control.pade``);
- ``none``: H = 1.

tau is td, plus T/2 when ``zoh_delay`` is set (the zero-order hold's average delay). With
D(s) = s (m_D s + b_D) Hd + (c s + k) Hn the closed-loop responses to the step F_h are

    x = F_h Hd / D,   v = F_h s Hd / D,   u = F_h (c s + k) Hd / D,
    e = F_h s (m_D s + b_D) Hd / D,

(each read as the response to a unit step) and F_f = F_h - e. They are computed with
``scipy.signal.lsim`` on a grid of T / oversample, which is exact for a constant input.
"""

from __future__ import annotations

import control
import numpy as np
from numpy.polynomial import polynomial as P
from scipy import signal

from hapticsim.loop.coupling import as_gain_arrays
from hapticsim.loop.params import ParameterError, Params
from hapticsim.loop.trajectory import Bounds, Trajectory, sample_count

__all__ = ["DELAY_MODELS", "delay_polynomials", "closed_loop", "simulate"]

DELAY_MODELS = ("taylor", "lag", "pade", "none")


def delay_polynomials(tau: float, model: str = "taylor", *, pade_order: int = 3
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the rational delay approximation, highest power first.

    Raises
    ------
    ValueError
        If ``model`` is unknown or ``pade_order`` is not a whole number >= 1.
    """
    if model not in DELAY_MODELS:
        raise ParameterError(f"delay model must be one of {', '.join(DELAY_MODELS)}; got {model!r}")
    if model == "none" or tau == 0.0:
        return np.array([1.0]), np.array([1.0])
    if model == "taylor":
        return np.array([-tau, 1.0]), np.array([1.0])
    if model == "lag":
        return np.array([1.0]), np.array([tau, 1.0])
    if int(pade_order) != pade_order or pade_order < 1:
        raise ParameterError(f"pade_order must be a whole number >= 1, got {pade_order!r}")
    num, den = control.pade(tau, int(pade_order))
    # Scale to a unit constant term: control.pade returns a monic denominator whose constant
    # term grows like tau^-n, which would swamp the plant's coefficients.
    scale = den[-1]
    return np.asarray(num, float) / scale, np.asarray(den, float) / scale


def closed_loop(params: Params, stiffness: float, damping: float, *, delay_model: str = "taylor",
                pade_order: int = 3, zoh_delay: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The closed loop as (numerators, denominator), highest power first.

    Returns
    -------
    num : ndarray, shape (4, n)
        Numerators of x, v, u and e per unit step of F_h (one row each, padded to the
        denominator's length).
    den : ndarray, shape (n,)
        The characteristic polynomial D(s).
    """
    tau = params.delay + (params.period / 2 if zoh_delay else 0.0)
    hn, hd = delay_polynomials(tau, delay_model, pade_order=pade_order)
    m, b = params.effective_mass, params.effective_damping
    # numpy.polynomial works lowest power first; flip in and out.
    hn, hd = hn[::-1], hd[::-1]
    plant_den = np.array([0.0, b, m])          # s (m s + b)
    ctrl = np.array([stiffness, damping])      # c s + k
    loop, feedback = P.polymul(plant_den, hd), P.polymul(ctrl, hn)
    size = max(loop.size, feedback.size)
    loop, feedback = (np.pad(a, (0, size - a.size)) for a in (loop, feedback))
    den = loop + feedback
    # Where the leading terms cancel (Taylor form with m_D = c tau) leave an exact zero, so the
    # response sees the improper model for what it is rather than a round-off coefficient.
    den[np.abs(den) <= 1e-12 * (np.abs(loop) + np.abs(feedback))] = 0.0
    rows = [hd, P.polymul([0.0, 1.0], hd), P.polymul(ctrl, hd), P.polymul(plant_den, hd)]
    n = den.size
    num = np.zeros((4, n))
    for i, r in enumerate(rows):
        num[i, : r.size] = r[:n]
    return num[:, ::-1], den[::-1]


def _response(num: np.ndarray, den: np.ndarray, t: np.ndarray, force: float) -> np.ndarray | None:
    """x, v, u, e on the grid t (shape (4, N)), or None when the model is improper."""
    den = np.trim_zeros(den, "f")
    extra = num.shape[1] - den.size
    if den.size == 0 or np.any(num[:, :extra] != 0):  # numerator outranks D(s): improper
        return None
    num = num[:, extra:]
    a, b, c, d = signal.tf2ss(num, den)
    with np.errstate(all="ignore"):
        _, y, _ = signal.lsim((a, b, c, d), np.full(t.size, force), t)
    return np.atleast_2d(y.T)


def simulate(params: Params, stiffness, damping, *, duration: float, bounds: Bounds,
             delay_model: str = "taylor", pade_order: int = 3, zoh_delay: bool = False,
             oversample: int = 10, progress=None) -> Trajectory:
    """Simulate B gain pairs on the continuous model; see :func:`hapticsim.simulate`.

    The grid is t = 0, T/oversample, ..., N T, so its points include every sample instant.
    A run whose model has no proper realisation (the Taylor form with m_D = c tau exactly) is
    flagged diverged at t = 0.
    """
    if int(oversample) != oversample or oversample < 1:
        raise ParameterError(f"oversample must be a whole number >= 1, got {oversample!r}")
    if params.force_profile != "step" or params.has_hand:
        raise ParameterError("the tf engine models the paper's step force without a hand; use "
                             "the mujoco or discrete engine for a ramp or a hand model")
    if params.has_friction:
        raise ParameterError("the tf engine is linear and has no Coulomb friction (coulomb must "
                             "be 0 there); use the mujoco or discrete engine")
    if params.passivity_control != "none":
        raise ParameterError("the tf engine is linear and has no passivity control "
                             "(passivity_control must be none there); use the mujoco or discrete "
                             "engine")
    k_all, c_all = as_gain_arrays(stiffness, damping)
    n = sample_count(duration, params.period)
    t = np.linspace(0.0, n * params.period, n * int(oversample) + 1)
    bsz = k_all.size
    sig = np.zeros((4, bsz, t.size))
    diverged = np.full(bsz, -1, dtype=np.int64)
    for i, (k, c) in enumerate(zip(k_all, c_all)):
        num, den = closed_loop(params, k, c, delay_model=delay_model, pade_order=pade_order,
                               zoh_delay=zoh_delay)
        y = _response(num, den, t, params.force)
        if y is None:
            diverged[i] = 0
            y = np.zeros((4, t.size))
            y[3] = params.force
        else:
            force = params.force - y[3]
            out = np.flatnonzero(bounds.exceeded(y[0], force))
            if out.size:
                j = diverged[i] = out[0]
                held = bounds.clip(y[0, j], y[1, j], y[2, j], force[j], period=params.period)
                for r, value in enumerate(held[:3]):
                    y[r, j:] = value
                y[3, j:] = params.force - held[3]
        sig[:, i] = y
        if progress is not None:
            progress(i + 1, bsz)
    x, v, u, e = sig
    return Trajectory(
        engine="tf", params=params, stiffness=k_all, damping=c_all, t=t, x=x, v=v, command=u,
        force=params.force - e, error=e, held=False, horizon=float(t[-1]),
        diverged_index=diverged,
    )
