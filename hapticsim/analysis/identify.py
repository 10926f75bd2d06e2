"""Identify a device's mass, damping and Coulomb friction from a logged force and position.

The log (docs/identify.md) holds per sample t_k the position x_k the encoder read and the net
force F_k on the handle along +x (into the wall), held over [t_k, t_{k+1}). The model is the
device of eq. (1) with the friction of docs/friction.md,

    m x'' + b x' + f_c sgn(x') = F,   sticking (x' = 0) while |F| <= f_c at rest,

f_c = 0 unless asked for. Between samples F is constant, so the model's samples are exact: the
zero-order-hold discretisation without friction (:func:`hapticsim.plants.linear.held_step`), the
event-driven integrator :class:`hapticsim.engines.friction.FrictionPlant` with it. The
fit is output error: the model is simulated under the logged forces from a fitted initial state
(x_0, v_0), and (m, b[, f_c], x_0, v_0) minimise the sum of (x_k - x_model,k)^2
(``scipy.optimize.least_squares``), started from a linear least-squares (ARX) fit of the sampled
model's difference equation refined over a grid of time constants. The standard errors are
sigma^2 (J^T J)^-1 at the optimum with sigma^2 the residual variance: they hold for white position
noise (encoder quantisation, sensor noise), not for a model that is wrong.

With a flexible transmission (``transmission=True``) the force acts on the motor side and x is
the motor-side encoder; the fit is of (m_m, b_m, k_t, b_t, m, b) on the exact 4-state ZOH model
of :func:`hapticsim.plants.linear.linear_device`.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from hapticsim.analysis.device_log import (
    LOG_COLUMNS,
    MIN_SAMPLES,
    SAMPLING_TOLERANCE,
    SIMULATE_COLUMNS,
    DeviceLog,
    check_log,
    read_log,
)
from hapticsim.analysis.identification import MISFIT, POORLY_DETERMINED, Identification
from hapticsim.analysis.identify_models import (
    _COULOMB,
    _FLEXIBLE,
    _RIGID,
    _Model,
    _rigid,
    simulate_model,
)
from hapticsim.loop.params import ParameterError

__all__ = ["DeviceLog", "Identification", "read_log", "check_log", "identify", "simulate_model",
           "LOG_COLUMNS", "SIMULATE_COLUMNS", "MIN_SAMPLES", "SAMPLING_TOLERANCE",
           "POORLY_DETERMINED", "MISFIT"]


def identify(log: DeviceLog, *, coulomb: bool = False,
             transmission: bool = False) -> Identification:
    """Fit the device model to a log by output error on the exact sampled model.

    Parameters
    ----------
    log : DeviceLog
        From :func:`read_log` or :func:`check_log`.
    coulomb : bool
        Fit Coulomb friction f_c too (the stick-slip model).
    transmission : bool
        Fit a flexible transmission: the force on the motor side, x the motor-side encoder;
        (m_m, b_m, k_t, b_t, m, b). Not with ``coulomb``.

    Returns
    -------
    Identification

    Raises
    ------
    ParameterError
        If both ``coulomb`` and ``transmission`` are asked for (the project's loop has no
        friction with a transmission).
    """
    if coulomb and transmission:
        raise ParameterError("coulomb=True and transmission=True: Coulomb friction with a "
                             "flexible transmission is not modelled; fit one or the other")
    model = _FLEXIBLE if transmission else _COULOMB if coulomb else _RIGID
    m0, b0 = _tau_guess(log, _arx_guess(log))
    rigid0 = _fit(_RIGID, log, [m0, b0])
    if model is _RIGID:
        start = rigid0
    elif model is _COULOMB:
        start = _coulomb_start(log, rigid0)
    else:
        start = _flexible_start(log, rigid0)
    return _fit(model, log, start, result=True)


def _arx_guess(log: DeviceLog) -> tuple[float, float]:
    """(m, b) from a linear least-squares fit of the sampled model's difference equation.

    The ZOH model of m x'' + b x' = F has the poles 1 and p = exp(-b T / m): the position steps
    d_k = x_k - x_{k-1} obey d_{k+1} = p d_k + g_0 F_k + g_1 F_{k-1} with g_0 + g_1 = T (1 - p) / b
    (the ramp's slope per step under a constant force, T / b). Fitted by ordinary least squares,
    which noise on x biases, so it only starts the output-error fit.
    """
    d = np.diff(log.x)
    f, T = log.force, log.period
    rows = np.column_stack([d[:-1], f[1:-1], f[:-2]])
    (p, g0, g1), *_ = np.linalg.lstsq(rows, d[1:], rcond=None)
    gain = g0 + g1
    scale = np.ptp(log.force) * (T * log.samples) ** 2 / max(np.ptp(log.x), 1e-300)
    if not (np.isfinite(gain) and gain > 0.0):
        return scale, scale / (T * log.samples)        # a mass that moves as far as logged
    if 0.0 < p < 1.0:
        damping = T * (1.0 - p) / gain
        return damping * T / -np.log(p), damping
    return T * T / gain, 0.0                           # no damping seen: the double integrator


def _tau_guess(log: DeviceLog, damping_guess: tuple[float, float]) -> tuple[float, float]:
    """(m, b) with the lowest output error over a grid of time constants tau = m / b, the
    ARX guess among them: at fixed tau the samples are linear in (1/m, x_0, v_0)."""
    m0, b0 = damping_guess
    span = log.period * log.samples
    taus = np.geomspace(log.period, 100.0 * span, 24)
    if b0 > 0.0:
        taus = np.append(taus, m0 / b0)
    best = None
    n = np.arange(log.samples, dtype=float)
    for tau in taus:
        unit = _rigid(1.0, 1.0 / tau, 0.0, 0.0, log.force, log.period)     # F response, m = 1
        free = tau * -np.expm1(-n * log.period / tau)                     # v_0 response
        basis = np.column_stack([unit, np.ones_like(unit), free])
        coef, *_ = np.linalg.lstsq(basis, log.x, rcond=None)
        if coef[0] <= 0.0:
            continue
        cost = float(np.sum((basis @ coef - log.x) ** 2))
        if best is None or cost < best[0]:
            best = (cost, 1.0 / coef[0], 1.0 / (coef[0] * tau))
    if best is None:
        return m0, max(b0, 0.0)
    return best[1], best[2]


def _coulomb_start(log: DeviceLog, rigid) -> list:
    """(m, b, f_c, x_0, v_0) to start from: the rigid fit and the best f_c of a coarse grid
    (fractions of the largest |F|), the rigid fit's mass and damping refitted at it."""
    m, b, x0, v0 = rigid
    top = float(np.max(np.abs(log.force)))
    best = None
    for frac in (0.0, 0.03, 0.1, 0.2, 0.4):
        fc = frac * top
        cost = np.sum((simulate_model({"mass": m, "device_damping": b, "coulomb": fc}, log,
                                      x0=x0, v0=v0) - log.x) ** 2)
        if best is None or cost < best[0]:
            best = (cost, fc)
    return [m, b, max(best[1], 1e-3 * top), x0, v0]


def _flexible_start(log: DeviceLog, rigid) -> list:
    """A stiff transmission splitting the rigid fit's mass and damping evenly."""
    m, b, x0, v0 = rigid
    # A resonance near a tenth of Nyquist for the half masses in series.
    w = 0.1 * np.pi / log.period
    return [m / 2, b / 2, (m / 4) * w * w, 0.05 * (m / 4) * w, m / 2, b / 2, x0, v0]


def _fit(model: _Model, log: DeviceLog, start, *, result: bool = False):
    """Output-error least squares of ``model`` from ``start`` (its parameters, then x_0 and v_0
    if given, else the first sample at rest)."""
    p = len(model.names)
    start = list(start)
    if len(start) == p:
        start += [float(log.x[0]), 0.0]
    start = np.asarray(start, dtype=float)
    # Every physical parameter is positive (a mass) or non-negative (a damping, friction).
    positive = {"mass", "motor_mass", "transmission_stiffness"}
    lower = np.array([1e-12 * max(abs(s), 1e-300) if n in positive else 0.0
                      for n, s in zip(model.names, start)] + [-np.inf, -np.inf])
    upper = np.full(p + 2, np.inf)
    start = np.clip(start, lower, None)
    start[:p] = np.where(start[:p] == 0.0, 1e-9, start[:p])   # off the bound, where it starts
    # Scales: each parameter's own size, x_0 the logged range, v_0 that range per horizon.
    span = max(float(np.ptp(log.x)), 1e-12)
    scale = np.concatenate([np.maximum(np.abs(start[:p]), 1e-9),
                            [span, span / (log.period * log.samples)]])
    calls = [0]

    def residual(z):
        calls[0] += 1
        theta = z * scale
        with np.errstate(all="ignore"):
            out = model.simulate(theta[:p], theta[p], theta[p + 1], log.force,
                                 log.period) - log.x
        return np.where(np.isfinite(out), out, 1e3 * span) / span

    fit = optimize.least_squares(residual, start / scale, bounds=(lower / scale, upper / scale),
                                 method="trf", x_scale=1.0, xtol=1e-12, ftol=1e-12, gtol=1e-12,
                                 max_nfev=200 * (p + 2))
    theta = fit.x * scale
    if not result:
        return list(theta)
    r = fit.fun * span
    dof = max(log.samples - (p + 2), 1)
    sigma2 = float(r @ r) / dof
    jac = fit.jac * span / scale[None, :]              # d residual (m) / d parameter (SI)
    try:
        cov = sigma2 * np.linalg.inv(jac.T @ jac)
        stderr = np.sqrt(np.where(np.diag(cov) >= 0.0, np.diag(cov), np.inf))
    except np.linalg.LinAlgError:
        stderr = np.full(p + 2, np.inf)
    values = dict(zip(model.names, theta[:p]))
    errors = {f"{n}_stderr": float(s) for n, s in zip(model.names, stderr[:p])}
    name = ("transmission" if model is _FLEXIBLE else "coulomb" if model is _COULOMB
            else "rigid")
    fitted = log.x + r
    return Identification(
        **{k: float(v) for k, v in values.items()}, **errors,
        initial_position=float(theta[p]), initial_velocity=float(theta[p + 1]),
        residual_rms=float(np.sqrt(np.mean(r * r))), samples=log.samples, period=log.period,
        source=log.source, model=name, t=log.t, measured=log.x, fitted=fitted,
        cost_evaluations=calls[0])
