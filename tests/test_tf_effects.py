"""The tf engine's device effects and local damping against references written here.

Each element enters the tf engine as its continuous transfer function, closed by polynomial
algebra (hapticsim/engines/tf.py). The references below are independent of that algebra: a
state-space model written from the elements' ODEs and solved exactly for the step (scipy's
``lsim`` on the matrix exponential), the closed-form steady state of a spring wall, and the
exact sampled loop (``engine="discrete"``), which the continuous model approaches as T shrinks.
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy import signal

import hapticsim.engines.tf as tf_engine
from hapticsim import Gains, ParameterError, Params, simulate
from hapticsim.plants.loop_model import loop_model

FILTER_1 = dict(velocity_filter="first-order", velocity_cutoff=100.0)
FILTER_2 = dict(velocity_filter="butterworth2", velocity_cutoff=100.0)
AMPLIFIER = dict(amplifier_bandwidth=200.0)
TRANSMISSION = dict(motor_mass=0.005, motor_damping=0.01, transmission_stiffness=5000.0,
                    transmission_damping=0.5)
LOCAL = dict(passivity_control="local-damping", local_damping=0.5, force_cutoff=30.0)
EFFECTS = {
    "first-order": FILTER_1,
    "butterworth2": FILTER_2,
    "amplifier": AMPLIFIER,
    "transmission": TRANSMISSION,
    "local-damping": LOCAL,
    "transmission+amplifier": {**TRANSMISSION, **AMPLIFIER},
    "all": {**FILTER_2, **AMPLIFIER, **TRANSMISSION, **LOCAL},
    "first-order+local": {**FILTER_1, **LOCAL},
}
GAINS = Gains(50.0, 0.5)      # stable with every effect above, at td = 0 and td = 2 ms
NO_DELAY = {"delay_model": "none"}


def reference(p: Params, k: float, c: float, t: np.ndarray, *, ground: float = 0.0) -> dict:
    """The loop's step response from its ODEs, state by state (no delay), with a spring of
    ``ground`` N/m from the handle to the ground (a toy element; 0: none):

    device: rigid m_D x'' + b_D x' = F_h - F, or the motor side m_m x_m'' + b_m x_m' = -F +
    k_t (x - x_m) + b_t (x' - x_m') and the handle m_D x'' + b_D x' = F_h - k_t (x - x_m) -
    b_t (x' - x_m'); the sensed y is x_m (else x). Velocity filter on y': w' = w_c (y' - w), or
    w1' = w2, w2' = w_c^2 (y' - w1) - sqrt(2) w_c w2 (Butterworth), v_f = w (w1), else v_f = y'.
    u = k y + c v_f. Local damping: l' = w_l (u - l), F_f = l + c_L v_f, else F_f = u.
    Amplifier: F' = w_a (F_f - F), else F = F_f.
    """
    m, b = p.effective_mass, p.effective_damping
    flex = p.has_transmission
    names = ["xm", "vm", "x", "v"] if flex else ["x", "v"]
    if p.velocity_filter == "first-order":
        names += ["w"]
    elif p.velocity_filter == "butterworth2":
        names += ["w1", "w2"]
    local = p.passivity_control == "local-damping"
    if local:
        names += ["l"]
    if p.has_amplifier:
        names += ["F"]
    idx = {name: i for i, name in enumerate(names)}
    wc = 2 * math.pi * p.velocity_cutoff if p.has_velocity_filter else None

    def signals(z):
        y, yd = (z[idx["xm"]], z[idx["vm"]]) if flex else (z[idx["x"]], z[idx["v"]])
        vf = {"first-order": lambda: z[idx["w"]], "butterworth2": lambda: z[idx["w1"]],
              "none": lambda: yd}[p.velocity_filter]()
        u = k * y + c * vf
        ff = z[idx["l"]] + p.local_damper * vf if local else u
        force = z[idx["F"]] if p.has_amplifier else ff
        return y, yd, vf, u, ff, force

    def rhs(z, fh):
        y, yd, vf, u, ff, force = signals(z)
        dz = np.zeros(len(names))
        if flex:
            spring = (p.transmission_stiffness * (z[idx["x"]] - z[idx["xm"]])
                      + p.transmission_damping * (z[idx["v"]] - z[idx["vm"]]))
            dz[idx["xm"]] = z[idx["vm"]]
            dz[idx["vm"]] = (-force + spring - p.motor_damping * z[idx["vm"]]) / p.motor_mass
            dz[idx["x"]] = z[idx["v"]]
            dz[idx["v"]] = (fh - spring - b * z[idx["v"]] - ground * z[idx["x"]]) / m
        else:
            dz[idx["x"]] = z[idx["v"]]
            dz[idx["v"]] = (fh - force - b * z[idx["v"]] - ground * z[idx["x"]]) / m
        if p.velocity_filter == "first-order":
            dz[idx["w"]] = wc * (yd - z[idx["w"]])
        elif p.velocity_filter == "butterworth2":
            dz[idx["w1"]] = z[idx["w2"]]
            dz[idx["w2"]] = wc ** 2 * (yd - z[idx["w1"]]) - math.sqrt(2) * wc * z[idx["w2"]]
        if local:
            dz[idx["l"]] = 2 * math.pi * p.local_cutoff * (u - z[idx["l"]])
        if p.has_amplifier:
            dz[idx["F"]] = 2 * math.pi * p.amplifier_bandwidth * (ff - z[idx["F"]])
        return dz

    def outputs(z):
        y, yd, vf, u, ff, force = signals(z)
        return np.array([z[idx["x"]], vf, u, ff, y])

    n = len(names)
    eye = np.eye(n)
    # Everything above is linear in (z, F_h): its matrices are its values at unit vectors.
    a = np.column_stack([rhs(e, 0.0) for e in eye])
    bvec = rhs(np.zeros(n), 1.0)[:, None]
    cmat = np.column_stack([outputs(e) for e in eye])
    _, out, _ = signal.lsim((a, bvec, cmat, np.zeros((5, 1))), np.full(t.size, p.force), t)
    x, v, u, ff, y = out.T
    return {"x": x, "v": v, "command": u, "force": ff, "error": p.force - ff,
            "motor_position": y if flex else None}


def assert_matches(tr, ref: dict) -> None:
    """The first run of ``tr`` is :func:`reference`'s ``ref``, signal by signal."""
    for key, want in ref.items():
        got = getattr(tr, key)
        if want is None:
            assert got is None, key
            continue
        # Both sides are exact for the step; what is left is the round-off of two realisations.
        scale = np.max(np.abs(want))
        np.testing.assert_allclose(got[0], want, rtol=0, atol=1e-8 * scale, err_msg=key)


@pytest.mark.parametrize("name", list(EFFECTS))
def test_tf_matches_the_odes_without_delay(name):
    p = Params(delay=0.0, uncertainty=1.0, **EFFECTS[name])
    tr = simulate(p, GAINS, engine="tf", duration=0.1, options=NO_DELAY)
    ref = reference(p, GAINS.stiffness, GAINS.damping, tr.t)
    assert not tr.diverged.any()
    assert_matches(tr, ref)


@pytest.mark.parametrize("name", list(EFFECTS))
def test_a_device_element_written_once_is_seen_by_the_tf_engine(name, monkeypatch):
    """A toy element added to the loop model's device alone, a spring k_g from the handle to the
    ground (one entry of the continuous A), reaches the tf engine: its response is the ODEs'
    with that spring, and far from the device's without it."""
    p = Params(delay=0.0, uncertainty=1.0, **EFFECTS[name])
    ground = 2000.0                                    # N/m, 40 times the wall's k
    model = loop_model(p)
    dev = model.device
    a = np.array(dev.a)
    a[dev.handle_velocity, dev.handle] -= ground / p.effective_mass
    toy = dataclasses.replace(model, device=dev._replace(a=a))
    plain = simulate(p, GAINS, engine="tf", duration=0.1, options=NO_DELAY)
    monkeypatch.setattr(tf_engine, "loop_model", lambda params: toy)
    tr = simulate(p, GAINS, engine="tf", duration=0.1, options=NO_DELAY)
    ref = reference(p, GAINS.stiffness, GAINS.damping, tr.t, ground=ground)
    assert not tr.diverged.any()
    assert np.max(np.abs(plain.x[0] - ref["x"])) > 0.5 * np.max(np.abs(plain.x[0]))
    assert_matches(tr, ref)


@pytest.mark.parametrize("name", list(EFFECTS))
@pytest.mark.parametrize("model", ["none", "pade"])
def test_tf_steady_state_is_the_spring_wall(name, model):
    """A stable wall holds x_m = F_h / k on the sensed side (the handle adds F_h / k_t across
    the transmission), with F_f = F_h, u = F_h, no velocity and no error."""
    p = Params(delay=0.002, uncertainty=1.0, **EFFECTS[name])
    k = GAINS.stiffness
    # The slowest closed-loop root over these cases is at -10.5 s^-1 (transmission and
    # amplifier, Pade delay), so 1.5 s leaves under 1e-6 of the transient.
    tr = simulate(p, GAINS, engine="tf", duration=1.5, options={"delay_model": model,
                                                                "pade_order": 3, "oversample": 1})
    fh = p.force
    sensed = fh / k
    handle = sensed + (fh / p.transmission_stiffness if p.has_transmission else 0.0)
    assert not tr.diverged.any()
    np.testing.assert_allclose(tr.x[0, -1], handle, rtol=1e-5)
    if p.has_transmission:
        np.testing.assert_allclose(tr.motor_position[0, -1], sensed, rtol=1e-5)
    np.testing.assert_allclose([tr.force[0, -1], tr.command[0, -1]], fh, rtol=1e-5)
    assert abs(tr.v[0, -1]) < 1e-5 * fh / k and abs(tr.error[0, -1]) < 1e-5 * fh


@pytest.mark.parametrize("name", list(EFFECTS))
def test_tf_approaches_the_sampled_loop(name):
    """At T = 0.2 ms and 0.1 ms (w T <= 0.25 for every cut-off, the amplifier's bandwidth and
    the transmission's sqrt(k_t / m_m)), no delay, the hold's T/2 modelled as a Pade delay,
    what is left between the continuous model and the exact sampled loop is the backward
    difference's T/2 lag on the velocity and the discrete filters' and lag's O(w T) departures
    from the analog ones. Together they stay within a time shift of one period,
    |x_tf - x_discrete| <= T max|v| at the samples, and the error is of first order in T (or
    better: the first-order filter's half-sample lead, (1 - a) z / (z - a), cancels the
    difference's lag, O(T^2))."""
    errs = []
    for T in (2e-4, 1e-4):
        p = Params(period=T, delay=0.0, uncertainty=1.0, **EFFECTS[name])
        ex = simulate(p, GAINS, engine="discrete", duration=0.05)
        tf = simulate(p, GAINS, engine="tf", duration=0.05,
                      options={"delay_model": "pade", "pade_order": 2, "zoh_delay": True}
                      ).at_samples()
        assert tf.t.size == ex.t.size
        err = np.max(np.abs(tf.x - ex.x))
        assert err <= T * np.max(np.abs(tf.v)), (T, err)
        if p.has_transmission:
            # T max|x_m'|, the motor side's time shift of one period
            shift = np.max(np.abs(np.diff(tf.motor_position)))
            assert np.max(np.abs(tf.motor_position - ex.motor_position)) <= shift
        errs.append(err)
    assert math.log2(errs[0] / errs[1]) > 0.8, errs


@pytest.mark.parametrize("control", ["tdpa", "eba"])
def test_tf_refuses_the_energy_controllers(control):
    """TDPA and energy bounding switch on the observed energy: no transfer function."""
    with pytest.raises(ParameterError) as info:
        simulate(Params(passivity_control=control, uncertainty=1.0), GAINS, engine="tf")
    assert str(info.value) == ("the tf engine is linear and has no energy-based passivity "
                               "control (passivity_control must be none or local-damping "
                               "there); use the mujoco or discrete engine")


def test_tf_without_transmission_has_no_motor_position():
    tr = simulate(Params(uncertainty=1.0, **AMPLIFIER), GAINS, engine="tf", duration=0.01)
    assert tr.motor_position is None
