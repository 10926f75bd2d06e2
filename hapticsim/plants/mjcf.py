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

__all__ = ["SLIDER", "FLEXIBLE", "scenario", "model_path", "load_spec", "load_model",
           "ModelIndex", "amplifier_time_constant", "model_key",
           "FRICTION_DAMPING_STEPS", "FRICTION_SOLIMP", "NOSLIP_ITERATIONS", "FRICTION_FORMS"]

#: The 1-DOF slider against a wall.
SLIDER = "haptic_slider.xml"
#: The slider with a flexible transmission: the motor side and the handle joined by a spring.
FLEXIBLE = "haptic_slider_flexible.xml"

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
_MOTOR, _MOTOR_JOINT, _TENDON = "motor", "motor_slider", "transmission"
_HAND_ACTUATOR, _COUPLING_ACTUATOR = "hand", "coupling"


def scenario(params: Params) -> str:
    """The scenario file of ``params``: :data:`FLEXIBLE` with a transmission, else
    :data:`SLIDER`."""
    return FLEXIBLE if params.has_transmission else SLIDER


def amplifier_time_constant(params: Params) -> float | None:
    """tau = 1 / (2 pi f_a) of the amplifier's lag, s; None for an ideal amplifier."""
    if not params.has_amplifier:
        return None
    return 1.0 / (2.0 * np.pi * params.amplifier_bandwidth)


def _linear(value: float) -> np.ndarray:
    """A MuJoCo 4 damping or stiffness 3-vector whose first (linear) entry is ``value``."""
    out = np.zeros(3)
    out[0] = value
    return out


def model_path(name: str = SLIDER) -> str:
    """Filesystem path of a scenario file shipped in ``hapticsim.models``."""
    ref = resources.files("hapticsim.models").joinpath(name)
    if not ref.is_file():
        raise FileNotFoundError(f"no scenario model {name!r} in hapticsim.models")
    return str(ref)


def load_spec(params: Params, *, name: str | None = None, substeps: int = 1,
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

    ``name`` None takes :func:`scenario` of ``params``. On :data:`FLEXIBLE` it also sets the
    motor's mass m_m and joint damping b_m and the tendon ``transmission``'s stiffness k_t and
    damping b_t (rest length 0). With an amplifier lag (``params.amplifier_bandwidth``) the
    actuator ``coupling`` gets first-order activation dynamics, F' = (u - F) / tau with
    tau = 1 / (2 pi f_a): MuJoCo's ``filter`` type, whose activation F (zero at the start) is the
    force the motor applies.
    """
    if int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps must be a whole number >= 1, got {substeps!r}")
    if friction not in FRICTION_FORMS:
        raise ParameterError(f"friction must be one of {', '.join(FRICTION_FORMS)}; "
                             f"got {friction!r}")
    mujoco_warnings.route()
    name = scenario(params) if name is None else name
    flexible = name == FLEXIBLE
    if flexible != params.has_transmission:
        raise ParameterError(f"scenario {name} needs a parameter set "
                             f"{'with' if flexible else 'without'} a flexible transmission "
                             f"(motor_mass and transmission_stiffness)")
    spec = mujoco.MjSpec.from_file(model_path(name))
    spec.body(_HANDLE).mass = params.plant_mass
    joint = spec.joint(_JOINT)
    # MuJoCo 4 takes damping and stiffness as 3-vectors; the first entry is the linear one.
    joint.damping = _linear(params.plant_damping)
    if params.hand_stiffness:
        joint.stiffness = _linear(params.hand_stiffness)  # the hand's spring, rest at x = 0
        joint.springref = 0.0
    if flexible:
        spec.body(_MOTOR).mass = params.motor_mass
        spec.joint(_MOTOR_JOINT).damping = _linear(params.motor_damping)
        tendon = spec.tendon(_TENDON)
        # Force on the tendon -k_t (L - 0) - b_t L' with L = x_h - x_m, applied through its
        # Jacobian (+1 on the handle, -1 on the motor): the transmission of docs/loop.md
        # ("Device effects").
        tendon.stiffness = _linear(params.transmission_stiffness)
        tendon.damping = _linear(params.transmission_damping)
        tendon.springlength = [0.0, 0.0]
    tau = amplifier_time_constant(params)
    if tau is not None:
        act = spec.actuator(_COUPLING_ACTUATOR)
        # "filter", not "filterexact": both compute act_dot = (u - act) / tau, which MuJoCo's RK4
        # integrates with the rest of the state, exact to round-off at a short enough step.
        # "filterexact" then rescales RK4's averaged act_dot by tau (1 - exp(-h / tau)) / h, an
        # O(h / tau) error (measured: 1e-2 of the force at one step of T = tau / 1.6).
        act.dyntype = mujoco.mjtDyn.mjDYN_FILTER
        dynprm = np.zeros(len(act.dynprm))
        dynprm[0] = tau
        act.dynprm = dynprm
        act.actlimited = 0
        act.actearly = 0                  # the force is the activation now, not after a step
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


def model_key(params: Params, *, substeps: int = 1, friction: str = "events") -> tuple:
    """What :func:`load_spec` writes into the scenario of ``params`` (the scenario, the masses,
    dampings and springs, the amplifier's time constant, f_c under MuJoCo's friction
    constraint, the timestep and the wall), with ``substeps`` and ``friction``: two parameter
    sets with one key compile to the same model (the user's force, the delay and the wall law
    are the engine's, not the model's)."""
    constraint = params.has_friction and friction == "constraint"
    return (scenario(params), params.plant_mass, params.plant_damping, params.hand_stiffness,
            params.motor_mass, params.motor_damping, params.transmission_stiffness,
            params.transmission_damping, amplifier_time_constant(params),
            params.coulomb if constraint else 0.0, params.period, params.wall_position,
            substeps, friction)


def load_model(params: Params, *, name: str | None = None, substeps: int = 1,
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
    #: The motor side's joint and body on :data:`FLEXIBLE` (None on the rigid slider).
    motor_qpos: int | None = None
    motor_qvel: int | None = None
    motor_body: int | None = None
    tendon: int | None = None

    @classmethod
    def of(cls, model: mujoco.MjModel) -> "ModelIndex":
        joint = model.joint(_JOINT)
        motor = {}
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, _MOTOR_JOINT) >= 0:
            mj = model.joint(_MOTOR_JOINT)
            motor = {"motor_qpos": int(mj.qposadr[0]), "motor_qvel": int(mj.dofadr[0]),
                     "motor_body": int(model.body(_MOTOR).id),
                     "tendon": int(model.tendon(_TENDON).id)}
        return cls(
            qpos=int(joint.qposadr[0]),
            qvel=int(joint.dofadr[0]),
            hand=int(model.actuator(_HAND_ACTUATOR).id),
            coupling=int(model.actuator(_COUPLING_ACTUATOR).id),
            handle_body=int(model.body(_HANDLE).id),
            **motor,
        )

    @property
    def flexible(self) -> bool:
        """True on the two-body model with a transmission."""
        return self.motor_qpos is not None

    @property
    def sensed_qpos(self) -> int:
        """The qpos the encoder reads: the motor side's, else the handle's."""
        return self.qpos if self.motor_qpos is None else self.motor_qpos

    @property
    def sensed_qvel(self) -> int:
        """The qvel of the sensed coordinate."""
        return self.qvel if self.motor_qvel is None else self.motor_qvel

    def mass(self, model: mujoco.MjModel) -> float:
        """The compiled handle mass, kg."""
        return float(model.body_mass[self.handle_body])

    def damping(self, model: mujoco.MjModel) -> float:
        """The compiled joint damping, N s/m."""
        return float(model.dof_damping[self.qvel])
