"""A user's haptic device from its own MJCF file, and the device as the wall sees it.

Any MJCF model that follows this convention can be simulated against a Cartesian virtual wall
(docs/loop.md, "Bring your own device"):

- a site named ``end_effector`` on the moving chain: the point the wall acts on;
- the wall plane in world coordinates, as two ``<numeric>`` entries of ``<custom>``:
  ``wall_point`` (3 numbers, m) and ``wall_normal`` (3 numbers, pointing into the wall; normalised
  here), so that the penetration is x = n . (p_ee - p_wall);
- hinge or slide joints only, and as many motors as joints (actuators with a fixed gain 1 and no
  bias, on a joint or on a fixed tendon, e.g. a motor that drives an absolute angle through a
  parallelogram), driving them independently: generalized force = moment^T ctrl, the motors'
  ``ctrlrange`` or ``forcerange`` their torque limits; the device's damping, rotor inertia
  (``armature``) and friction on the joints or tendons, its inertia in the bodies;
- optionally an actuator named ``hand`` carrying the user's force F_h (ctrl = F_h, newtons), which
  must push the end effector along the wall normal (checked); without one, a site actuator at the
  end effector along the normal is added;
- optionally a keyframe named ``contact``: the configuration every run starts from (else qpos0).

Gravity is set to zero (a haptic device is gravity-compensated, and the loop has no gravity
term). The shipped slider (``models/haptic_slider.xml``) follows the convention.

Along the normal at a configuration q the device is, to first order, a mass and a damper:
m_eff = 1 / (j M^-1 j^T) and b_eff = m_eff^2 j M^-1 D M^-1 j^T, with j = n^T J the end effector's
Jacobian along n, M the joint-space inertia (armature included) and D the joint damping (joints' and
tendons', :func:`effective_dynamics`). Those give the linearised 1-DOF prediction
(:func:`linearised`).
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from hapticsim.loop.params import ParameterError, Params
from hapticsim.plants import mujoco_warnings

__all__ = ["Device", "load_device", "effective_dynamics", "linearised", "describe_device",
           "at_contact",
           "END_EFFECTOR", "HAND", "CONTACT_KEY"]

END_EFFECTOR, HAND, CONTACT_KEY = "end_effector", "hand", "contact"
_ADDED_HAND, _ADDED_REF = "hapticsim_hand", "hapticsim_wall_frame"
_HINGE_SLIDE = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def _fail(path, what: str):
    raise ParameterError(f"device model {path}: {what} (see docs/loop.md, 'Bring your own "
                         f"device')")


def _numeric(spec: mujoco.MjSpec, name: str, path) -> np.ndarray:
    for n in spec.numerics:
        if n.name == name:
            data = np.asarray(n.data, dtype=float)
            if data.size != 3 or not np.all(np.isfinite(data)):
                _fail(path, f"<numeric name=\"{name}\"> must hold 3 finite numbers")
            return data
    _fail(path, f"no <numeric name=\"{name}\"> in <custom> (the wall plane in world "
                "coordinates)")


@dataclass(frozen=True)
class Device:
    """A compiled device model and what the loop needs to read and drive it.

    Attributes
    ----------
    path : str
        The MJCF file.
    model : mujoco.MjModel
        Compiled with the loop's timestep, the uncertainty applied, gravity off.
    wall_point, wall_normal : ndarray, shape (3,)
        The wall plane, m (the normal of unit length, into the wall).
    site : int
        Id of the ``end_effector`` site.
    motors : ndarray of int
        The motor actuator of each dof, in dof order.
    gears : ndarray
        Their gears (torque per unit ctrl).
    hand : int
        Id of the actuator carrying the user's force.
    q0 : ndarray
        The start configuration (keyframe ``contact``, else qpos0).
    constant_jacobian : bool
        True when every joint slides: the end effector's Jacobian then does not depend on q.
    moment : ndarray, shape (nv, nv)
        Row i: the generalized force of motor i per unit ctrl (gear times its joint or fixed
        tendon's coefficients); constant.
    joint_motors : bool
        True when every motor drives one joint (``moment`` is then diagonal, the gears).
    """

    path: str
    model: mujoco.MjModel
    wall_point: np.ndarray
    wall_normal: np.ndarray
    site: int
    motors: np.ndarray
    gears: np.ndarray
    hand: int
    q0: np.ndarray
    constant_jacobian: bool
    moment: np.ndarray
    joint_motors: bool

    def penetration(self, site_position: np.ndarray) -> np.ndarray:
        """x = n . (p - p_wall) of site positions (..., 3), m."""
        return (site_position - self.wall_point) @ self.wall_normal

    def normal_jacobian(self, data: mujoco.MjData, qpos: np.ndarray) -> np.ndarray:
        """j = n^T J of the end effector at configuration ``qpos`` (nv,), using ``data``."""
        data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, data, jacp, None, self.site)
        return self.wall_normal @ jacp

    def controls_for(self, torques: np.ndarray) -> np.ndarray:
        """Motor controls (..., n_motors) that apply the generalized forces (..., nv):
        ctrl = torque / gear for joint motors, else the solution of moment^T ctrl = torque."""
        if self.joint_motors:
            return torques / self.gears
        return np.linalg.solve(self.moment.T, torques[..., None])[..., 0]


def _moment_matrix(model: mujoco.MjModel, motors) -> np.ndarray:
    """Generalized force of each motor per unit ctrl, (n_motors, nv), read from MuJoCo's own
    actuation (joint and fixed-tendon transmissions are constant)."""
    data = mujoco.MjData(model)
    out = np.zeros((len(motors), model.nv))
    probe = 1e-6          # inside any ctrlrange, so that MuJoCo's clamping leaves it alone
    for i, a in enumerate(motors):
        data.ctrl[:] = 0.0
        data.ctrl[a] = probe
        mujoco.mj_forward(model, data)
        out[i] = data.qfrc_actuator / probe
    return out


def _damping_matrix(model: mujoco.MjModel, qpos) -> np.ndarray:
    """D, (nv, nv): the linear passive damping, joints' and tendons' alike (-dqfrc_damper/dqvel)."""
    data = mujoco.MjData(model)
    d = np.zeros((model.nv, model.nv))
    for j in range(model.nv):
        data.qpos[:] = qpos
        data.qvel[:] = 0.0
        data.qvel[j] = 1.0
        mujoco.mj_forward(model, data)
        d[:, j] = -data.qfrc_damper
    return d


def _apply_uncertainty(model: mujoco.MjModel, params: Params) -> None:
    """Eq. (4) on a whole device: inertia (bodies and rotors) x (1 + psi Delta), joint damping
    x (1 + Omega Delta)."""
    fm = 1.0 + params.psi * params.uncertainty
    fb = 1.0 + params.omega * params.uncertainty
    model.body_mass[:] = model.body_mass * fm
    model.body_inertia[:] = model.body_inertia * fm
    model.dof_armature[:] = model.dof_armature * fm
    model.tendon_armature[:] = model.tendon_armature * fm
    model.dof_damping[:] = model.dof_damping * fb
    model.tendon_damping[:] = model.tendon_damping * fb
    mujoco.mj_setConst(model, mujoco.MjData(model))


def _check_loop_options(params: Params, path) -> None:
    for name, value, rule in (
            ("coulomb", params.coulomb, "friction lives on the model's joints (frictionloss)"),
            ("initial_position", params.initial_position,
             "the start configuration is the model's keyframe 'contact'"),
            ("hand_mass", params.hand_mass, "the hand model is the slider's only"),
            ("hand_damping", params.hand_damping, "the hand model is the slider's only"),
            ("hand_stiffness", params.hand_stiffness, "the hand model is the slider's only")):
        if value:
            raise ParameterError(f"{name} must be 0 with device model {path} ({rule}); "
                                 f"got {value!r}")
    # The amplifier lag and the flexible transmission are modelled on the shipped slider only
    # (models/haptic_slider_flexible.xml); a device model carries its own motors and joints.
    for name, value in (("amplifier_bandwidth", params.amplifier_bandwidth),
                        ("motor_mass", params.motor_mass),
                        ("transmission_stiffness", params.transmission_stiffness)):
        if value is not None:
            raise ParameterError(f"{name} must not be set with device model {path} (the "
                                 f"amplifier lag and flexible transmission are the slider's "
                                 f"only); got {value!r}")


@functools.lru_cache(maxsize=16)
def _load(path: str, params: Params, substeps: int) -> Device:
    mujoco_warnings.route()
    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"device model {path}: no such file")
    try:
        spec = mujoco.MjSpec.from_file(str(p))
    except Exception as exc:  # MuJoCo's parser error, in one line
        raise ParameterError(f"device model {path}: not a valid MJCF file: "
                             f"{' '.join(str(exc).split())}") from None
    point = _numeric(spec, "wall_point", path)
    normal = _numeric(spec, "wall_normal", path)
    length = np.linalg.norm(normal)
    if not length > 0:
        _fail(path, "wall_normal must not be zero")
    normal = normal / length
    if spec.site(END_EFFECTOR) is None:
        _fail(path, f"no site named '{END_EFFECTOR}'")
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = params.period / substeps
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    names = [a.name for a in spec.actuators]
    if HAND not in names:
        # The user's push: a site actuator at the end effector along the normal of a fixed frame.
        ref = spec.worldbody.add_site(name=_ADDED_REF, pos=point, zaxis=normal)
        ref.group = 5
        spec.add_actuator(name=_ADDED_HAND, target=END_EFFECTOR,
                          trntype=mujoco.mjtTrn.mjTRN_SITE, refsite=_ADDED_REF,
                          gear=[0, 0, 1, 0, 0, 0])
    try:
        model = spec.compile()
    except Exception as exc:
        raise ParameterError(f"device model {path}: MuJoCo cannot compile it: "
                             f"{' '.join(str(exc).split())}") from None
    for j in range(model.njnt):
        if model.jnt_type[j] not in _HINGE_SLIDE:
            _fail(path, f"joint '{model.joint(j).name}' is not a hinge or slide joint")
    hand = model.actuator(HAND if HAND in names else _ADDED_HAND).id
    motors = [a for a in range(model.nu) if a != hand]
    for a in motors:
        name = model.actuator(a).name or f"#{a}"
        trn = model.actuator_trntype[a]
        fixed_tendon = (trn == int(mujoco.mjtTrn.mjTRN_TENDON)
                        and model.tendon_num[model.actuator_trnid[a, 0]] > 0
                        and model.wrap_type[model.tendon_adr[model.actuator_trnid[a, 0]]]
                        == int(mujoco.mjtWrap.mjWRAP_JOINT))
        if (not (trn == int(mujoco.mjtTrn.mjTRN_JOINT) or fixed_tendon)
                or model.actuator_gaintype[a] != int(mujoco.mjtGain.mjGAIN_FIXED)
                or model.actuator_biastype[a] != int(mujoco.mjtBias.mjBIAS_NONE)
                or model.actuator_gainprm[a, 0] != 1.0):
            _fail(path, f"actuator '{name}' is not a motor on a joint or a fixed tendon (fixed "
                        "gain 1, no bias)")
    if len(motors) != model.nv:
        _fail(path, f"{len(motors)} motors for {model.nv} joints: each joint needs one")
    joint_motors = all(model.actuator_trntype[a] == int(mujoco.mjtTrn.mjTRN_JOINT)
                       for a in motors)
    if joint_motors:
        dofs = [model.jnt_dofadr[model.actuator_trnid[a, 0]] for a in motors]
        if len(set(dofs)) != len(dofs):
            dup = next(d for d in dofs if dofs.count(d) > 1)
            _fail(path, f"joint '{model.joint(model.dof_jntid[dup]).name}' has two motors")
        motors = [a for _, a in sorted(zip(dofs, motors))]       # in dof order
    moment = _moment_matrix(model, motors)
    if not np.all(np.isfinite(moment)) or abs(np.linalg.det(moment)) < 1e-12 * max(
            1.0, np.abs(moment).max()) ** model.nv:
        _fail(path, "the motors do not drive every joint independently (their moment matrix "
                    "is singular)")
    _apply_uncertainty(model, params)
    key = model.key(CONTACT_KEY).id if CONTACT_KEY in [model.key(i).name
                                                       for i in range(model.nkey)] else None
    q0 = model.key_qpos[key].copy() if key is not None else model.qpos0.copy()
    motors = np.asarray(motors)
    dev = Device(path=str(path), model=model, wall_point=point, wall_normal=normal,
                 site=model.site(END_EFFECTOR).id, motors=motors,
                 gears=model.actuator_gear[motors, 0].copy(), hand=int(hand), q0=q0,
                 moment=moment, joint_motors=joint_motors,
                 constant_jacobian=bool(np.all(model.jnt_type
                                               == int(mujoco.mjtJoint.mjJNT_SLIDE))))
    _check_hand(dev)
    return dev


def _check_hand(dev: Device) -> None:
    """The hand must push along the normal: its generalized force for ctrl = 1 is j^T."""
    model = dev.model
    data = mujoco.MjData(model)
    data.qpos[:] = dev.q0
    data.ctrl[:] = 0.0
    data.ctrl[dev.hand] = 1.0
    mujoco.mj_forward(model, data)
    j_n = dev.normal_jacobian(mujoco.MjData(model), dev.q0)
    if not np.allclose(data.qfrc_actuator, j_n, rtol=1e-9, atol=1e-12 * max(1.0, abs(j_n).max())):
        _fail(dev.path, f"actuator '{HAND}' does not push the end effector along wall_normal")


def load_device(path, params: Params, *, substeps: int = 1) -> Device:
    """The device of the MJCF file ``path`` with ``params`` applied (timestep T / substeps, the
    uncertainty of eq. 4 on its inertia and damping), checked against the convention.

    Raises
    ------
    ParameterError
        One line naming what the file lacks or breaks, or a loop option the device path does
        not take (Coulomb friction, a hand model, an initial position).
    """
    _check_loop_options(params, path)
    if int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps must be a whole number >= 1, got {substeps!r}")
    return _load(str(path), params, int(substeps))


def effective_dynamics(device: Device, qpos=None) -> tuple[float, float, np.ndarray]:
    """(m_eff kg, b_eff N s/m, j) along the wall normal at ``qpos`` (default the start
    configuration): m_eff = 1 / (j M^-1 j^T), b_eff = m_eff^2 j M^-1 D M^-1 j^T."""
    model = device.model
    q = device.q0 if qpos is None else np.asarray(qpos, dtype=float)
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    m = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, m)
    j = device.normal_jacobian(mujoco.MjData(model), q)
    w = np.linalg.solve(m, j)                      # M^-1 j^T
    inv = float(j @ w)
    if not inv > 0:
        raise ParameterError(f"device model {device.path}: the end effector cannot move "
                             f"along wall_normal at this configuration (singular)")
    m_eff = 1.0 / inv
    b_eff = m_eff ** 2 * float(w @ (_damping_matrix(model, q) @ w))
    return m_eff, b_eff, j


def linearised(params: Params, model) -> Params:
    """The 1-DOF loop that linearises the device ``model`` (a path or a :class:`Device`) at its
    start configuration: ``params`` with the nominal device's effective mass and damping along
    the wall normal as m and b. Delta, psi and Omega are kept: eq. (4) on the whole device scales
    m_eff by (1 + psi Delta) and b_eff by (1 + Omega Delta) exactly (M and D scale, j does not),
    so the 1-DOF loop at any Delta is the device's linearisation at that Delta. Idempotent, and
    for the shipped slider it returns ``params`` itself (m = 0.01 kg, b = 0.022 N s/m)."""
    nominal = _nominal(model, params)
    m_eff, b_eff, _ = effective_dynamics(nominal)
    return params.with_(mass=m_eff, device_damping=b_eff)


def _nominal(model, params: Params) -> Device:
    """The device at Delta = 0, in ``model``'s contact configuration and wall when ``model`` is a
    :class:`Device` (a variant made by :func:`at_contact`)."""
    if not isinstance(model, Device):
        return load_device(model, params.with_(uncertainty=0.0))
    base = load_device(model.path, params.with_(uncertainty=0.0))
    return replace(base, q0=model.q0, wall_point=model.wall_point, wall_normal=model.wall_normal)


def at_contact(device: Device, qpos, normal) -> Device:
    """``device`` starting at configuration ``qpos`` against the wall through its end effector
    there with the normal ``normal`` (normalised).

    Raises
    ------
    ParameterError
        If ``qpos`` has the wrong size or ``normal`` is zero or not finite.
    """
    q = np.asarray(qpos, dtype=float)
    n = np.asarray(normal, dtype=float)
    if q.shape != (device.model.nq,) or not np.all(np.isfinite(q)):
        raise ParameterError(f"a contact configuration must be {device.model.nq} finite joint "
                             f"positions, got {qpos!r}")
    if n.shape != (3,) or not np.all(np.isfinite(n)) or not np.linalg.norm(n) > 0:
        raise ParameterError(f"a wall normal must be 3 finite numbers, not all 0; got {normal!r}")
    n = n / np.linalg.norm(n)
    model = device.model
    if model.actuator(device.hand).name == _ADDED_HAND:
        # The user's push follows the new normal: turn the added hand's reference frame.
        model = copy.copy(model)
        ref = model.site(_ADDED_REF).id
        quat = np.zeros(4)
        mujoco.mju_quatZ2Vec(quat, n)
        model.site_quat[ref] = quat
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    placed = replace(device, model=model, q0=q.copy(),
                     wall_point=data.site_xpos[device.site].copy(), wall_normal=n)
    _check_hand(placed)
    return placed


def describe_device(model, params: Params) -> dict:
    """The device block of the commands' JSON: the model, the ``end_effector`` site, the wall
    plane, the contact configuration (joint positions) and m_eff (kg), b_eff (N s/m) along the
    normal there, with ``params``' Delta."""
    dev = load_device(model, params)
    m_eff, b_eff, _ = effective_dynamics(dev)
    return {"model": str(model), "site": END_EFFECTOR, "wall_point": dev.wall_point.tolist(),
            "wall_normal": dev.wall_normal.tolist(),
            "contact_configuration": dev.q0.tolist(), "effective_mass": m_eff,
            "effective_damping": b_eff}
