"""The device models :func:`hapticsim.analysis.identify.identify` fits, simulated exactly at the
log's samples under its held forces: rigid, with Coulomb friction, with a flexible transmission.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from hapticsim.analysis.device_log import DeviceLog
from hapticsim.engines.friction import FrictionPlant
from hapticsim.loop.params import Params
from hapticsim.plants.linear import held_step, linear_device

__all__ = ["simulate_model"]

def _rigid(mass: float, damping: float, x0: float, v0: float, force: np.ndarray,
           period: float) -> np.ndarray:
    """Samples x_0..x_{N-1} of m x'' + b x' = F under the held ``force`` (N,), exact ZOH."""
    ad, bd = held_step(mass, damping, period)
    (ad01, ad11), (bd0, bd1) = ad[:, 1], bd
    # No spring: the velocity's recursion v_{k+1} = ad11 v_k + bd1 F_k does not involve x, and
    # x_{k+1} = x_k + ad01 v_k + bd0 F_k is a running sum; both in C (lfilter, cumsum).
    u = force[:-1]
    v_next = signal.lfilter([bd1], [1.0, -ad11], u, zi=[ad11 * v0])[0]
    v = np.concatenate([[v0], v_next[:-1]])
    return x0 + np.concatenate([[0.0], np.cumsum(ad01 * v + bd0 * u)])


def _friction(mass: float, damping: float, coulomb: float, x0: float, v0: float,
              force: np.ndarray, period: float) -> np.ndarray:
    """Samples x_0..x_{N-1} of m x'' + b x' + f_c sgn(x') = F with stick-slip, exact."""
    params = Params(mass=mass, device_damping=damping, coulomb=coulomb, period=period,
                    uncertainty=0.0, initial_position=x0)
    plant = FrictionPlant(params, 1, velocity=v0)        # a log may begin in motion
    xp, _ = plant.advance(np.zeros((force.size, 1)), force, np.ones(1, dtype=bool))
    return xp[1:, 0]


def _transmission(motor_mass, motor_damping, stiffness, tdamping, mass, damping, x0, v0,
                  force, period) -> np.ndarray:
    """Motor-side samples of the flexible device under the held motor force, exact ZOH
    (:func:`hapticsim.plants.linear.linear_device`), from rest deflection-free at (x0, v0)."""
    params = Params(mass=mass, device_damping=damping, motor_mass=motor_mass,
                    motor_damping=motor_damping, transmission_stiffness=stiffness,
                    transmission_damping=tdamping, period=period, uncertainty=0.0)
    plant = linear_device(params)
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
