"""Coulomb friction on MuJoCo, integrated stretch by stretch between its stick and slip events.

MuJoCo's own dry friction (a joint's ``frictionloss``) is a soft constraint: below a velocity
band it is viscous, and a stick or a slip can begin only at a time step. Where the tuner looks,
at high coupling damping, the device stops and restarts nearly every sample, and each of those
events is then placed up to a step late; the error does not fall below a few per cent of ITAE
even at 100 RK4 steps per period (``hapticsim bench`` measures it). So the engine treats the
events itself, as the exact reference of :mod:`hapticsim.engines.friction` does, and MuJoCo
integrates the smooth motion between them:

- Within a period the applied force A = F_h - F_f is constant, and on a stretch of fixed sliding
  direction s the friction force is the constant -s f_c. MuJoCo integrates the device under it
  (the force enters as the joint's applied generalized force ``qfrc_applied``, beside the
  actuators ``hand`` and ``coupling``), RK4 at one step per stretch unless more are needed
  (:func:`stretch_substeps`), which is exact to round-off for a smooth stretch.
- The stretch ends at the period's end or at the instant the velocity reaches zero, whichever
  comes first; that instant is the closed form of the linear stretch (m x'' + b x' = A - s f_c
  with the compiled model's mass and damping), and each run is rolled out by its own stretch
  length (a copy of the compiled model per run, its timestep set per stretch).
- At a velocity zero the device sticks for the rest of the period when |A| <= f_c (it is not
  integrated: its state is exactly still), else MuJoCo integrates the rest of the period sliding
  the other way. At rest it breaks away at a sample when |A| > f_c.

A period is thus at most two MuJoCo steps per run, and a stuck period none; each run's numbers do
not depend on the batch it shares (every run is its own rollout).
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from hapticsim.engines.friction import friction_period
from hapticsim.engines.model_cache import PerThread
from hapticsim.loop.params import Params

__all__ = ["EventFrictionPlant", "stretch_substeps", "RK4_STEP"]

#: Largest RK4 step as a fraction of the device's time constant m / b: the local error of RK4 on
#: an exponential is about (h b / m)^5 / 120, below 1e-12 of the motion at this fraction.
RK4_STEP = 0.01
_CONTROL = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED


_COPIES = PerThread()


def _model_copies(model: mujoco.MjModel, n: int) -> list:
    """``n`` copies of ``model`` whose timesteps a run may set, kept per calling thread (the
    timestep is set before every rollout, so reusing them is safe within a thread)."""
    copies = _COPIES.get(model, None, list)
    while len(copies) < n:
        copies.append(copy.copy(model))
    return copies[:n]


def stretch_substeps(params: Params) -> int:
    """RK4 steps per stretch of at most one period: 1 unless the period exceeds
    :data:`RK4_STEP` time constants m / b of the device."""
    b, m = params.plant_damping, params.plant_mass
    if b <= 0.0:
        return 1
    return max(1, int(np.ceil(params.period * b / (m * RK4_STEP) - 1e-9)))


class EventFrictionPlant:
    """The MuJoCo slider with Coulomb friction, advanced between its stick and slip events.

    Built on a :class:`hapticsim.engines.mujoco.MujocoPlant` (``base``), whose compiled model,
    full-physics states and rollout runner it drives through the base's public hand-offs
    (``sample``, ``roll_each``, ``stop``, ``begin_block``, ``end_block``); the stick-or-slide
    decision is :func:`hapticsim.engines.friction.friction_period`'s. See the module docstring.
    """

    def __init__(self, params: Params, base, *, substeps: int | None = None):
        self._base = base
        self.model = base.model
        self.index = base.index
        self._fc = float(params.coulomb)
        self._h = float(params.period)
        # The device as MuJoCo will integrate it: the compiled mass and damping.
        self._m = base.index.mass(base.model)
        self._b = base.index.damping(base.model)
        self._sub = stretch_substeps(params) if substeps is None else int(substeps)
        self._models = _model_copies(base.model, base.batch_size)
        self._nu, self._nv = base.model.nu, base.model.nv
        self._dof = base.index.qvel
        #: Largest |v| MuJoCo reached at a located velocity zero, relative to the stretch's
        #: starting |v| or f_c T / m, whichever is larger (the event is then set exactly to
        #: rest); round-off when the stretch is integrated exactly.
        self.event_residual = 0.0
        self.events = 0

    def close(self) -> None:
        self._base.close()

    def state(self):
        return self._base.state()

    def _stretch(self, rows, duration, drive: float, coupling, friction) -> None:
        """Roll out the runs ``rows`` by their own ``duration`` (s) under constant actuator
        inputs (the user's ``drive``, N, and the held ``coupling`` forces) and the friction
        force ``friction`` (N, on the joint)."""
        sub = self._sub
        ctrl = np.zeros((rows.size, sub, self._nu + self._nv))
        ctrl[:, :, self.index.hand] = drive
        ctrl[:, :, self.index.coupling] = coupling[:, None]           # gear -1
        ctrl[:, :, self._nu + self._dof] = friction[:, None]
        models = [self._models[i] for i in rows]
        for mod, t in zip(models, (duration / sub).tolist()):
            mod.opt.timestep = t
        self._base.roll_each(rows, models, ctrl, control_spec=_CONTROL)

    def _period(self, applied, coupling, drive: float, active) -> None:
        """Advance the active runs by one period under the held force ``applied`` = drive -
        coupling (B,)."""
        base, fc, h = self._base, self._fc, self._h
        v = base.sample()[1].copy()

        def slide(rows, duration, s):
            self._stretch(rows, duration, drive, coupling[rows], -s * fc)

        def rest(at):
            # Relative to the stretch's starting speed, or to what friction changes the speed
            # by in a period where that is larger (a stretch that starts at round-off speed).
            scale = np.maximum(np.abs(v[at]), fc * h / self._m)
            resid = np.abs(base.sample()[1][at]) / scale
            self.event_residual = max(self.event_residual, float(np.nanmax(resid)))
            self.events += at.size
            base.stop(at)                                # the event: the device is at rest

        friction_period(self._m, self._b, fc, h, v, applied, active, slide=slide, rest=rest)

    def advance(self, forces: np.ndarray, drive: np.ndarray, active: np.ndarray):
        base = self._base
        m = forces.shape[0]
        xp, vs = base.begin_block(m)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for j in range(m):
                xp[j + 1], vs[j] = base.sample()
                self._period(drive[j] - forces[j], forces[j], float(drive[j]), active)
        return base.end_block(xp, vs)
