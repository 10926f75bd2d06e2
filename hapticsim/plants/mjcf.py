"""Load the MJCF scenario and apply a parameter set to the compiled model.

The model file is read through ``importlib.resources`` from the installed ``hapticsim.models``
package (the repository's top-level ``models/`` folder, mapped in ``pyproject.toml``), so it is
found from an editable install and from a built wheel alike. Python refers to the model's
elements by name only; :class:`ModelIndex` resolves those names once.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import mujoco
import numpy as np

from hapticsim.loop.params import ParameterError, Params
from hapticsim.plants import mujoco_warnings

mujoco_warnings.route()

__all__ = ["SLIDER", "model_path", "load_spec", "load_model", "ModelIndex",
           "FRICTION_DAMPING_STEPS", "FRICTION_SOLIMP", "NOSLIP_ITERATIONS", "FRICTION_FORMS"]

#: The 1-DOF slider against a wall.
SLIDER = "haptic_slider.xml"

#: Coulomb friction on MuJoCo has two forms (docs/loop.md, "Coulomb friction"). ``events``, the
#: default: the joint carries no friction of its own and the engine applies -s f_c between the
#: stick and slip events it locates (:mod:`hapticsim.engines.mujoco_friction`). ``constraint``:
#: MuJoCo's own dry friction (``frictionloss`` = f_c), a friction-loss constraint, kept to
#: measure against (``hapticsim bench``). MuJoCo's soft constraint makes that friction force
#: viscous, b_ref |v| m, below the velocity where that reaches f_c, and in sliding it is exactly
#: f_c. The reference damping b_ref is set from the timestep h as FRICTION_DAMPING_STEPS / h (a
#: direct coefficient: MuJoCo's negative ``solref``; the stiffness entry has no effect on a
#: friction row): as large as RK4 integrates without chatter (|b_ref h| below RK4's real
#: stability bound 2.78; past ~2.7 the stages alternate the friction's sign and a stuck device
#: creeps). The noslip post-processor, which solves the friction rows without softness, holds a
#: device stuck below breakaway exactly still; a stick or slip still begins only at a step.
FRICTION_FORMS = ("events", "constraint")
FRICTION_DAMPING_STEPS = 2.4
FRICTION_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
NOSLIP_ITERATIONS = 20

_HANDLE, _JOINT, _WALL = "handle", "slider", "wall"
_HAND_ACTUATOR, _COUPLING_ACTUATOR = "hand", "coupling"


def model_path(name: str = SLIDER) -> str:
    """Filesystem path of a scenario file shipped in ``hapticsim.models``."""
    ref = resources.files("hapticsim.models").joinpath(name)
    if not ref.is_file():
        raise FileNotFoundError(f"no scenario model {name!r} in hapticsim.models")
    return str(ref)


def load_spec(params: Params, *, name: str = SLIDER, substeps: int = 1,
              friction: str = "events") -> mujoco.MjSpec:
    """The scenario's MjSpec with ``params`` applied (before compiling).

    Sets the handle's mass to m_D = m (1 + psi Delta) and the joint damping to
    b_D = b (1 + Omega Delta) (eqs. 1 and 4), plus the hand's mass, damping and spring when a hand
    model is set, the timestep to T / substeps, and moves the drawn wall to x_w. With Coulomb
    friction (``params.coulomb > 0``) and ``friction="constraint"`` it sets the joint's
    ``frictionloss`` to f_c with the solver settings :data:`FRICTION_DAMPING_STEPS`,
    :data:`FRICTION_SOLIMP` and :data:`NOSLIP_ITERATIONS`, and enables the constraint stage the
    scene otherwise skips; with ``friction="events"`` (default) the joint has no friction of its
    own (the engine applies it, :mod:`hapticsim.engines.mujoco_friction`).
    """
    if int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps must be a whole number >= 1, got {substeps!r}")
    if friction not in FRICTION_FORMS:
        raise ParameterError(f"friction must be one of {', '.join(FRICTION_FORMS)}; "
                             f"got {friction!r}")
    spec = mujoco.MjSpec.from_file(model_path(name))
    spec.body(_HANDLE).mass = params.plant_mass
    damping = np.zeros(3)
    damping[0] = params.plant_damping  # MuJoCo 4 takes a 3-vector; its first entry is linear
    joint = spec.joint(_JOINT)
    joint.damping = damping
    if params.hand_stiffness:
        stiffness = np.zeros(3)
        stiffness[0] = params.hand_stiffness
        joint.stiffness = stiffness    # the hand's spring, rest at x = 0 (see hand_bias)
        joint.springref = 0.0
    if params.has_friction and friction == "constraint":
        joint.frictionloss = params.coulomb
        joint.solref_friction = (-1.0, -FRICTION_DAMPING_STEPS * substeps / params.period)
        joint.solimp_friction = FRICTION_SOLIMP
        spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        spec.option.noslip_iterations = NOSLIP_ITERATIONS
        spec.option.noslip_tolerance = 1e-12
    spec.option.timestep = params.period / substeps
    spec.body(_WALL).pos = [params.wall_position, 0.0, 0.0]
    return spec


def load_model(params: Params, *, name: str = SLIDER, substeps: int = 1,
               friction: str = "events") -> mujoco.MjModel:
    """Compile the scenario with ``params`` applied; see :func:`load_spec`."""
    return load_spec(params, name=name, substeps=substeps, friction=friction).compile()


@dataclass(frozen=True)
class ModelIndex:
    """Addresses of the named elements the engines read and write, resolved once per model."""

    qpos: int
    qvel: int
    hand: int
    coupling: int
    handle_body: int

    @classmethod
    def of(cls, model: mujoco.MjModel) -> "ModelIndex":
        joint = model.joint(_JOINT)
        return cls(
            qpos=int(joint.qposadr[0]),
            qvel=int(joint.dofadr[0]),
            hand=int(model.actuator(_HAND_ACTUATOR).id),
            coupling=int(model.actuator(_COUPLING_ACTUATOR).id),
            handle_body=int(model.body(_HANDLE).id),
        )

    def mass(self, model: mujoco.MjModel) -> float:
        """The compiled handle mass, kg."""
        return float(model.body_mass[self.handle_body])

    def damping(self, model: mujoco.MjModel) -> float:
        """The compiled joint damping, N s/m."""
        return float(model.dof_damping[self.qvel])
