"""The haptic interface controller: the sampled, delayed, held spring-damper coupling.

This is the only implementation of the coupling law; every sampled engine (MuJoCo and the exact
discrete model) calls it, so the engines differ only in how they integrate the plant between
samples. The law follows SPEC.md ("The loop"):

- at t_k = k T read x_k, quantised to the resolution q when q > 0;
- velocity estimate v_k = (x_k - x_{k-1}) / T with x_{-1} = x_0 (or the ideal measured velocity);
- command u_k = k (x_k - x_w) + c v_k, eq. (2) read as a spring plus a damper acting on the
  device (C(s) = c + k/s on velocity); for the one-sided wall u_k = max(0, ...) while
  x_k > x_w and 0 otherwise;
- saturation |u_k| <= F_max when a force limit is set;
- delay and hold: the force applied over [t_k, t_{k+1}) is F_f = u_{k-d}, with u_j = 0 for j < 0.

Everything is batched over B gain pairs, and the controller takes samples in blocks: because the
force over [t_k, t_{k+1}) is u_{k-d}, the next d held forces are known before the plant reaches
them (:meth:`Coupling.forces`), so an engine can integrate d periods at a time and hand the d new
samples to :meth:`Coupling.observe` afterwards. With d = 0 the block is one sample, observed first.
"""

from __future__ import annotations

from typing import NamedTuple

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
    k = np.atleast_1d(np.asarray(stiffness, dtype=float))
    c = np.atleast_1d(np.asarray(damping, dtype=float))
    if k.shape != c.shape:
        try:
            k, c = np.broadcast_arrays(k, c)
        except ValueError:
            raise ParameterError("stiffness and damping must broadcast to one batch shape") from None
    if k.ndim != 1:
        raise ParameterError(f"stiffness and damping must be scalars or 1-D, got shape {k.shape}")
    # One quick test for the usual case (NaN fails >= 0; +inf shows in the sum), then the
    # message that names the culprit.
    if not ((k >= 0).all() and (c >= 0).all() and np.isfinite(k + c).all()):
        for name, arr in (("stiffness", k), ("damping", c)):
            if not np.isfinite(arr).all():
                raise ParameterError(f"{name} must be finite, got {arr[~np.isfinite(arr)][0]!r}")
            if (arr < 0).any():
                raise ParameterError(f"{name} must be >= 0, got {arr[arr < 0][0]!r}")
    return k.copy(), c.copy()


class Sample(NamedTuple):
    """What the controller did over a block of n samples, for each of the B loops.

    Attributes
    ----------
    position : ndarray, shape (B, n)
        The sampled (and quantised) positions x_k, m.
    command : ndarray, shape (B, n)
        u_k, N (after saturation).
    """

    position: np.ndarray
    command: np.ndarray


class Coupling:
    """Sampled, delayed, zero-order-held spring-damper coupling for a batch of gain pairs.

    Parameters
    ----------
    params : Params
        The loop: period, delay, velocity estimate, quantisation, force limit, wall mode.
    stiffness, damping : float or array_like
        k (N/m) and c (N s/m) of each of the B loops.
    samples : int
        How many samples the run will take (the length of the command history).
    """

    def __init__(self, params: Params, stiffness, damping, *, samples: int):
        self.params = params
        self.stiffness, self.damping = as_gain_arrays(stiffness, damping)
        self.batch_size = self.stiffness.size
        self.delay_samples = params.delay_samples
        self._u = np.zeros((self.batch_size, int(samples)))  # u_0 .. u_{N-1}
        self._k, self._c = self.stiffness[:, None], self.damping[:, None]
        self._c_over_t = self._c / params.period
        self._seen = 0                                         # samples observed so far
        self._previous = None                                  # x_{k-1} of the next sample

    @property
    def commands(self) -> np.ndarray:
        """u_0 .. u_{N-1} of every loop, shape (B, N) (zeros for samples not yet observed)."""
        return self._u

    def forces(self, start: int, count: int) -> np.ndarray:
        """F_f held over samples start .. start + count - 1: u_{k-d}, zero before u_0.

        Raises
        ------
        ValueError
            If a needed command has not been computed yet (count > d ahead of the samples seen).
        """
        first = start - self.delay_samples
        last = first + count            # exclusive
        if last > self._seen:
            raise ValueError(f"forces up to sample {start + count - 1} need u_{last - 1}, but only "
                             f"{self._seen} samples have been observed")
        if first >= 0:
            return self._u[:, first:last]   # a view: those commands never change again
        out = np.zeros((self.batch_size, count))
        if last > 0:
            out[:, -first:] = self._u[:, :last]
        return out

    def observe(self, position, velocity=None) -> Sample:
        """Take the next block of samples and compute their commands.

        Parameters
        ----------
        position : array_like, shape (B, n)
            The device positions x(t_k) of the next n samples, m.
        velocity : array_like, shape (B, n), optional
            True velocities at those instants, m/s; required when ``params.velocity == "true"``.
        """
        p = self.params
        x = np.asarray(position, dtype=float)
        n = x.shape[1]
        if p.quantization > 0:
            x = p.quantization * np.round(x / p.quantization)
        if p.velocity == "true":
            if velocity is None:
                raise ValueError("velocity is required when params.velocity is 'true'")
            damper = self._c * np.asarray(velocity, dtype=float)
        else:
            # c v_k = (c / T) (x_k - x_{k-1}), with x_{-1} = x_0 at the very first sample.
            dx = np.empty_like(x)
            np.subtract(x[:, 1:], x[:, :-1], out=dx[:, 1:])
            if self._previous is None:
                dx[:, 0] = 0.0
            else:
                np.subtract(x[:, 0], self._previous, out=dx[:, 0])
            damper = np.multiply(self._c_over_t, dx, out=dx)
        self._previous = x[:, -1]  # the engines hand over fresh arrays: a view is safe

        # Eq. (2) as a spring-damper acting on the device position (SPEC.md), computed straight
        # into the command history.
        stretch = x - p.wall_position if p.wall_position else x
        u = self._u[:, self._seen:self._seen + n]
        np.multiply(self._k, stretch, out=u)
        u += damper
        if p.wall == "one-sided":
            u[...] = np.where(stretch > 0.0, np.maximum(u, 0.0), 0.0)
        if p.force_limit is not None:
            np.clip(u, -p.force_limit, p.force_limit, out=u)
        self._seen += n
        return Sample(position=x, command=u)

    def velocity_estimates(self, positions: np.ndarray) -> np.ndarray:
        """The backward-difference estimates v_k of a whole run of true positions (B, N)."""
        p = self.params
        x = positions
        if p.quantization > 0:
            x = p.quantization * np.round(x / p.quantization)
        v = np.zeros_like(x)
        np.subtract(x[:, 1:], x[:, :-1], out=v[:, 1:])
        return v / p.period
