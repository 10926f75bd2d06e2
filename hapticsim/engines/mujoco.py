"""The MuJoCo engine: a full rollout of the MJCF slider, the coupling closed at every sample.

At each sample instant t_k the engine reads the handle's position and velocity from MuJoCo (by
joint name), calls :meth:`hapticsim.coupling.Coupling.step` (the controller callback), writes the
held force F_f to the actuator ``coupling`` and the user's force to ``hand``, and steps MuJoCo over
one period. MuJoCo integrates eq. (1) itself: the body mass is m_D and the joint damping b_D.

Integrator choice (measured, see the README): within one period the force is constant and the
plant's only time constant is m_D / b_D (0.45 s for Table 1), so RK4 at timestep T gives the exact
ZOH solution to round-off (relative error ~1e-13 against :mod:`hapticsim.engines.discrete`).
MuJoCo's first-order integrators (Euler, implicitfast) are cheaper per step (about a third) but
their position error is O(h): reaching 1e-6 would take thousands of substeps per period. One RK4
step per sample is therefore the cheapest setting that meets 1e-6.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..coupling import Coupling
from ..model import ModelIndex, load_model
from ..params import ParameterError, Params
from ..trajectory import Bounds, Trajectory
from .sampled import run_sampled

__all__ = ["MujocoPlant", "simulate"]


class MujocoPlant:
    """B MuJoCo instances of the slider (one model, one MjData per gain pair)."""

    def __init__(self, params: Params, batch_size: int, *, substeps: int = 1,
                 model: mujoco.MjModel | None = None):
        self.model = load_model(params, substeps=substeps) if model is None else model
        self.index = ModelIndex.of(self.model)
        self._substeps = int(substeps)
        self._data = []
        for _ in range(batch_size):
            d = mujoco.MjData(self.model)
            d.qpos[self.index.qpos] = params.initial_position
            mujoco.mj_forward(self.model, d)
            self._data.append(d)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        i = self.index
        x = np.fromiter((d.qpos[i.qpos] for d in self._data), float, len(self._data))
        v = np.fromiter((d.qvel[i.qvel] for d in self._data), float, len(self._data))
        return x, v

    def advance(self, coupling_force: np.ndarray, hand_force: float,
                active: np.ndarray) -> None:
        i, m, n = self.index, self.model, self._substeps
        for d, f, on in zip(self._data, coupling_force, active):
            if on:
                d.ctrl[i.hand] = hand_force
                d.ctrl[i.coupling] = f  # gear -1 in the MJCF: F_f pushes out of the wall
                mujoco.mj_step(m, d, nstep=n)


#: MuJoCo resets any state whose entries pass 1e10 (mjMAXVAL); divergence must be caught first.
MAX_POSITION_BOUND = 1e5
MAX_FORCE_BOUND = 1e9


def simulate(params: Params, stiffness, damping, *, duration: float, bounds: Bounds,
             substeps: int = 1, progress=None) -> Trajectory:
    """Simulate B gain pairs on MuJoCo; see :func:`hapticsim.simulate`.

    Raises
    ------
    ParameterError
        If a divergence bound is so wide that MuJoCo would reset a growing run before the bound
        caught it (position bound > 1e5 m or force bound > 1e9 N).
    """
    if bounds.position > MAX_POSITION_BOUND or bounds.force > MAX_FORCE_BOUND:
        raise ParameterError(
            f"divergence bounds on the mujoco engine must be at most {MAX_POSITION_BOUND:g} m and "
            f"{MAX_FORCE_BOUND:g} N (MuJoCo resets states past 1e10); got {bounds.position:g} m, "
            f"{bounds.force:g} N"
        )
    coupling = Coupling(params, stiffness, damping)
    plant = MujocoPlant(params, coupling.batch_size, substeps=substeps)
    return run_sampled("mujoco", params, coupling, plant, duration=duration, bounds=bounds,
                       progress=progress)
