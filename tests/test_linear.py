"""The device's continuous transfer functions as polynomials (``continuous_polynomials``) against
the state-space model they come from: det(s I - A) and (s I - A)^-1 b solved at points of the
complex plane, and the structural zeros a free device has."""

import numpy as np
import pytest
from numpy.polynomial.polynomial import polyval

from hapticsim import Params
from hapticsim.plants.linear import continuous_polynomials, linear_device

TRANSMISSION = dict(motor_mass=0.005, motor_damping=0.01, transmission_stiffness=5000.0,
                    transmission_damping=0.5)
HAND = dict(hand_mass=0.02, hand_damping=0.1, hand_stiffness=50.0)
DEVICES = {
    "rigid": {},
    "amplifier": dict(amplifier_bandwidth=200.0),
    "transmission": TRANSMISSION,
    "transmission+amplifier": {**TRANSMISSION, "amplifier_bandwidth": 200.0},
    "hand": HAND,
    "transmission+hand": {**TRANSMISSION, **HAND},
}
#: Points spread over the closed-loop band, in rad/s, off the device's poles.
POINTS = np.array([3.0 + 40.0j, -17.0 + 250.0j, 900.0 - 60.0j, -2500.0 + 4000.0j, 0.5j])


@pytest.mark.parametrize("name", list(DEVICES))
def test_the_polynomials_are_the_state_space_model(name):
    dev = linear_device(Params(uncertainty=0.5, **DEVICES[name]))
    delta, nums = continuous_polynomials(dev)
    n = dev.size
    assert delta.shape == (n + 1,) and nums.shape == (n, 2, n) and delta[-1] == 1.0
    for s in POINTS:
        pencil = s * np.eye(n) - dev.a
        np.testing.assert_allclose(polyval(s, delta),
                                   np.linalg.det(pencil), rtol=1e-10)
        for j, vec in enumerate((dev.b_force, dev.b_drive)):
            want = np.linalg.solve(pencil, vec)
            got = polyval(s, nums[:, j].T) / polyval(s, delta)
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.max(np.abs(want)))


@pytest.mark.parametrize("name", ["rigid", "amplifier", "transmission", "transmission+amplifier"])
def test_a_free_device_keeps_its_exact_zeros(name):
    """Without a hand's spring nothing holds the device: Delta(0) = 0 exactly (a pole at s = 0,
    not a round-off spring to the ground), and the force reaches no state faster than the
    amplifier and the transmission allow: the top coefficients of N are exact zeros."""
    dev = linear_device(Params(uncertainty=0.5, **DEVICES[name]))
    delta, nums = continuous_polynomials(dev)
    assert delta[0] == 0.0
    # Every input reaches the positions through two integrations at least: degree <= n - 2.
    for i in (dev.sensed, dev.handle):
        assert np.all(nums[i, :, -1] == 0.0)
    held = linear_device(Params(uncertainty=0.5, **DEVICES[name], **HAND))
    assert continuous_polynomials(held)[0][0] != 0.0
