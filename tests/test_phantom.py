"""The shipped PHANToM Premium 1.5 model against the published model it is built from: its
forward kinematics and mass matrix against Cavusoglu & Feygin's closed forms, its motors, and
the linearised prediction against its MuJoCo rollouts."""

import mujoco
import numpy as np
import pytest

from hapticsim import Params, simulate, stability
from hapticsim.analysis.regime import classify
from hapticsim.plants.device import effective_dynamics, linearised, load_device
from hapticsim.plants.mjcf import model_path

PHANTOM = model_path("phantom_premium.xml")
# Cavusoglu & Feygin (2001), the identified parameters (kg, kg m^2, m).
MA, IAXX, IAYY, IAZZ = 0.0202, 0.4864e-4, 0.001843e-4, 0.4864e-4
MC, ICXX, ICYY, ICZZ = 0.0249, 0.959e-4, 0.959e-4, 0.0051e-4
IBEXX, IBEYY, IBEZZ = 11.09e-4, 10.06e-4, 0.591e-4
IDFXX, IDFYY, IDFZZ = 7.11e-4, 0.629e-4, 6.246e-4
IBASEYY, L1, L2, L3 = 11.87e-4, 0.215, 0.170, 0.0325
ROTOR, RATIOS = 1.08e-6, (13.3, 11.2, 11.2)
CONFIGS = [(0.0, 0.1, 0.4), (0.5, -0.3, 0.9), (-0.8, 0.6, 0.2), (0.2, 0.0, 0.0)]


def tip(q):
    q1, q2, q3 = q
    r = L1 * np.cos(q2) + L2 * np.sin(q3)
    return np.array([np.sin(q1) * r, L2 - L2 * np.cos(q3) + L1 * np.sin(q2),
                     -L1 + np.cos(q1) * r])


def mass_matrix(q):
    """[C]'s M(q) in (q1, q2, q3), plus the rotors reflected through the capstans."""
    _, q2, q3 = q
    m = np.zeros((3, 3))
    m[0, 0] = (0.125 * (4 * IAYY + 4 * IAZZ + 8 * IBASEYY + 4 * IBEYY + 4 * IBEZZ + 4 * ICYY
                        + 4 * ICZZ + 4 * IDFYY + 4 * IDFZZ + 4 * L1 ** 2 * MA + L2 ** 2 * MA
                        + L1 ** 2 * MC + 4 * L3 ** 2 * MC)
               + 0.125 * (4 * IBEYY - 4 * IBEZZ + 4 * ICYY - 4 * ICZZ
                          + L1 ** 2 * (4 * MA + MC)) * np.cos(2 * q2)
               + 0.125 * (4 * IAYY - 4 * IAZZ + 4 * IDFYY - 4 * IDFZZ - L2 ** 2 * MA
                          - 4 * L3 ** 2 * MC) * np.cos(2 * q3)
               + L1 * (L2 * MA + L3 * MC) * np.cos(q2) * np.sin(q3))
    m[1, 1] = 0.25 * (4 * (IBEXX + ICXX + L1 ** 2 * MA) + L1 ** 2 * MC)
    m[1, 2] = m[2, 1] = -0.5 * L1 * (L2 * MA + L3 * MC) * np.sin(q2 - q3)
    m[2, 2] = 0.25 * (4 * IAXX + 4 * IDFXX + L2 ** 2 * MA + 4 * L3 ** 2 * MC)
    return m + np.diag([ROTOR * r ** 2 for r in RATIOS])


# The model's joints are (yaw, shoulder, elbow) = (q1, q2, q3 - q2).
TO_ABSOLUTE = np.array([[1.0, 0, 0], [0, 1, 0], [0, 1, 1]])


@pytest.fixture(scope="module")
def device():
    return load_device(PHANTOM, Params(uncertainty=0.0))


@pytest.mark.parametrize("q", CONFIGS)
def test_kinematics_and_mass_matrix_are_the_published_ones(device, q):
    model = device.model
    data = mujoco.MjData(model)
    data.qpos[:] = np.linalg.solve(TO_ABSOLUTE, q)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.site_xpos[device.site], tip(q), atol=1e-15)
    m = np.zeros((3, 3))
    mujoco.mj_fullM(model, data, m)
    ref = TO_ABSOLUTE.T @ mass_matrix(q) @ TO_ABSOLUTE
    # The 1e-9 kg / 1e-12 kg m^2 placeholders of the inertia-only bodies set the floor.
    assert np.abs(m - ref).max() <= 1e-7 * np.abs(ref).max()


def test_motors_drive_the_absolute_angles_through_the_capstans(device):
    # Motor 3 drives q3 = shoulder + elbow: in joint coordinates its moment is (0, r3, r3).
    np.testing.assert_allclose(device.moment, [[13.3, 0, 0], [0, 11.2, 0], [0, 11.2, 11.2]],
                               rtol=1e-9)
    assert not device.joint_motors
    tau = np.array([0.3, -0.2, 0.5])
    ctrl = device.controls_for(tau)
    np.testing.assert_allclose(device.moment.T @ ctrl, tau, rtol=1e-12)
    np.testing.assert_allclose(device.model.actuator_ctrlrange[device.motors],
                               [[-0.129, 0.129]] * 3)


def test_effective_mass_along_the_wall_normal(device):
    m_eff, b_eff, j = effective_dynamics(device)
    q = TO_ABSOLUTE @ device.q0
    # j = n^T J by finite differences of the published kinematics, in joint coordinates.
    h = 1e-7
    jac = np.column_stack([(tip(TO_ABSOLUTE @ (device.q0 + h * e)) - tip(q)) / h
                           for e in np.eye(3)])
    jn = device.wall_normal @ jac
    np.testing.assert_allclose(j, jn, rtol=1e-5, atol=1e-9)
    m = TO_ABSOLUTE.T @ mass_matrix(q) @ TO_ABSOLUTE
    assert m_eff == pytest.approx(1.0 / (jn @ np.linalg.solve(m, jn)), rel=1e-5)
    assert b_eff == 0.0                      # no identified damping in the sources


def test_linearised_prediction_on_the_phantom():
    p = Params(uncertainty=0.0, force=0.05, delay=0.001)
    lp = linearised(p, PHANTOM)
    k = np.array([50.0, 200.0, 800.0, 3000.0, 6000.0])
    c = np.array([0.05, 0.3, 1.0])
    K, C = (a.ravel() for a in np.meshgrid(k, c))
    rho = stability(lp, stiffness=K, damping=C).spectral_radius
    keep = (rho < 0.999) | (rho > 1.001)
    tr = simulate(p, np.column_stack([K[keep], C[keep]]), engine="mujoco", duration=1.0,
                  model=PHANTOM)
    expect = np.where(rho[keep] < 1.0, "settles", "diverges")
    reg = classify(tr)
    # The rollout's verdicts are the root test's; what 1 s cannot tell is undecided.
    assert keep.sum() >= 10 and reg.decided.sum() >= keep.sum() - 2
    assert np.array_equal(reg.label[reg.decided], expect[reg.decided])


def test_motor_torque_limits_saturate_the_wall(tmp_path):
    # The same stiff wall with motors 100 x weaker: their ctrlrange clamps the torques (about
    # 0.014 N m at the joints against the ~0.08 N m the wall needs), the wall gives way further,
    # and never more torque than the limit reaches the joints.
    weak = tmp_path / "weak.xml"
    weak.write_text(open(PHANTOM).read().replace('ctrlrange="-0.129 0.129"',
                                                 'ctrlrange="-0.00129 0.00129"'))
    p = Params(uncertainty=0.0, force=0.3, delay=0.001)
    strong = simulate(p, [(1500.0, 10.0)], engine="mujoco", duration=0.3, model=PHANTOM)
    limited = simulate(p, [(1500.0, 10.0)], engine="mujoco", duration=0.3, model=weak)
    assert limited.x[0].max() > 3.0 * strong.x[0].max()
    dev = load_device(weak, p)
    data = mujoco.MjData(dev.model)
    for k in (50, 150, 299):
        data.qpos[:] = limited.qpos[0, k]
        data.ctrl[dev.motors] = 1.0                    # ask for more than the limit
        mujoco.mj_forward(dev.model, data)
        assert np.all(np.abs(data.actuator_force[dev.motors]) <= 0.00129 * (1 + 1e-12))
