"""How the tuners see the gains: genes on the unit square and the (k, c) they stand for.

A gain box [k_lo, k_hi] x [c_lo, c_hi] is searched through one of two encodings:

- ``corner`` (the default): genes (log10 c, log10 (k/c)), each scaled to [0, 1]. c is the
  damper's gain and k/c the coupling's corner frequency in 1/s, the zero of
  C(s) = c (s + k/c) / s: Ziegler-Nichols' own parametrisation of a PI controller (K_p = c,
  1/T_i = k/c). Where that zero sits relative to the device's mechanical pole decides the
  transient: with the zero on the pole (k/c = b_D/m_D) the loop is first order, so the
  transparency metrics of a step have a valley that is narrow in k/c and long in c. This
  encoding lays the valley along an axis and gives every decade of stiffness and damping the
  same room. Logarithms need positive ends: a lower bound of 0 becomes :data:`K_DECADES` (k) or
  :data:`C_DECADES` (c) decades below the upper one (:attr:`Encoding.k_floor`,
  :attr:`Encoding.c_floor`). The stiffness bounds cut the gene square diagonally; a gene whose
  k = c (k/c) falls outside [k_floor, k_hi] decodes to the nearest stiffness bound at its c. The
  square thus maps onto the whole box, its edges included (an optimum on a stiffness bound is
  reached from both sides), and the objective stays continuous on the square.
- ``linear``: genes (k, c) scaled to [0, 1], the paper's reading (Table 3 bounds K and B).

Every gene in [0, 1]^2 decodes to finite, non-negative gains, so an optimiser can work on the
square alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hapticsim.tuning.result import SearchBounds

from hapticsim.loop.params import ParameterError

__all__ = ["Encoding", "ENCODINGS", "K_DECADES", "C_DECADES"]

ENCODINGS = ("corner", "linear")
#: Decades of stiffness below k_hi that the ``corner`` encoding reaches when k_lo is 0.
K_DECADES = 6.0
#: Decades of damping below c_hi that the ``corner`` encoding reaches when c_lo is 0.
C_DECADES = 4.0


@dataclass(frozen=True)
class Encoding:
    """Genes on [0, 1]^2 for the gains in ``bounds`` (stiffness first, N/m; damping, N s/m).

    Parameters
    ----------
    bounds : SearchBounds
        The gain box.
    kind : {"corner", "linear"}
    """

    bounds: SearchBounds
    kind: str = "corner"

    def __post_init__(self):
        if self.kind not in ENCODINGS:
            raise ParameterError(f"encoding must be one of {', '.join(ENCODINGS)}; "
                                 f"got {self.kind!r}")
        if self.bounds.dim != 2:
            raise ParameterError(f"an encoding needs the 2 gain bounds, got {self.bounds.dim}")

    @property
    def k_floor(self) -> float:
        """Smallest stiffness the genes reach, N/m."""
        k_lo, k_hi = self.bounds.lower[0], self.bounds.upper[0]
        return float(k_lo) if self.kind == "linear" else float(max(k_lo, k_hi * 10 ** -K_DECADES))

    @property
    def c_floor(self) -> float:
        """Smallest damping the genes reach, N s/m."""
        c_lo, c_hi = self.bounds.lower[1], self.bounds.upper[1]
        return float(c_lo) if self.kind == "linear" else float(max(c_lo, c_hi * 10 ** -C_DECADES))

    def _ranges(self) -> np.ndarray:
        """[[g_lo, g_hi], ...] of the raw genes before scaling."""
        k_hi, c_hi = self.bounds.upper
        if self.kind == "linear":
            return np.column_stack([self.bounds.lower, self.bounds.upper])
        lc = (np.log10(self.c_floor), np.log10(c_hi))
        return np.array([lc, (np.log10(self.k_floor) - lc[1], np.log10(k_hi) - lc[0])])

    def decode(self, genes) -> np.ndarray:
        """(k, c) of each gene row, shape (n, 2)."""
        u = np.atleast_2d(np.asarray(genes, dtype=float))
        r = self._ranges()
        g = r[:, 0] + u * (r[:, 1] - r[:, 0])
        if self.kind == "linear":
            return g
        c = 10.0 ** g[:, 0]
        k = np.clip(c * 10.0 ** g[:, 1], self.k_floor, self.bounds.upper[0])
        return np.column_stack([k, c])

    def clipped(self, genes) -> np.ndarray:
        """True for each gene row whose stiffness :meth:`decode` moves onto a stiffness bound
        (``corner`` only: the parts of the square beyond the bounds' diagonals)."""
        u = np.atleast_2d(np.asarray(genes, dtype=float))
        if self.kind == "linear":
            return np.zeros(u.shape[0], dtype=bool)
        r = self._ranges()
        g = r[:, 0] + u * (r[:, 1] - r[:, 0])
        log_k = g[:, 0] + g[:, 1]
        return (log_k < np.log10(self.k_floor)) | (log_k > np.log10(self.bounds.upper[0]))

    def encode(self, gains) -> np.ndarray:
        """Genes of each (k, c) row (the inverse of :meth:`decode`; k, c > 0 for ``corner``)."""
        x = np.atleast_2d(np.asarray(gains, dtype=float))
        r = self._ranges()
        if self.kind == "linear":
            g = x
        else:
            with np.errstate(divide="ignore"):
                g = np.column_stack([np.log10(x[:, 1]), np.log10(x[:, 0] / x[:, 1])])
        return (g - r[:, 0]) / (r[:, 1] - r[:, 0])

    def to_dict(self) -> dict:
        r = self._ranges()
        names = ("stiffness", "damping") if self.kind == "linear" else ("log10_damping",
                                                                        "log10_corner")
        return {"kind": self.kind, "k_floor": self.k_floor, "c_floor": self.c_floor,
                "genes": {n: [float(lo), float(hi)] for n, (lo, hi) in zip(names, r)}}
