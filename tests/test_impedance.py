"""The rendered impedance (hapticsim.analysis.impedance) against its limits and against the
coupling law itself: a sinusoidal handle motion sampled through Coupling.observe_rows and
forces_rows, the held force's fundamental fitted on a fine grid."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hapticsim.analysis.impedance import impedance_at, rendered_impedance
from hapticsim.loop.coupling import Coupling
from hapticsim.loop.params import ParameterError, Params


def _simulated_impedance(params, k, c, cycles, samples=4000, sub=64, amplitude=1e-3):
    """F / X at w = 2 pi cycles / (samples T): x(t) = A sin(wt) sampled at kT through the real
    law, the held force evaluated at ``sub`` midpoints per period and its fundamental fitted by
    least squares over the second half (an integer number of cycles, the start-up gone)."""
    T = params.period
    w = 2 * np.pi * cycles / (samples * T)
    x = amplitude * np.sin(w * T * np.arange(samples))
    law = Coupling(params, k, c, samples=samples)
    law.observe_rows(np.concatenate([x[:1], x])[:, None])
    held = np.repeat(law.forces_rows(0, samples)[:, 0], sub)
    t = (np.arange(samples * sub) + 0.5) * T / sub
    keep = t >= samples * T / 2
    basis = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep]), np.ones(keep.sum())])
    a, b, _ = np.linalg.lstsq(basis, held[keep], rcond=None)[0]
    # F = a sin + b cos = Re((b - j a) e^{jwt}) and X = Re(-j A e^{jwt}).
    return w, (b - 1j * a) / (-1j * amplitude)


@pytest.mark.parametrize("velocity", ["backward", "true"])
@pytest.mark.parametrize("delay", [0.0, 0.002, 0.01])
def test_simulated_fundamentals_agree(delay, velocity):
    params = Params.case(2).with_(delay=delay, velocity=velocity)
    T = params.period
    for cycles in (4, 40, 400, 1500):   # even: the second half holds whole cycles
        if velocity == "true":
            break    # the ideal velocity is not sampled from positions here; below
        w, simulated = _simulated_impedance(params, 1000.0, 12.0, cycles)
        # Midpoints of the fine grid integrate e^{-jwt} over each sub-interval to within
        # sinc(wT / (2 sub)): a relative error (wT / sub)^2 / 24, doubled for safety.
        tol = (w * T / 64) ** 2 / 12 + 1e-7
        exact = impedance_at(params, 1000.0, 12.0, w)
        assert abs(simulated / exact - 1) < tol, (cycles, simulated, exact)
    if velocity == "true":
        # D = k + c jw for the measured velocity: the hold and delay alone remain.
        w = np.array([10.0, 300.0, 3000.0])
        hold = (1 - np.exp(-1j * w * T)) / (1j * w * T)
        expected = hold * (1000.0 + 12j * w) * np.exp(-1j * w * params.delay_samples * T)
        assert np.allclose(impedance_at(params, 1000.0, 12.0, w), expected, rtol=1e-12)


def test_low_frequency_tends_to_the_stiffness():
    params = Params.case(2).with_(delay=0.002)
    for k, c in ((1000.0, 12.0), (300.0, 0.0), (50.0, 2.0)):
        z = impedance_at(params, k, c, np.array([1e-4]))[0]
        # Z = k + jw (c - k (td + T/2) ...) + O(w^2): within w (c + k td + k T) of k.
        assert abs(z - k) < 1e-4 * (c + k * 0.004) + 1e-9


def test_phase_lag_of_a_spring_is_delay_plus_half_a_period():
    for delay in (0.0, 0.001, 0.005):
        params = Params.case(2).with_(delay=delay)
        imp = rendered_impedance(params, 800.0, 0.0)
        w = 2 * np.pi * imp.frequency
        lag = -np.radians(imp.phase)
        assert np.allclose(lag, w * (delay + params.period / 2), rtol=1e-9, atol=1e-12)
        # The hold's sinc(wT/2) is the only loss of magnitude.
        sinc = np.sinc(w * params.period / (2 * np.pi))
        assert np.allclose(imp.magnitude, 800.0 * sinc, rtol=1e-9)


def test_damper_turns_active_before_nyquist_with_delay():
    imp = rendered_impedance(Params.case(2).with_(delay=0.002), 1000.0, 12.0)
    assert imp.active_from is not None and 0 < imp.active_from < imp.nyquist
    assert (imp.rendered_damping[imp.frequency < imp.active_from] >= 0).all()
    # Without delay the backward difference alone keeps the damping positive well past 100 Hz.
    free = rendered_impedance(Params.case(2).with_(delay=0.0), 1000.0, 12.0)
    assert free.active_from is None or free.active_from > imp.active_from
    assert imp.ideal_up_to(0.1) < imp.active_from


def test_bad_input():
    params = Params.case(2)
    with pytest.raises(ParameterError, match="pi / T"):
        impedance_at(params, 1.0, 1.0, [np.pi / params.period])
    with pytest.raises(ParameterError, match="damping must be >= 0"):
        impedance_at(params, 1.0, -1.0, [1.0])


def test_simulate_bode_writes_png_and_json(run_cli, tmp_path):
    rc, out, err = run_cli("simulate", "--paper-gains", "zn", "--delay", "0.002",
                           "--engine", "discrete", "--bode", "z.png", "--json", "r.json")
    assert rc in (0, None), err
    png = (tmp_path / "z.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((tmp_path / "r.json").read_text())["impedance"]
    assert doc["nyquist"] == pytest.approx(500.0)
    assert max(doc["frequency"]) < doc["nyquist"]
    assert doc["magnitude"][0] == pytest.approx(1000.0, rel=1e-2)
    assert f"negative (the wall returns energy) from {doc['active_from']:.4g} Hz" in " ".join(
        out.split())


def test_simulate_without_bode_has_no_impedance(run_cli, tmp_path):
    rc, out, _ = run_cli("simulate", "--paper-gains", "zn", "--engine", "discrete",
                         "--json", "r.json")
    assert "impedance" not in json.loads((tmp_path / "r.json").read_text())
    assert "rendered impedance" not in out


def test_installed_command_writes_the_bode_figure(tmp_path):
    command = Path(sys.executable).with_name("hapticsim")
    proc = subprocess.run([str(command), "simulate", "--stiffness", "500", "--damping", "2",
                           "--engine", "discrete", "--bode", "z.png"], capture_output=True,
                          text=True, cwd=tmp_path, timeout=300)
    out = proc.stdout
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "z.png").read_bytes()[:4] == b"\x89PNG"
    assert "rendered impedance" in out and "Nyquist 500 Hz" in " ".join(out.split())


def _simulated_general(params, k, c, cycles, samples=4000, sub=64, amplitude=1e-3):
    """As :func:`_simulated_impedance`, through the filtered law, the local-damping controller
    stepped sample by sample, and the amplifier's lag integrated exactly on the fine grid."""
    from hapticsim.loop.passivity_control import controller

    T = params.period
    w = 2 * np.pi * cycles / (samples * T)
    x = amplitude * np.sin(w * T * np.arange(samples))
    law = Coupling(params, k, c, samples=samples)
    law.observe_rows(np.concatenate([x[:1], x])[:, None])
    held = law.forces_rows(0, samples)[:, 0].copy()
    pc = controller(params, 1)
    if pc is not None:
        vel = (law.velocities[0] if law.keeps_velocity
               else np.diff(np.concatenate([x[:1], x])) / T)
        held = np.array([pc.force(held[i:i + 1], vel[i:i + 1], x[i:i + 1])[0][0]
                         for i in range(samples)])
    f = np.repeat(held, sub)
    h = T / sub
    if params.amplifier_bandwidth is not None:          # F' = (u - F) / tau, exact per step
        decay = np.exp(-2 * np.pi * params.amplifier_bandwidth * h)
        out = np.empty_like(f)
        state = 0.0
        for i, u in enumerate(f):                        # value at the sub-step's midpoint
            mid = u + (state - u) * np.sqrt(decay)
            out[i] = mid
            state = u + (state - u) * decay
        f = out
    t = (np.arange(samples * sub) + 0.5) * h
    keep = t >= samples * T / 2
    basis = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep]), np.ones(keep.sum())])
    a, b, _ = np.linalg.lstsq(basis, f[keep], rcond=None)[0]
    return w, (b - 1j * a) / (-1j * amplitude)


@pytest.mark.parametrize("kw", [
    dict(velocity_filter="first-order", velocity_cutoff=60.0),
    dict(velocity_filter="butterworth2", velocity_cutoff=150.0, delay=0.002),
    dict(passivity_control="local-damping", delay=0.003),
    dict(amplifier_bandwidth=80.0, delay=0.001),
])
def test_device_effects_impedance_is_what_the_law_does_to_a_sinusoid(kw):
    params = Params(uncertainty=1.0, **kw)
    T = params.period
    for cycles in (4, 40, 400):
        w, simulated = _simulated_general(params, 500.0, 3.0, cycles)
        exact = impedance_at(params, 500.0, 3.0, w)
        tol = (w * T / 64) ** 2 / 12 + 1e-6
        assert abs(simulated / exact - 1) < tol, (cycles, simulated, exact)


def test_no_rendered_impedance_through_a_transmission():
    with pytest.raises(ParameterError, match="flexible transmission"):
        impedance_at(Params(motor_mass=0.005, transmission_stiffness=1e4, uncertainty=1.0), 100.0,
                     1.0, [10.0])
