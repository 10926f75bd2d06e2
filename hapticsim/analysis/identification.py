"""What a fit of :func:`hapticsim.analysis.identify.identify` found (:class:`Identification`): the
estimates, their standard errors, and in words whether they mean anything.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hapticsim.analysis.identify_models import _COULOMB, _FLEXIBLE, _RIGID

__all__ = ["Identification", "POORLY_DETERMINED", "MISFIT"]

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
