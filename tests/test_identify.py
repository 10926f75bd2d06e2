"""``hapticsim identify``: a device's m, b and f_c back from MuJoCo logs with encoder noise.

The logs are open-loop MuJoCo rollouts of the shipped slider (mj_step in this file, or the
engine's stick-slip events with Coulomb friction) under a pseudo-random binary force or a chirp,
with Gaussian position noise and encoder quantisation added; and ``hapticsim simulate --csv``
files. The truth is the model's own mass and damping. The fit's standard errors follow from the
noise, so each estimate must lie within 3 of them of the truth (seeds fixed: the same numbers
every run) and within a few per cent.
"""

import json

import mujoco
import numpy as np
import pytest
from scipy import signal

from hapticsim.analysis.identify import (MIN_SAMPLES, SAMPLING_TOLERANCE, check_log, identify,
                                         read_log, simulate_model)
from hapticsim.loop.params import Params
from hapticsim.plants.mjcf import ModelIndex, load_model

T = 1e-3


def prbs(n, level, hold, seed, *, levels=None):
    """A pseudo-random binary (or multi-level) force: a level drawn every ``hold`` samples."""
    rng = np.random.default_rng(seed)
    choices = np.asarray(levels if levels is not None else (-level, level))
    return np.repeat(rng.choice(choices, size=n // hold + 1), hold)[:n]


def chirp(n, level, f0=1.0, f1=60.0):
    t = np.arange(n) * T
    return level * signal.chirp(t, f0, t[-1], f1, method="logarithmic")


def mujoco_rollout(mass, damping, force, *, period=T):
    """x_k of the MuJoCo slider (RK4 at ``period``) under the held force, open loop, from rest
    at 0."""
    params = Params(mass=mass, device_damping=damping, uncertainty=0.0, delay=0.0,
                    period=period)
    model = load_model(params)
    index = ModelIndex.of(model)
    data = mujoco.MjData(model)
    x = np.empty(force.size)
    for k, f in enumerate(force):
        x[k] = data.qpos[index.qpos]
        data.ctrl[index.hand] = f
        mujoco.mj_step(model, data)
    return x


def mujoco_friction_rollout(mass, damping, coulomb, force):
    """x_k of the MuJoCo slider with the engine's stick-slip Coulomb friction, open loop."""
    from hapticsim.engines.mujoco import MujocoPlant, cached_model
    from hapticsim.engines.mujoco_friction import EventFrictionPlant

    params = Params(mass=mass, device_damping=damping, coulomb=coulomb, uncertainty=0.0,
                    period=T)
    base = MujocoPlant(params, 1, model=cached_model(params, 1, "events"))
    plant = EventFrictionPlant(params, base)
    try:
        xp, _ = plant.advance(np.zeros((force.size, 1)), force, np.ones(1, dtype=bool))
    finally:
        plant.close()
    return xp[1:, 0]                  # rows 1.. are x_0, ..., x_{N-1}


def encoder(x, noise, q, seed):
    """x read by an encoder of resolution q with Gaussian noise of std ``noise`` before it."""
    rng = np.random.default_rng(seed + 1000)
    return np.round((x + rng.normal(0.0, noise, x.size)) / q) * q


def log_of(x, force):
    return check_log(np.arange(x.size) * T, x, force)


def write_log(path, x, force, *, header="t,x,force", t=None):
    t = np.arange(x.size) * T if t is None else t
    cols = [t, x, force] + [force] * (header.count(",") - 2)     # a column per header name
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="",
               fmt="%.12g")
    return path


def assert_recovered(result, truth: dict, *, within: float):
    for name, true in truth.items():
        est, se = getattr(result, name), getattr(result, f"{name}_stderr")
        assert abs(est - true) <= 3.0 * se, (name, est, true, se)
        assert abs(est - true) <= within * true, (name, est, true)


# -- the models are the exact sampled ones ------------------------------------------------------

def test_the_rigid_model_is_the_zoh_discretisation_of_cont2discrete():
    m, b, x0, v0 = 0.013, 0.03, 0.002, -0.05
    force = chirp(400, 0.2)
    a = np.array([[0.0, 1.0], [0.0, -b / m]])
    sys = signal.cont2discrete((a, np.array([[0.0], [1.0 / m]]), np.eye(2)[:1],
                                np.zeros((1, 1))), T, method="zoh")
    _, y, _ = signal.dlsim(sys, force, x0=[x0, v0])
    log = log_of(y[:, 0], force)
    ours = simulate_model({"mass": m, "device_damping": b}, log, x0=x0, v0=v0)
    assert np.max(np.abs(ours - y[:, 0])) <= 1e-12 * np.max(np.abs(y))


def test_the_friction_model_without_friction_is_the_rigid_one_and_sticks_below_fc():
    m, b = 0.01, 0.022
    force = prbs(300, 0.1, 20, seed=3)
    log = log_of(simulate_model({"mass": m, "device_damping": b}, log_of(np.arange(300.0),
                                                                        force), x0=0, v0=0),
                 force)
    rigid = simulate_model({"mass": m, "device_damping": b}, log, x0=0.001, v0=0.02)
    free = simulate_model({"mass": m, "device_damping": b, "coulomb": 0.0}, log, x0=0.001,
                          v0=0.02)
    assert np.max(np.abs(free - rigid)) <= 1e-12 * np.max(np.abs(rigid))
    stuck = simulate_model({"mass": m, "device_damping": b, "coulomb": 0.1}, log, x0=0.001,
                           v0=0.0)                   # |force| <= f_c throughout: never moves
    assert np.all(stuck == 0.001)


def test_mujoco_matches_the_model_it_is_fitted_with():
    # One RK4 step per period on the slider is its ZOH solution to round-off (the engine's
    # claim), so a noise-free MuJoCo log is the fitted model's own output.
    m, b = 0.01, 0.022
    force = prbs(500, 0.05, 25, seed=1)
    x = mujoco_rollout(m, b, force)
    model = simulate_model({"mass": m, "device_damping": b}, log_of(x, force), x0=0, v0=0)
    assert np.max(np.abs(model - x)) <= 1e-9 * np.ptp(x)


# -- recovery from MuJoCo logs ----------------------------------------------------------------

CASES = [  # (mass, damping, excitation, noise std m, resolution m, tolerance)
    pytest.param(0.01, 0.022, "prbs", 1e-6, 1e-6, 0.02, id="table1-prbs"),
    pytest.param(0.01, 0.022, "chirp", 1e-6, 1e-6, 0.02, id="table1-chirp"),
    pytest.param(0.05, 0.2, "prbs", 5e-6, 2e-5, 0.05, id="heavy-coarse-encoder"),
    pytest.param(0.004, 0.005, "chirp", 0.0, 5e-6, 0.05, id="light-quantised-only"),
]


@pytest.mark.parametrize("mass, damping, excitation, noise, q, within", CASES)
def test_recovers_mass_and_damping_from_a_noisy_mujoco_log(mass, damping, excitation, noise, q,
                                                           within):
    n = 1500
    force = (prbs(n, 0.05, 25, seed=2) if excitation == "prbs" else chirp(n, 0.05)) * mass / 0.01
    x = encoder(mujoco_rollout(mass, damping, force), noise, q, seed=7)
    result = identify(log_of(x, force))
    assert_recovered(result, {"mass": mass, "device_damping": damping}, within=within)
    # The residual is the encoder's noise: Gaussian plus uniform quantisation.
    expected = np.sqrt(noise ** 2 + q ** 2 / 12.0)
    assert 0.8 * expected <= result.residual_rms <= 1.2 * expected
    assert result.poorly_determined == () and result.verdict.startswith("determined")
    assert result.meaningful
    assert list(result.device_values)[:2] == ["mass", "device_damping"]
    assert result.device_values["mass"] == float(f"{result.mass:.6g}")


def test_a_log_that_does_not_excite_the_damping_is_reported():
    # 50 ms of a small push against a 0.45 s time constant under a coarse, noisy encoder: the
    # mass shows, the damping hardly.
    n = 50
    force = 0.05 * np.sign(np.sin(2 * np.pi * 25.0 * (np.arange(n) + 0.5) * T))
    x = encoder(mujoco_rollout(0.01, 0.022, force), 1e-5, 2e-5, seed=5)
    result = identify(log_of(x, force))
    assert result.poorly_determined == ("device_damping",)
    assert result.relative_stderr("device_damping") > 0.1
    assert "does not determine b" in result.verdict
    assert not result.meaningful and result.to_dict()["device_values"] is None


def test_a_log_the_model_does_not_describe_is_a_misfit():
    # The force column of the wrong sign: no positive mass and damping fit the motion.
    n = 800
    force = prbs(n, 0.05, 25, seed=2)
    x = encoder(mujoco_rollout(0.01, 0.022, force), 1e-6, 1e-6, seed=7)
    result = identify(log_of(x, -force))
    assert result.misfit and result.verdict.startswith("WARNING: the model does not fit")
    assert not result.meaningful


@pytest.mark.slow
@pytest.mark.parametrize("coulomb", [0.03])
def test_recovers_coulomb_friction_from_a_mujoco_stick_slip_log(coulomb):
    mass, damping, n = 0.01, 0.022, 1000
    # Levels below and above f_c: the device sticks, breaks away, reverses.
    force = prbs(n, 0.0, 40, seed=11, levels=(-0.06, -0.02, -0.005, 0.005, 0.02, 0.06))
    x = encoder(mujoco_friction_rollout(mass, damping, coulomb, force), 1e-6, 1e-6, seed=3)
    result = identify(log_of(x, force), coulomb=True)
    assert_recovered(result, {"mass": mass, "device_damping": damping, "coulomb": coulomb},
                     within=0.05)
    assert result.verdict.startswith("determined")
    assert result.device_values["coulomb"] == float(f"{result.coulomb:.6g}")
    # Without friction in the model the fit is worse than the noise: friction shows.
    rigid = identify(log_of(x, force))
    assert rigid.residual_rms > 3.0 * result.residual_rms


# -- the command -------------------------------------------------------------------------------

def test_the_command_prints_the_estimates_and_writes_json_and_plot(run_cli, tmp_path):
    force = prbs(1200, 0.05, 25, seed=2)
    x = encoder(mujoco_rollout(0.01, 0.022, force), 1e-6, 1e-6, seed=7)
    write_log(tmp_path / "log.csv", x, force)
    rc, out, err = run_cli("identify", "log.csv", "--json", "est.json")
    assert rc == 0, err
    lines = out.splitlines()
    # The first statement, wrapped at 100 columns: its first line and those indented by four.
    first = " ".join(line.strip() for line in lines[:next(
        i for i, line in enumerate(lines) if i and not line.startswith("    "))])
    assert first.startswith("identified device: m = ") and "1200 samples, T = 1 ms" in first
    assert any(line.strip().startswith("m = ") and "kg +-" in line for line in lines)
    assert any(line.strip().startswith("b = ") and "N s/m +-" in line for line in lines)
    doc = json.loads((tmp_path / "est.json").read_text())
    assert abs(doc["mass"] - 0.01) <= 3 * doc["mass_stderr"]
    assert abs(doc["device_damping"] - 0.022) <= 3 * doc["device_damping_stderr"]
    assert doc["residual_rms"] > 0 and doc["samples"] == 1200 and doc["period"] == pytest.approx(T)
    png = tmp_path / "out" / "identify" / "identify.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The flags printed and stored give hapticsim tune this device.
    assert f"hapticsim tune {' '.join(doc['tune_flags'])}" in out
    params = _tune_params(doc["tune_flags"])
    assert params.mass == pytest.approx(doc["mass"], rel=1e-5)
    assert params.device_damping == pytest.approx(doc["device_damping"], rel=1e-5)
    assert params.uncertainty == 0.0           # a device of one's own: simulated as given


def _tune_params(flags):
    """The Params hapticsim tune builds from ``flags``."""
    import importlib

    from hapticsim.cli import _common as _cli
    from hapticsim.cli._common import Parser, configure

    tune = configure(Parser(prog="tune"), importlib.import_module("hapticsim.cli.tune"))
    return _cli.params_from_args(tune.parse_args(flags))


@pytest.mark.parametrize("mass, damping, period", [(0.04, 0.03, 5e-4), (0.01, 0.022, 1e-3)])
def test_the_tune_command_carries_the_period_of_the_log_and_names_the_delay(
        run_cli, tmp_path, mass, damping, period):
    # A log at the device's own period: the command printed runs tune at that period (tune's
    # default is 1 ms), and says that the delay is not in an open-loop log.
    n = 2400
    force = prbs(n, 0.05, 50, seed=2) * mass / 0.01
    x = encoder(mujoco_rollout(mass, damping, force, period=period), 1e-6, 1e-6, seed=7)
    write_log(tmp_path / "log.csv", x, force, t=np.arange(n) * period)
    rc, out, err = run_cli("identify", "log.csv", "--json", "est.json")
    assert rc == 0, err
    lines = out.splitlines()
    command = [line for line in lines if line.startswith("hapticsim tune ")]
    assert len(command) == 1
    flags = command[0].split()[2:]
    assert flags[flags.index("--period") + 1] == f"{period:g}"
    params = _tune_params(flags)
    assert params.period == period
    assert params.mass == pytest.approx(mass, rel=0.02)
    assert params.device_damping == pytest.approx(damping, rel=0.05)
    delay = lines[lines.index(command[0]) + 1]
    assert delay == ("delay: not identified from an open-loop log; --delay TD sets it, in whole "
                     "periods (default 10 ms)")
    doc = json.loads((tmp_path / "est.json").read_text())
    assert doc["tune_flags"] == flags and doc["meaningful"] is True
    assert doc["device_values"]["period"] == period


def _meaningless_logs():
    # 50 ms of a small push under a coarse, noisy encoder (the damping is not determined), and
    # a force of the wrong sign (no model fits).
    n = 50
    short = 0.05 * np.sign(np.sin(2 * np.pi * 25.0 * (np.arange(n) + 0.5) * T))
    x_short = encoder(mujoco_rollout(0.01, 0.022, short), 1e-5, 2e-5, seed=5)
    force = prbs(800, 0.05, 25, seed=2)
    x = encoder(mujoco_rollout(0.01, 0.022, force), 1e-6, 1e-6, seed=7)
    return [("undetermined", x_short, short, "does not determine b"),
            ("misfit", x, -force, "the model does not fit the log")]


@pytest.mark.parametrize("name, x, force, words", _meaningless_logs(),
                         ids=lambda v: v if isinstance(v, str) and len(v) < 20 else "")
def test_a_fit_that_means_nothing_prints_no_tune_command_and_exits_3(run_cli, tmp_path, name,
                                                                   x, force, words):
    from hapticsim.cli.identify import EPILOG, EXIT_MEANINGLESS

    write_log(tmp_path / "log.csv", x, force)
    rc, out, err = run_cli("identify", "log.csv", "--json", "est.json")
    assert rc == EXIT_MEANINGLESS == 3, err
    assert words in out and "hapticsim tune" not in out and "--mass" not in out
    assert out.splitlines()[-2].startswith("no tune command: by the verdict the estimates "
                                           "mean nothing (exit status 3)")
    doc = json.loads((tmp_path / "est.json").read_text())
    assert doc["tune_flags"] is None and doc["device_values"] is None
    assert doc["meaningful"] is False
    assert "  3    the fit means nothing" in EPILOG


@pytest.mark.parametrize("engine, delta", [("discrete", 0.0), ("mujoco", 1.0)])
def test_a_simulate_csv_gives_back_the_simulated_device(run_cli, tmp_path, engine, delta):
    # simulate's force column is F_f (out of the wall): the net force on the handle is
    # F_h - F_f, its error column. The device simulated is m_D, b_D of eq. (4). The gains ring
    # (a lightly damped wall): a step and an oscillation excite m and b.
    rc, _, err = run_cli("simulate", "--engine", engine, "--duration", "0.3", "--delay",
                         "0.001", "--uncertainty", str(delta), "--stiffness", "300",
                         "--damping", "0.3", "--csv", "sim.csv")
    assert rc == 0, err
    assert (tmp_path / "sim.csv").read_text().startswith("t,x,v,force,error")
    log = read_log(tmp_path / "sim.csv")
    assert log.source == "simulate"
    truth = Params(uncertainty=delta)
    result = identify(log)
    assert result.mass == pytest.approx(truth.effective_mass, rel=1e-6)
    assert result.device_damping == pytest.approx(truth.effective_damping, rel=1e-4)
    rc, out, err = run_cli("identify", "sim.csv", "--out", "o")
    assert rc == 0, err and "a hapticsim simulate CSV: net force F_h - F_f" in out


def _good(n=200):
    force = prbs(n, 0.05, 20, seed=2)
    return mujoco_rollout(0.01, 0.022, force), force


def _bad_logs():
    x, f = _good()
    t = np.arange(x.size) * T
    jitter = t.copy()
    jitter[50] += 0.01 * T
    nan_x = x.copy()
    nan_x[7] = np.nan
    return [
        ("short", dict(x=x[:MIN_SAMPLES - 1], force=f[:MIN_SAMPLES - 1]),
         f"too short: {MIN_SAMPLES - 1} samples, the fit needs at least {MIN_SAMPLES}"),
        ("uneven", dict(x=x, force=f, t=jitter),
         "non-uniform sampling: step 50"),
        ("columns", dict(x=x, force=f, header="time,x,force"), "missing column t"),
        ("two-columns", dict(x=x, force=f, header="t,pos,f"), "missing columns x, force"),
        ("nan", dict(x=nan_x, force=f), "column x must be finite; sample 7"),
        ("constant-force", dict(x=x, force=np.full(x.size, 0.05)),
         "no excitation: the force is constant"),
        ("constant-x", dict(x=np.zeros(x.size), force=f),
         "no excitation: the position x is constant"),
        ("flexible-simulate", dict(x=x, force=f, header="t,x,v,force,error,motor_position"),
         "a hapticsim simulate CSV of a device with a flexible transmission"),
    ]


@pytest.mark.parametrize("name, kwargs, words", _bad_logs(), ids=lambda v: v
                         if isinstance(v, str) and len(v) < 20 else "")
def test_a_bad_log_is_one_line_exit_2_and_no_file(run_cli, tmp_path, name, kwargs, words):
    write_log(tmp_path / "log.csv", **kwargs)
    rc, out, err = run_cli("identify", "log.csv", "--json", "est.json")
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("error: log.csv") and "Traceback" not in err
    assert words in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["log.csv"]


@pytest.mark.parametrize("args, words", [
    (["missing.csv"], "missing.csv: cannot read the log"),
    (["text.csv"], "text.csv line 3: column x must be a number; got 'abc'"),
    (["empty.csv"], "empty.csv: empty file"),
    (["log.csv", "--coulomb", "--transmission"], "--coulomb and --transmission"),
    (["log.csv", "--json", "nowhere/est.json"], "--json: folder nowhere does not exist"),
])
def test_bad_input_of_the_command_is_one_line_exit_2_and_no_file(run_cli, tmp_path, args,
                                                                 words):
    x, f = _good()
    write_log(tmp_path / "log.csv", x, f)
    (tmp_path / "text.csv").write_text("t,x,force\n0,0,1\n0.001,abc,1\n")
    (tmp_path / "empty.csv").write_text("")
    before = sorted(p.name for p in tmp_path.rglob("*"))
    rc, out, err = run_cli("identify", *args)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err
    assert words in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_the_sampling_tolerance_is_what_the_message_states():
    x, f = _good()
    t = np.arange(x.size) * T
    t[100:] += 0.5 * SAMPLING_TOLERANCE * T          # one step off by half the tolerance: fine
    check_log(t, x, f)
    t[100:] += 1.0 * SAMPLING_TOLERANCE * T          # now by 1.5 times it: refused
    with pytest.raises(Exception, match=f"within {SAMPLING_TOLERANCE:g} of the mean"):
        check_log(t, x, f)


# -- a flexible transmission ---------------------------------------------------------------------

FLEX = dict(motor_mass=0.004, motor_damping=0.005, transmission_stiffness=300.0,
            transmission_damping=0.05, mass=0.01, device_damping=0.022)


def flexible_rollout(force):
    """The motor-side position of the two bodies joined by k_t, b_t, the force held on the motor
    (into the wall): the continuous ODE written here, integrated by scipy.signal.lsim with the
    input held (interp=False), from rest."""
    mm, bm, kt, bt, m, b = (FLEX[k] for k in ("motor_mass", "motor_damping",
                                               "transmission_stiffness", "transmission_damping",
                                               "mass", "device_damping"))
    a = np.array([[0, 1, 0, 0], [-kt / mm, -(bm + bt) / mm, kt / mm, bt / mm],
                  [0, 0, 0, 1], [kt / m, bt / m, -kt / m, -(b + bt) / m]])
    sys = signal.StateSpace(a, [[0], [1 / mm], [0], [0]], [[1, 0, 0, 0]], [[0]])
    t = np.arange(force.size) * T
    _, y, _ = signal.lsim(sys, force, t, interp=False)
    return y


@pytest.mark.slow
def test_recovers_a_flexible_transmission_from_a_motor_side_log():
    # A fast PRBS (5 ms holds) excites the resonance of k_t between the two masses (~55 Hz).
    force = prbs(2000, 0.05, 5, seed=2)
    x = encoder(flexible_rollout(force), 1e-6, 1e-6, seed=7)
    result = identify(log_of(x, force), transmission=True)
    assert_recovered(result, FLEX, within=0.05)
    assert result.verdict.startswith("determined")
    assert "transmission_stiffness" in result.device_values


@pytest.mark.slow
def test_a_slow_force_does_not_determine_the_transmission():
    # A small smooth force of a few hertz excites nothing near the resonance (a step's edge
    # would), under a coarse encoder: the two bodies move nearly as one, and the transmission's
    # damping (which acts only on their difference in velocity) is not in the log.
    t = np.arange(1500) * T
    force = 0.002 * sum(np.sin(2 * np.pi * f * t + f) for f in (1.0, 2.0, 3.0))
    x = encoder(flexible_rollout(force), 5e-6, 1e-5, seed=7)
    result = identify(log_of(x, force), transmission=True)
    assert "transmission_damping" in result.poorly_determined
    assert result.verdict.startswith("WARNING: the log does not determine")
