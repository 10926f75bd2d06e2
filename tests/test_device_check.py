"""Where a device's rollouts part from its linearisation, and the causes named for it: the
motors' load against their limits, the effective mass along the run, the root test's margin."""

from pathlib import Path

import numpy as np
import pytest

from hapticsim import Params, simulate
from hapticsim.analysis.device_check import explain, mass_range, summary, verdict_of
from hapticsim.analysis.stability_map import compare_rollouts
from hapticsim.plants.device import effective_dynamics, load_device
from hapticsim.plants.mjcf import model_path

PHANTOM = model_path("phantom_premium.xml")
ARM = Path(__file__).parent / "fixtures" / "planar_arm.xml"


@pytest.mark.parametrize("root, rho, label, load, masses, agree, causes", [
    (True, 0.95, "settles", 0.2, (1.0, 1.02), True, []),
    (True, 0.95, "steady-error", 0.2, (1.0, 1.0), True, []),
    (False, 1.05, "limit-cycle", 3.0, (0.6, 40.0), True, ["saturation", "nonlinear arm"]),
    (True, 0.97, "limit-cycle", 1.5, (0.9, 1.05), False, ["saturation"]),
    (True, 0.995, "undecided", 0.5, (1.0, 1.0), None, ["near boundary"]),
    (False, 1.2, "settles", 0.5, (1.0, 1.0), False, []),
])
def test_explain_names_the_causes_that_held(root, rho, label, load, masses, agree, causes):
    row = explain(root_stable=root, rho=rho, label=label, motor_load=load, masses=masses)
    assert row["agree"] is agree and row["causes"] == causes
    assert row["rollout"] == verdict_of(label)
    if agree is False and not causes:
        assert row["why"] == "no cause found"
    s = summary([row, row])
    assert s["total"] == 2 and s["agree"] + s["disagree"] + s["undecided"] == 2
    if agree is not True:
        assert sum(s["causes"].values()) == 2 * max(1, len(causes))


@pytest.mark.parametrize("force, saturates", [(0.05, False), (5.0, True)])
def test_the_motor_load_is_the_asked_torque_over_the_limit(force, saturates):
    # The PHANToM's motors give at most 0.129 N m (ctrlrange): a 5 N push asks more, a 0.05 N one
    # does not. The load is the largest |ctrl| / limit the run asked for, recomputed here from
    # the held force and the Jacobian at the sample the torque came from.
    p = Params(uncertainty=0.0, force=force, delay=0.001)
    tr = simulate(p, [(300.0, 3.0)], engine="mujoco", duration=0.3, model=PHANTOM)
    assert (tr.motor_load[0] > 1.0) == saturates
    dev = load_device(PHANTOM, p)
    import mujoco

    data = mujoco.MjData(dev.model)
    d = p.delay_samples
    asked = max(np.max(np.abs(dev.controls_for(-tr.force[0, k] * dev.normal_jacobian(
        data, tr.qpos[0, k - d])))) for k in range(d, tr.t.size - 1))
    assert tr.motor_load[0] == pytest.approx(asked / 0.129, rel=1e-9)


def test_the_mass_range_follows_the_arm_away_from_its_contact_configuration():
    # A 0.1 N push on a stiff wall moves millimetres: m_eff stays within 10 %. 1 N on 20 N/m
    # drives the arm centimetres into the wall, where its inertia along the normal changes.
    dev = load_device(ARM, Params(uncertainty=0.0))
    small = simulate(Params(uncertainty=0.0, force=0.1, delay=0.002), [(300.0, 1.0)],
                     engine="mujoco", duration=0.5, model=ARM)
    lo, hi = mass_range(dev, small.qpos[0])
    assert 0.9 < lo <= 1.0 + 1e-12 and 1.0 - 1e-12 <= hi < 1.1
    large = simulate(Params(uncertainty=0.0, force=1.0, delay=0.002), [(20.0, 0.2)],
                     engine="mujoco", duration=1.0, model=ARM)
    lo, hi = mass_range(dev, large.qpos[0])
    assert lo < 0.9 or hi > 1.1
    # The end points are the closed form at those configurations.
    m0 = effective_dynamics(dev)[0]
    last = effective_dynamics(dev, large.qpos[0, -1])[0] / m0
    assert lo - 1e-12 <= last <= hi + 1e-12


@pytest.mark.slow
def test_map_comparison_on_the_phantom_names_a_cause_wherever_they_part():
    # Case 2 with the default 5 N push: the PHANToM's motors saturate and its arm folds, and
    # every point where the rollout parts from the root test of the linearisation says so.
    p = Params.case(2)
    k = np.array([[50.0, 250.0, 450.0]])
    c = np.array([[1.0, 4.0, 11.0]]).T
    K, C = np.broadcast_arrays(k, c)
    out = compare_rollouts(p, K, C, engine="mujoco", samples=1000, model=PHANTOM)
    assert out["total"] == 9 and out["agree"] + out["disagree"] + out["undecided"] == 9
    parted = [r for r in out["points"] if r["agree"] is not True]
    assert parted and all(r["causes"] for r in parted)
    assert "unexplained" not in out["causes"]
    # On the shipped slider MuJoCo is the exact loop: no point disagrees.
    slider = compare_rollouts(p, K * 0.1, C * 0.1, engine="mujoco", samples=1000)
    assert slider["disagree"] == 0 and set(slider["causes"]) <= {"near boundary"}
