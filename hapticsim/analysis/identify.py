"""Identify a device's mass, damping and Coulomb friction from a logged force and position.

The log (docs/identify.md) holds per sample t_k the position x_k the encoder read and the net
force F_k on the handle along +x (into the wall), held over [t_k, t_{k+1}). The model is the
device of eq. (1) with the friction of docs/friction.md,

    m x'' + b x' + f_c sgn(x') = F,   sticking (x' = 0) while |F| <= f_c at rest,

f_c = 0 unless asked for. Between samples F is constant, so the model's samples are exact: the
zero-order-hold discretisation without friction (in the closed form of
:func:`hapticsim.engines.friction.held_segment`: the matrices ``scipy.signal.cont2discrete``
gives), the event-driven integrator :class:`hapticsim.engines.friction.FrictionPlant` with it. The
fit is output error: the model is simulated under the logged forces from a fitted initial state
(x_0, v_0), and (m, b[, f_c], x_0, v_0) minimise the sum of (x_k - x_model,k)^2
(``scipy.optimize.least_squares``), started from a linear least-squares (ARX) fit of the sampled
model's difference equation refined over a grid of time constants. The standard errors are
sigma^2 (J^T J)^-1 at the optimum with sigma^2 the residual variance: they hold for white position
noise (encoder quantisation, sensor noise), not for a model that is wrong.

With a flexible transmission (``transmission=True``) the force acts on the motor side and x is
the motor-side encoder; the fit is of (m_m, b_m, k_t, b_t, m, b) on the exact 4-state ZOH model
of :func:`hapticsim.plants.linear.device_plant`.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, signal

from hapticsim.engines.friction import FrictionPlant, held_segment
from hapticsim.loop.params import ParameterError, Params
from hapticsim.plants.linear import device_plant

__all__ = ["DeviceLog", "Identification", "read_log", "check_log", "identify", "simulate_model",
           "LOG_COLUMNS", "SIMULATE_COLUMNS", "MIN_SAMPLES", "SAMPLING_TOLERANCE",
           "POORLY_DETERMINED", "MISFIT"]

#: The columns of a device log.
LOG_COLUMNS = ("t", "x", "force")
#: The first columns of ``hapticsim simulate --csv``: its ``force`` is the coupling force F_f
#: (pushing out of the wall) and ``error`` = F_h - F_f, the net force on the handle.
SIMULATE_COLUMNS = ("t", "x", "v", "force", "error")
#: The fewest samples a log may have (the fit has up to 8 unknowns; fewer samples than this
#: leave too few residual degrees of freedom to estimate the noise).
MIN_SAMPLES = 50
#: Uniform sampling: every step t_{k+1} - t_k within this fraction of the mean step T (logs
#: printed with 6 decimals of a second at T = 1 ms hold within 1e-3).
SAMPLING_TOLERANCE = 1e-3
#: A parameter whose standard error is above this fraction of its estimate is reported as not
#: determined by the log (the log does not excite it).
POORLY_DETERMINED = 0.1
#: The model is reported as not fitting the log when the residual's RMS is above this fraction
#: of the range of x (position noise is far below it on any encoder that resolves the motion).
MISFIT = 0.05

#: The parameters of each model, in the fit's order, with their units (the initial state
#: (x_0, v_0) is fitted after them).
_UNITS = {"mass": "kg", "device_damping": "N s/m", "coulomb": "N", "motor_mass": "kg",
          "motor_damping": "N s/m", "transmission_stiffness": "N/m",
          "transmission_damping": "N s/m"}
_SYMBOLS = {"mass": "m", "device_damping": "b", "coulomb": "f_c", "motor_mass": "m_m",
            "motor_damping": "b_m", "transmission_stiffness": "k_t",
            "transmission_damping": "b_t"}


@dataclass(frozen=True, eq=False)    # compared by identity: it holds arrays
class DeviceLog:
    """A validated log: uniform samples of the position and the net force on the handle.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample instants, s.
    x : ndarray, shape (N,)
        Positions the encoder read, m.
    force : ndarray, shape (N,)
        Net force on the handle along +x (into the wall), N, held over [t_k, t_{k+1}).
    period : float
        The sampling period T, s (the mean step).
    source : str
        ``"log"`` (columns t, x, force) or ``"simulate"`` (a ``hapticsim simulate --csv``
        file, its net force F_h - F_f taken from its ``error`` column).
    name : str
        Where it came from, for messages.
    """

    t: np.ndarray
    x: np.ndarray
    force: np.ndarray
    period: float
    source: str = "log"
    name: str = "log"

    @property
    def samples(self) -> int:
        return int(self.t.size)


def _columns(header: list[str], name: str) -> tuple[str, dict]:
    """(source, column -> index) of a header; ParameterError naming missing columns."""
    cols = [c.strip() for c in header]
    if tuple(cols[:len(SIMULATE_COLUMNS)]) == SIMULATE_COLUMNS:
        if "motor_position" in cols:
            # F_h drives the handle and F_f the motor: no one force acts on one body.
            raise ParameterError(
                f"{name}: a hapticsim simulate CSV of a device with a flexible transmission "
                "(its motor_position column): the user's force acts on the handle and the "
                "coupling force on the motor, and the fit takes one force on one body; log the "
                "motor's force and position (t,x,force) and fit with transmission=True")
        return "simulate", {"t": 0, "x": 1, "force": 4}
    missing = [c for c in LOG_COLUMNS if c not in cols]
    if missing:
        raise ParameterError(
            f"{name}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} (a log "
            f"has the header t,x,force, or is a hapticsim simulate CSV file); got "
            f"{','.join(cols) or 'an empty header'}")
    return "log", {c: cols.index(c) for c in LOG_COLUMNS}


def read_log(path) -> DeviceLog:
    """Read and validate a log file (see :func:`check_log` for the rules).

    Parameters
    ----------
    path : str or Path
        A CSV with the header ``t,x,force`` (more columns are ignored), or a file that
        ``hapticsim simulate --csv`` wrote (detected by its header ``t,x,v,force,error``; the
        net force is its ``error`` column, F_h - F_f).

    Raises
    ------
    ParameterError
        If the file cannot be read or breaks a rule; one line naming the rule.
    """
    name = str(path)
    try:
        # utf-8-sig: a spreadsheet program's CSV starts with a byte-order mark, read past here.
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            rows = [(reader.line_num, r) for r in reader if r and any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ParameterError(f"{name}: cannot read the log: "
                             f"{getattr(exc, 'strerror', None) or exc}") from None
    if not rows:
        raise ParameterError(f"{name}: empty file (a log has the header t,x,force and a row per "
                             "sample)")
    source, index = _columns(rows[0][1], name)
    data = np.empty((len(rows) - 1, 3))
    width = max(index.values()) + 1            # the cells a row needs: up to the last column read
    for i, (line, row) in enumerate(rows[1:]):
        if len(row) < width:
            raise ParameterError(f"{name} line {line}: short row: {len(row)} cells where the "
                                 f"header {','.join(rows[0][1])} needs {width}")
        for j, col in enumerate(LOG_COLUMNS):
            try:
                data[i, j] = float(row[index[col]])
            except ValueError:
                raise ParameterError(f"{name} line {line}: column {col} must be a number; got "
                                     f"{row[index[col]]!r}") from None
    return check_log(data[:, 0], data[:, 1], data[:, 2], source=source, name=name)


def check_log(t, x, force, *, source: str = "log", name: str = "log") -> DeviceLog:
    """Validate the samples of a log and return it as a :class:`DeviceLog`.

    The rules: at least :data:`MIN_SAMPLES` samples; finite values; uniform sampling (every
    step within :data:`SAMPLING_TOLERANCE` of the mean, the mean positive); excitation (the
    force and the position each take more than one value).

    Raises
    ------
    ParameterError
        Naming the rule broken.
    """
    t, x, force = (np.asarray(a, dtype=float).ravel() for a in (t, x, force))
    if not t.size == x.size == force.size:
        raise ParameterError(f"{name}: t, x and force must have one value per sample; got "
                             f"{t.size}, {x.size} and {force.size}")
    if t.size < MIN_SAMPLES:
        raise ParameterError(f"{name}: too short: {t.size} samples, the fit needs at least "
                             f"{MIN_SAMPLES}")
    for col, values in (("t", t), ("x", x), ("force", force)):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ParameterError(f"{name}: column {col} must be finite; sample {bad[0]} (t row "
                                 f"{bad[0] + 1}) is {values[bad[0]]}")
    steps = np.diff(t)
    period = float((t[-1] - t[0]) / (t.size - 1))
    if not period > 0.0:
        raise ParameterError(f"{name}: t must increase; it goes from {t[0]:g} s to {t[-1]:g} s")
    off = np.abs(steps - period)
    worst = int(np.argmax(off))
    if off[worst] > SAMPLING_TOLERANCE * period:
        raise ParameterError(
            f"{name}: non-uniform sampling: step {worst} (t = {t[worst]:.9g} s to "
            f"{t[worst + 1]:.9g} s) is {steps[worst]:.6g} s against the mean {period:.6g} s; "
            f"every step must be within {SAMPLING_TOLERANCE:g} of the mean")
    if np.ptp(force) == 0.0:
        raise ParameterError(f"{name}: no excitation: the force is constant ({force[0]:g} N); "
                             "the fit needs a force that varies")
    if np.ptp(x) == 0.0:
        raise ParameterError(f"{name}: no excitation: the position x is constant ({x[0]:g} m); "
                             "the device must move")
    for a in (t, x, force):
        a.flags.writeable = False
    return DeviceLog(t=t, x=x, force=force, period=period, source=source, name=name)


# -- the models ------------------------------------------------------------------------------

def _rigid(mass: float, damping: float, x0: float, v0: float, force: np.ndarray,
           period: float) -> np.ndarray:
    """Samples x_0..x_{N-1} of m x'' + b x' = F under the held ``force`` (N,), exact ZOH."""
    # The ZOH matrices in closed form (held_segment): the ones scipy.signal.cont2discrete gives
    # (tests/test_identify.py checks it) without a matrix exponential per evaluation. One
    # period from v = 1 gives the column (ad01, ad11), from F = 1 the input (bd0, bd1).
    (ad01, ad11), (bd0, bd1) = (np.concatenate(held_segment(mass, damping, 0.0, 1.0, 0.0,
                                                            period)),
                                np.concatenate(held_segment(mass, damping, 0.0, 0.0, 1.0,
                                                            period)))
    # No spring: the velocity's recursion v_{k+1} = ad11 v_k + bd1 F_k does not involve x, and
    # x_{k+1} = x_k + ad01 v_k + bd0 F_k is a running sum; both in C (lfilter, cumsum).
    u = force[:-1]
    v_next = signal.lfilter([bd1], [1.0, -ad11], u, zi=[ad11 * v0])[0]
    v = np.concatenate([[v0], v_next[:-1]])
    return x0 + np.concatenate([[0.0], np.cumsum(ad01 * v + bd0 * u)])


class _StartedFrictionPlant(FrictionPlant):
    """:class:`FrictionPlant` started at the velocity ``v0`` (the loop's plant starts at rest;
    a log may begin in motion)."""

    def __init__(self, params: Params, v0: float):
        super().__init__(params, 1)
        self._v[:] = v0


def _friction(mass: float, damping: float, coulomb: float, x0: float, v0: float,
              force: np.ndarray, period: float) -> np.ndarray:
    """Samples x_0..x_{N-1} of m x'' + b x' + f_c sgn(x') = F with stick-slip, exact."""
    params = Params(mass=mass, device_damping=damping, coulomb=coulomb, period=period,
                    uncertainty=0.0, initial_position=x0)
    plant = _StartedFrictionPlant(params, v0)
    xp, _ = plant.advance(np.zeros((force.size, 1)), force, np.ones(1, dtype=bool))
    return xp[1:, 0]


def _transmission(motor_mass, motor_damping, stiffness, tdamping, mass, damping, x0, v0,
                  force, period) -> np.ndarray:
    """Motor-side samples of the flexible device under the held motor force, exact ZOH
    (:func:`hapticsim.plants.linear.device_plant`), from rest deflection-free at (x0, v0)."""
    params = Params(mass=mass, device_damping=damping, motor_mass=motor_mass,
                    motor_damping=motor_damping, transmission_stiffness=stiffness,
                    transmission_damping=tdamping, period=period, uncertainty=0.0)
    plant = device_plant(params)
    # b_force is for F_f, which pushes out of the wall: the motor feels -F_f, so the logged
    # force into the wall enters with the opposite sign.
    sys = (plant.ad, -plant.bd_force[:, None], np.eye(4)[:1], np.zeros((1, 1)), period)
    state = np.array([x0, v0, x0, v0])
    _, y, _ = signal.dlsim(sys, force[:, None], x0=state)
    return y[:, 0]


@dataclass(frozen=True)
class _Model:
    names: tuple[str, ...]

    def simulate(self, values, x0, v0, force, period):
        if self.names == ("mass", "device_damping"):
            return _rigid(*values, x0, v0, force, period)
        if self.names == ("mass", "device_damping", "coulomb"):
            return _friction(*values, x0, v0, force, period)
        return _transmission(*values, x0, v0, force, period)


_RIGID = _Model(("mass", "device_damping"))
_COULOMB = _Model(("mass", "device_damping", "coulomb"))
_FLEXIBLE = _Model(("motor_mass", "motor_damping", "transmission_stiffness",
                    "transmission_damping", "mass", "device_damping"))


def simulate_model(values: dict, log: DeviceLog, *, x0: float, v0: float) -> np.ndarray:
    """The model's samples of x under the log's forces.

    Parameters
    ----------
    values : dict
        ``mass``, ``device_damping`` and, for the friction model, ``coulomb`` (SI units); for
        the flexible one also ``motor_mass``, ``motor_damping``, ``transmission_stiffness``,
        ``transmission_damping``.
    log : DeviceLog
        The forces and the period.
    x0, v0 : float
        The initial position (m) and velocity (m/s).
    """
    model = (_FLEXIBLE if "motor_mass" in values else _COULOMB if "coulomb" in values
             else _RIGID)
    return model.simulate([values[n] for n in model.names], x0, v0, log.force, log.period)


# -- the fit ---------------------------------------------------------------------------------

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


@dataclass(frozen=True, eq=False)    # compared by identity: it holds arrays
class Identification:
    """What :func:`identify` found (SI units).

    Attributes
    ----------
    mass, device_damping : float
        m (kg) and b (N s/m), the mass and damping that moved with the handle (the :class:`Params`
        field names: what a :class:`Params` of this device takes); with a flexible
        transmission, the handle's.
    coulomb : float or None
        f_c (N), None when not fitted.
    mass_stderr, device_damping_stderr, coulomb_stderr : float
        Their standard errors (coulomb_stderr None when not fitted; inf where the log does not
        determine a parameter at all).
    motor_mass, motor_damping, transmission_stiffness, transmission_damping : float or None
        The flexible transmission's m_m (kg), b_m (N s/m), k_t (N/m) and b_t (N s/m), with
        their ``*_stderr``; None for a rigid device.
    initial_position, initial_velocity : float
        The fitted x_0 (m) and v_0 (m/s).
    residual_rms : float
        RMS of the position residual x - x_model, m.
    samples : int
        N.
    period : float
        T, s.
    source : str
        ``"log"`` or ``"simulate"`` (see :class:`DeviceLog`).
    model : str
        ``"rigid"``, ``"coulomb"`` or ``"transmission"``.
    t, measured, fitted : ndarray, shape (N,)
        The sample instants, the logged x and the model's x.
    cost_evaluations : int
        Model simulations the fit took.
    """

    mass: float
    device_damping: float
    mass_stderr: float
    device_damping_stderr: float
    initial_position: float
    initial_velocity: float
    residual_rms: float
    samples: int
    period: float
    source: str
    model: str
    t: np.ndarray = field(repr=False)
    measured: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)
    coulomb: float | None = None
    coulomb_stderr: float | None = None
    motor_mass: float | None = None
    motor_mass_stderr: float | None = None
    motor_damping: float | None = None
    motor_damping_stderr: float | None = None
    transmission_stiffness: float | None = None
    transmission_stiffness_stderr: float | None = None
    transmission_damping: float | None = None
    transmission_damping_stderr: float | None = None
    cost_evaluations: int = 0

    @property
    def residual(self) -> np.ndarray:
        """x - x_model per sample, m."""
        return self.measured - self.fitted

    @property
    def fitted_names(self) -> tuple[str, ...]:
        """The physical parameters fitted, in the order the output lists them."""
        if self.model == "transmission":
            return _FLEXIBLE.names
        return _COULOMB.names if self.model == "coulomb" else _RIGID.names

    def estimate(self, name: str) -> tuple[float, float, str, str]:
        """(value, standard error, unit, symbol) of a fitted parameter."""
        return (getattr(self, name), getattr(self, f"{name}_stderr"), _UNITS[name],
                _SYMBOLS[name])

    def relative_stderr(self, name: str) -> float:
        """Standard error over |estimate| (inf for an estimate of 0)."""
        value, se, *_ = self.estimate(name)
        return float(se / abs(value)) if value != 0.0 else float("inf")

    @property
    def poorly_determined(self) -> tuple[str, ...]:
        """The parameters whose standard error is above :data:`POORLY_DETERMINED` of the
        estimate (or not finite)."""
        return tuple(n for n in self.fitted_names
                     if not self.relative_stderr(n) <= POORLY_DETERMINED)

    @property
    def misfit(self) -> bool:
        """Whether the residual's RMS is above :data:`MISFIT` of the range of x: the model does
        not describe the log (another device, a wrong force column, a run that diverged)."""
        return not self.residual_rms <= MISFIT * float(np.ptp(self.measured))

    @property
    def verdict(self) -> str:
        """One line: whether the model fits and the log determines every parameter, else
        what is wrong."""
        if self.misfit:
            return (f"WARNING: the model does not fit the log: the residual's RMS is "
                    f"{self.residual_rms / np.ptp(self.measured):.0%} of the range of x (above "
                    f"{MISFIT:.0%}); the estimates mean nothing (is the force the net force "
                    "on the handle, into the wall? friction without coulomb=True?)")
        bad = self.poorly_determined
        if not bad:
            return (f"determined: every standard error within {POORLY_DETERMINED:.0%} of its "
                    "estimate")
        words = ", ".join(f"{_SYMBOLS[n]} (standard error "
                          + (f"{self.relative_stderr(n):.0%}" if np.isfinite(
                              self.relative_stderr(n)) else "unbounded")
                          + " of the estimate)" for n in bad)
        return (f"WARNING: the log does not determine {words}; it does not excite "
                f"{'that parameter' if len(bad) == 1 else 'those parameters'} (a richer force, "
                "a longer log)")

    @property
    def meaningful(self) -> bool:
        """Whether the fit says something of the device: the model fits the log and the log
        determines every parameter (else :attr:`verdict` says what is wrong, and no device
        should be built from the estimates)."""
        return not self.misfit and not self.poorly_determined

    @property
    def device_values(self) -> dict:
        """The :class:`Params` fields this fit gives a device, at 6 significant digits (the
        values a user passes on): m and b, f_c where fitted and nonzero, a flexible
        transmission's four, and the log's sampling period T. The loop delay is not among them:
        an open-loop log holds no loop to delay."""
        order = ("mass", "device_damping", "coulomb", "motor_mass", "motor_damping",
                 "transmission_stiffness", "transmission_damping")
        names = [n for n in order if n in self.fitted_names
                 and (n != "coulomb" or self.coulomb > 0.0)]
        values = {n: float(f"{getattr(self, n):.6g}") for n in names}
        values["period"] = float(f"{self.period:.6g}")
        return values

    def to_dict(self) -> dict:
        """The estimates under the :class:`Params` field names, their standard errors, the fit."""
        doc = {}
        for name in self.fitted_names:
            doc[name] = getattr(self, name)
            doc[f"{name}_stderr"] = getattr(self, f"{name}_stderr")
        doc.update({"initial_position": self.initial_position,
                    "initial_velocity": self.initial_velocity,
                    "residual_rms": self.residual_rms, "samples": self.samples,
                    "period": self.period, "source": self.source, "model": self.model,
                    "poorly_determined": list(self.poorly_determined),
                    "misfit": self.misfit,
                    "verdict": self.verdict, "meaningful": self.meaningful,
                    "device_values": self.device_values if self.meaningful else None})
        return doc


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

