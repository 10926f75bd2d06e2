"""Passivity of the sampled, delayed virtual wall: the Colgate-Schenkel test, evaluated exactly.

A device of damping b behind a zero-order hold of period T, coupled to a discrete wall H(z) on
the sampled position, is passive if and only if b exceeds (T/2) times the maximum over the band
of a quotient f(theta) (Colgate and Schenkel, J. Robotic Systems 14(1), 1997). For this loop's
wall f is a trigonometric polynomial whose maximum is found to round-off (a grid, then
golden-section searches); any linear law on the sampled position (a velocity filter, local
damping) has such an H(z). docs/loop.md, "Stability" (Passivity), gives H, f, the searches and
where the test does not apply.
"""

from __future__ import annotations

import numpy as np

from hapticsim.loop.coupling import gain_grids
from hapticsim.loop.params import Params
from hapticsim.plants.loop_model import as_model

__all__ = ["colgate_quotient", "required_damping", "passive", "passive_stiffness_limit",
           "worst_case_damping", "applies", "POINTS_PER_DEGREE",
           "GENERAL_POINTS"]

#: Grid points per unit of f's degree over [0, pi] before the golden-section refinement.
POINTS_PER_DEGREE = 32
#: Grid points over [0, pi] of the general law's f (a rational function of e^{j theta}, not a
#: trigonometric polynomial) before the refinement, per unit of the delay d + 1.
GENERAL_POINTS = 64
#: Grid maxima refined (the global maximum is among them).
_REFINED = 3
_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def _kernel(theta: np.ndarray, d: int) -> np.ndarray:
    """Dirichlet kernel D_d(theta) = 1 + 2 sum_{n<=d} cos(n theta)."""
    s = np.sin(theta / 2.0)
    small = np.abs(s) < 1e-6
    safe = np.where(small, 1.0, s)
    # Near theta = 0 (and 2 pi) the series, exact, replaces the 0/0 quotient.
    series = 1.0 + 2.0 * sum(np.cos(n * theta) for n in range(1, d + 1)) if small.any() else 0.0
    return np.where(small, series, np.sin((d + 0.5) * theta) / safe)


def _quotient(theta, k, c, d: int, T: float):
    return k * _kernel(theta, d) - (2.0 * c / T) * np.cos((d + 1) * theta)


def colgate_quotient(params: Params, stiffness, damping, theta) -> np.ndarray:
    """Re{(1 - e^{-j theta}) H(e^{j theta})} / (1 - cos theta) from the complex formula itself.

    The reference the closed form is tested against; ``theta`` = wT in (0, pi] broadcasts
    against the gains. 1 - e^{-j theta} is formed as -expm1(-j theta) and 1 - cos theta as
    2 sin^2(theta / 2), which keep their digits near theta = 0.
    """
    k, c = gain_grids(stiffness, damping)
    theta = np.asarray(theta, dtype=float)
    T, d = params.period, params.delay_samples
    back = -np.expm1(-1j * theta)                           # 1 - z^-1 on the unit circle
    if params.general_loop:
        hk, hc, h0 = as_model(params).law_response(theta)
        h = k * hk + c * hc + h0
    else:
        h = np.exp(-1j * d * theta) * (k + c * back / T)
    return np.real(back * h) / (2.0 * np.sin(theta / 2.0) ** 2)


def applies(params: Params) -> bool:
    """True where the Colgate-Schenkel test describes the loop: a law on the sampled position
    (the backward difference) of a rigid device driven by the held force.

    Parameters
    ----------
    params : Params
    """
    return (params.velocity != "true" and not params.has_amplifier
            and not params.has_transmission)


def _general_parts(model, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C)(theta) with f = k A + c B + C for the general law."""
    back = -np.expm1(-1j * np.asarray(theta, dtype=float))
    den = 2.0 * np.sin(np.asarray(theta, dtype=float) / 2.0) ** 2
    return tuple(np.real(back * h) / den for h in model.law_response(theta))


def required_damping(params: Params, stiffness, damping) -> np.ndarray:
    """The device damping the wall needs to be passive, (T/2) max f, N s/m (gains' shape).

    NaN with the ideal measured velocity (the test does not apply). ``params`` may be the
    loop's :class:`~hapticsim.plants.loop_model.LoopModel` itself.
    """
    k, c = gain_grids(stiffness, damping)
    model = as_model(params)
    params = model.params
    if not applies(params):
        return np.full(k.shape, np.nan)
    if model.general:
        return _required_general(model, k, c)
    d, T = params.delay_samples, params.period
    n = POINTS_PER_DEGREE * (d + 1) + 1
    theta = np.linspace(0.0, np.pi, n)
    kk, cc = k[..., None], c[..., None]
    # f = k A(theta) + c B(theta): the grid is an outer product.
    f = kk * _kernel(theta, d) + cc * (-(2.0 / T) * np.cos((d + 1) * theta))   # (..., n)
    h = theta[1] - theta[0]
    return 0.5 * T * _maximum(theta, f, lambda x: _quotient(x, kk, cc, d, T), h, 0.0)


def _maximum(theta: np.ndarray, f: np.ndarray, value, step: float, floor: float) -> np.ndarray:
    """max over [floor, pi] of a smooth function whose values ``f`` (..., n) on the grid
    ``theta`` are given: the best few local maxima of the grid (the ends count), each refined
    by golden section on ``value(x)`` inside the bracket of ``step`` either side."""
    pad = np.concatenate([f[..., :1] - 1.0, f, f[..., -1:] - 1.0], axis=-1)
    peak = (pad[..., 1:-1] >= pad[..., :-2]) & (pad[..., 1:-1] >= pad[..., 2:])
    ranked = np.argpartition(np.where(peak, -f, np.inf), _REFINED - 1,
                             axis=-1)[..., :_REFINED]
    a = np.clip(theta[ranked] - step, floor, np.pi)
    b = np.clip(theta[ranked] + step, floor, np.pi)
    best = np.take_along_axis(f, ranked, axis=-1)
    x1, x2 = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
    f1, f2 = value(x1), value(x2)
    # f is even about 0 and pi and smooth, so at a maximum, ends included, its value errs by
    # the square of the distance: 30 steps (a bracket of 5e-7 grid steps) leave ~1e-13.
    for _ in range(30):
        left = f1 > f2
        a, b = np.where(left, a, x1), np.where(left, x2, b)
        x1n, x2n = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
        # One new point per step: the survivor is reused.
        new = value(np.where(left, x1n, x2n))
        f1, f2 = np.where(left, new, f2), np.where(left, f1, new)
        x1, x2 = np.where(left, x1n, x2), np.where(left, x1, x2n)
    return np.maximum(best, np.maximum(f1, f2)).max(axis=-1)


def _required_general(model, k: np.ndarray, c: np.ndarray) -> np.ndarray:
    """:func:`required_damping` of the general law: f = k A + c B + C on a grid, the best few
    grid maxima refined by golden section on the complex formula."""
    T = model.params.period
    n = GENERAL_POINTS * (model.params.delay_samples + 1) + 1
    theta = np.linspace(0.0, np.pi, n)
    theta[0] = 1e-6 * np.pi / n                  # the quotient's limit at 0, kept finite
    pa, pb, pc = _general_parts(model, theta)
    kk, cc = k[..., None], c[..., None]
    f = kk * pa + cc * pb + pc

    def value(x):
        qa, qb, qc = _general_parts(model, x)
        return kk * qa + cc * qb + qc

    return 0.5 * T * _maximum(theta, f, value, theta[2] - theta[1], theta[0])


def _passive_limit_general(params: Params, c: np.ndarray, b: float, rtol: float) -> np.ndarray:
    """:func:`passive_stiffness_limit` of the general law. max f is convex in k (f is affine in
    k), so the passive stiffnesses at fixed c are an interval; it holds k = 0 when the law's
    damping part alone is passive, and its top is bracketed by doubling, then bisected."""
    some = b > required_damping(params, np.zeros(c.shape), c)
    lo = np.zeros(c.shape)
    hi = np.maximum(2.0 * (b + np.abs(c)) / (params.period * (2 * params.delay_samples + 1)),
                    1e-12)
    for _ in range(200):                          # f(0) grows like k (1 + 2 delay): it ends
        grow = some & (b > required_damping(params, hi, c))
        if not grow.any():
            break
        lo, hi = np.where(grow, hi, lo), np.where(grow, 2.0 * hi, hi)
    while np.any(some & (hi - lo > rtol * hi)):
        mid = 0.5 * (lo + hi)
        ok = b > required_damping(params, mid, c)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return np.where(some, lo, np.nan)


def worst_case_damping(params: Params) -> float:
    """The smallest device damping over Delta in [-1, 1], b (1 - |Omega|), N s/m."""
    return params.device_damping * (1.0 - abs(params.omega))


def passive(params: Params, stiffness, damping, *, robust: bool = False) -> np.ndarray:
    """True where the wall is passive: b_D > :func:`required_damping`.

    Parameters
    ----------
    robust : bool
        Passive for every Delta in [-1, 1] (the smallest damping, :func:`worst_case_damping`)
        instead of at the scenario's Delta.
    """
    b = worst_case_damping(params) if robust else params.effective_damping
    with np.errstate(invalid="ignore"):
        return b > required_damping(params, stiffness, damping)


def passive_stiffness_limit(params: Params, damping, *, robust: bool = False,
                            rtol: float = 1e-10) -> np.ndarray:
    """The largest passive stiffness k_p(c) at each damping c, N/m: the wall is passive for
    0 <= k < k_p(c). NaN where no k >= 0 is (|c| >= b, or the test does not apply).

    Bisection on the exact test: the passive set at fixed c is an interval from 0 (the module
    docstring), and at theta = 0 the test asks k (2d + 1) < 2 (b + c) / T, which brackets it.
    """
    c = np.asarray(damping, dtype=float)
    b = worst_case_damping(params) if robust else params.effective_damping
    T, d = params.period, params.delay_samples
    if not applies(params):
        return np.full(c.shape, np.nan)
    if params.general_loop:
        return _passive_limit_general(params, c, b, rtol)
    lo = np.zeros(c.shape)
    hi = np.maximum(2.0 * (b + np.abs(c)) / (T * (2 * d + 1)), 0.0) * (1 + 1e-9) + 1e-300
    some = b > np.abs(c)
    while np.any(some & (hi - lo > rtol * hi)):
        mid = 0.5 * (lo + hi)
        ok = b > required_damping(params, mid, c)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return np.where(some, lo, np.nan)
