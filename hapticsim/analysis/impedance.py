"""The rendered impedance: the sampled, delayed spring-damper law as the handle feels it.

The handle moves continuously, x(t); the controller samples it, x_k = x(kT), computes the
command of eq. (2) through the velocity estimate, u_k = D(z) x_k with
D(z) = k + c (1 - z^-1) / T (the backward difference; k + c s for the ideal measured velocity),
delays it by d = td / T samples and holds it over each period (docs/loop.md, "The rendered
impedance"). For a sinusoid x(t) = Re(X e^{jwt}) below the Nyquist frequency pi / T the held
force's component at w is F = Z(jw) X with

    Z(jw) = (1 - e^{-jwT}) / (jwT)  D(e^{jwT})  e^{-jwdT},

the zero-order hold's frequency response (1 - e^{-sT}) / (sT) = e^{-sT/2} sinc(wT/2) times the
sampled law and its delay. The ideal spring-damper is k + c jw. The hold and the delay lag the
pure spring by w (td + T/2); the backward difference lags the damper a further w T/2.

The mean power flowing into the wall at w is w Im(Z) |X|^2 / 2: ``rendered_damping``
Im Z / w (N s/m) is the damping the handle feels at w, and where it is negative the wall
returns energy at that frequency.

With a velocity filter, local damping or an amplifier lag the law is still linear and Z is the
hold times its H(e^{jwT}) (and the amplifier's 1 / (1 + jw tau), which acts on the held force
itself); with a flexible transmission the handle's motion is not what the wall samples, and Z is
not defined here. Only the linear part of the law is described: a one-sided wall, saturation,
quantisation, friction, TDPA and energy bounding are left out (the law is that of the loop's
linear model, :meth:`hapticsim.plants.loop_model.LoopModel.force_response`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hapticsim.loop.coupling import as_gain_arrays
from hapticsim.loop.params import ParameterError, Params
from hapticsim.plants.loop_model import loop_model

__all__ = ["Impedance", "rendered_impedance", "impedance_at"]


@dataclass(frozen=True)
class Impedance:
    """The rendered and the ideal impedance of one gain pair over a frequency grid.

    Attributes
    ----------
    stiffness, damping : float
        k (N/m) and c (N s/m).
    period, delay : float
        T and the delay d T the law applies, s.
    frequency : ndarray
        f, Hz (up to the Nyquist frequency 1 / (2T)).
    rendered, ideal : ndarray of complex
        Z(j 2 pi f) = F / X of the sampled law and k + c j 2 pi f, N/m.
    """

    stiffness: float
    damping: float
    period: float
    delay: float
    frequency: np.ndarray
    rendered: np.ndarray
    ideal: np.ndarray

    @property
    def nyquist(self) -> float:
        """1 / (2T), Hz."""
        return 0.5 / self.period

    @property
    def magnitude(self) -> np.ndarray:
        """|Z|, N/m."""
        return np.abs(self.rendered)

    @property
    def phase(self) -> np.ndarray:
        """arg Z, degrees, unwrapped along the grid."""
        return np.degrees(np.unwrap(np.angle(self.rendered)))

    @property
    def ideal_phase(self) -> np.ndarray:
        """arg (k + c jw), degrees."""
        return np.degrees(np.angle(self.ideal))

    @property
    def rendered_damping(self) -> np.ndarray:
        """Im Z / w, N s/m: the damping the handle feels at each frequency."""
        return self.rendered.imag / (2.0 * np.pi * self.frequency)

    @property
    def active_from(self) -> float | None:
        """The lowest frequency of the grid where the rendered damping is negative (the wall
        returns energy there), Hz; None if nowhere."""
        neg = np.flatnonzero(self.rendered_damping < 0.0)
        return float(self.frequency[neg[0]]) if neg.size else None

    def ideal_up_to(self, tolerance: float = 0.1) -> float | None:
        """The highest frequency of the grid up to which the rendered impedance stays within
        ``tolerance`` of the ideal one, |Z - (k + c jw)| <= tolerance |k + c jw| (magnitude and
        phase together), Hz; None if not even at the lowest frequency."""
        if not tolerance > 0:
            raise ParameterError(f"tolerance must be > 0, got {tolerance!r}")
        off = np.abs(self.rendered - self.ideal) > tolerance * np.abs(self.ideal)
        first = int(np.argmax(off)) if off.any() else off.size
        return float(self.frequency[first - 1]) if first > 0 else None

    def to_dict(self) -> dict:
        """The record as plain numbers: SI units, phases in degrees."""
        return {"stiffness": self.stiffness, "damping": self.damping, "period": self.period,
                "delay": self.delay, "nyquist": self.nyquist,
                "frequency": self.frequency.tolist(), "magnitude": self.magnitude.tolist(),
                "phase_deg": self.phase.tolist(),
                "ideal_magnitude": np.abs(self.ideal).tolist(),
                "ideal_phase_deg": self.ideal_phase.tolist(),
                "rendered_damping": self.rendered_damping.tolist(),
                "active_from": self.active_from,
                "ideal_up_to_10_percent": self.ideal_up_to(0.1)}


def impedance_at(params: Params, stiffness: float, damping: float, omega) -> np.ndarray:
    """Z(jw) = F / X of the sampled, delayed, held law (module docstring), N/m.

    Parameters
    ----------
    params : Params
        Period, delay and velocity estimate of the loop.
    stiffness, damping : float
        k (N/m) and c (N s/m).
    omega : array_like
        Angular frequencies w, rad/s, with 0 < w < pi / T.

    Raises
    ------
    ParameterError
        If a gain is negative or not finite, or a frequency is outside (0, pi / T).
    """
    k, c = as_gain_arrays(stiffness, damping)
    if k.size != 1:
        raise ParameterError("impedance_at takes one gain pair")
    w = np.asarray(omega, dtype=float)
    T = params.period
    if not (np.all(np.isfinite(w)) and np.all(w > 0) and np.all(w < np.pi / T)):
        raise ParameterError(f"frequencies must lie in (0, pi / T) = (0, {np.pi / T:.6g}) "
                             "rad/s: the sampled law aliases above the Nyquist frequency")
    if params.has_transmission:
        raise ParameterError("the rendered impedance is of a handle whose motion the wall "
                             "samples; with a flexible transmission the motor side between "
                             "them is in the loop: leave motor_mass and "
                             "transmission_stiffness out")
    zinv = np.exp(-1j * w * T)
    hold = (1.0 - zinv) / (1j * w * T)
    return hold * loop_model(params).force_response(float(k[0]), float(c[0]), w)


def rendered_impedance(params: Params, stiffness: float, damping: float, *,
                       frequencies=None, points: int = 400) -> Impedance:
    """The rendered impedance of one gain pair beside the ideal spring-damper.

    Parameters
    ----------
    params : Params
    stiffness, damping : float
        k (N/m) and c (N s/m).
    frequencies : array_like, optional
        f, Hz, each in (0, 1 / (2T)); by default ``points`` log-spaced from 1e-3 times the
        Nyquist frequency to just below it.
    points : int
        Grid size of the default frequencies (>= 2).

    Returns
    -------
    Impedance
    """
    if frequencies is None:
        if points < 2:
            raise ParameterError(f"points must be >= 2, got {points}")
        nyq = 0.5 / params.period
        frequencies = np.logspace(np.log10(1e-3 * nyq), np.log10(0.999 * nyq), points)
    f = np.asarray(frequencies, dtype=float)
    w = 2.0 * np.pi * f
    z = impedance_at(params, stiffness, damping, w)
    return Impedance(stiffness=float(stiffness), damping=float(damping), period=params.period,
                     delay=params.delay_samples * params.period, frequency=f, rendered=z,
                     ideal=float(stiffness) + 1j * w * float(damping))
