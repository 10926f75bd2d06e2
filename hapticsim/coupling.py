"""The haptic interface controller: the sampled, delayed, held spring-damper coupling.

This is the only implementation of the coupling law; every sampled engine (MuJoCo and the exact
discrete model) calls :meth:`Coupling.step` once per sample period, so the engines differ only in
how they integrate the plant between samples. The law follows SPEC.md ("The loop"):

- at t_k = k T read x_k, quantised to the resolution q when q > 0;
- velocity estimate v_k = (x_k - x_{k-1}) / T with x_{-1} = x_0 (or the ideal measured velocity);
- command u_k = k (x_k - x_w) + c v_k, eq. (2) read as a spring plus a damper acting on the
  device (C(s) = c + k/s on velocity); for the one-sided wall u_k = max(0, ...) while
  x_k > x_w and 0 otherwise;
- saturation |u_k| <= F_max when a force limit is set;
- delay and hold: the force applied over [t_k, t_{k+1}) is F_f = u_{k-d}, with u_j = 0 for j < 0.

Everything is batched: ``stiffness`` and ``damping`` are arrays of B gain pairs, and each call
advances all B loops by one sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import ParameterError, Params

__all__ = ["Coupling", "Sample", "as_gain_arrays"]


def as_gain_arrays(stiffness, damping) -> tuple[np.ndarray, np.ndarray]:
    """Validate a batch of gains and return them as two float arrays of shape (B,).

    Parameters
    ----------
    stiffness, damping : float or array_like
        k in N/m and c in N s/m; scalars broadcast against arrays.

    Raises
    ------
    ParameterError
        If a gain is not finite or is negative, or the shapes do not broadcast to one axis.
    """
    try:
        k, c = np.broadcast_arrays(np.atleast_1d(np.asarray(stiffness, dtype=float)),
                                   np.atleast_1d(np.asarray(damping, dtype=float)))
    except ValueError:
        raise ParameterError("stiffness and damping must broadcast to one batch shape") from None
    if k.ndim != 1:
        raise ParameterError(f"stiffness and damping must be scalars or 1-D, got shape {k.shape}")
    for name, arr in (("stiffness", k), ("damping", c)):
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"{name} must be finite, got {arr[~np.isfinite(arr)][0]!r}")
        if np.any(arr < 0):
            raise ParameterError(f"{name} must be >= 0, got {arr[arr < 0][0]!r}")
    return k.copy(), c.copy()


@dataclass(frozen=True)
class Sample:
    """What the controller did at one sample instant, for each of the B loops.

    Attributes
    ----------
    position : ndarray
        The sampled (and quantised) position x_k, m.
    velocity : ndarray
        The velocity estimate v_k, m/s.
    command : ndarray
        u_k, N (after saturation).
    force : ndarray
        F_f = u_{k-d}, N, applied over [t_k, t_{k+1}).
    """

    position: np.ndarray
    velocity: np.ndarray
    command: np.ndarray
    force: np.ndarray


class Coupling:
    """Sampled, delayed, zero-order-held spring-damper coupling for a batch of gain pairs.

    Parameters
    ----------
    params : Params
        The loop: period, delay, velocity estimate, quantisation, force limit, wall mode.
    stiffness, damping : float or array_like
        k (N/m) and c (N s/m) of each of the B loops.
    """

    def __init__(self, params: Params, stiffness, damping):
        self.params = params
        self.stiffness, self.damping = as_gain_arrays(stiffness, damping)
        self.batch_size = self.stiffness.size
        self.delay_samples = params.delay_samples
        self.reset()

    def reset(self) -> None:
        """Forget the past: no previous sample, and u_j = 0 in the whole delay line."""
        self._previous = None
        # Ring buffer of the last d + 1 commands: slot k % (d + 1) holds u_k.
        self._line = np.zeros((self.delay_samples + 1, self.batch_size))
        self._k = 0

    def _measure(self, x: np.ndarray) -> np.ndarray:
        q = self.params.quantization
        return q * np.round(x / q) if q > 0 else x

    def step(self, position, velocity=None) -> Sample:
        """Advance every loop by one sample.

        Parameters
        ----------
        position : array_like, shape (B,)
            The device positions x(t_k), m.
        velocity : array_like, shape (B,), optional
            The true velocities at t_k, m/s; required when ``params.velocity == "true"``.

        Returns
        -------
        Sample
            The sampled position, velocity estimate, command u_k and the force F_f to hold over
            [t_k, t_{k+1}).
        """
        p = self.params
        x = self._measure(np.asarray(position, dtype=float))
        if p.velocity == "true":
            if velocity is None:
                raise ValueError("velocity is required when params.velocity is 'true'")
            v = np.asarray(velocity, dtype=float)
        else:
            previous = x if self._previous is None else self._previous  # x_{-1} = x_0
            v = (x - previous) / p.period
        self._previous = x

        # Eq. (2) as a spring-damper acting on the device position (SPEC.md).
        stretch = x - p.wall_position
        u = self.stiffness * stretch + self.damping * v
        if p.wall == "one-sided":
            u = np.where(stretch > 0.0, np.maximum(u, 0.0), 0.0)
        if p.force_limit is not None:
            u = np.clip(u, -p.force_limit, p.force_limit)

        n = self.delay_samples + 1
        self._line[self._k % n] = u
        # u_{k-d} sits d slots back; it is still a zero from reset() while k < d.
        force = self._line[(self._k - self.delay_samples) % n].copy()
        self._k += 1
        return Sample(position=x, velocity=v, command=u, force=force)
