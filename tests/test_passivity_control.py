"""Passivity control of the sampled wall: the observer's energy is the exact work at the port, the
energy-bounding reservoir never goes negative, a wall that never runs short of energy is left
untouched, and the paper's Table 5 pairs stay bounded with energy bounding on both engines."""

import json

import numpy as np
import pytest

from hapticsim import Params, simulate
from hapticsim.paper import TABLE5
from hapticsim.params import ParameterError
from hapticsim.passivity_control import TDPA

TABLE5_GAINS = [(r.gains.stiffness, r.gains.damping) for r in TABLE5.values()]


@pytest.mark.parametrize("engine", ["discrete", "mujoco"])
@pytest.mark.parametrize("p", [Params(passivity_control="tdpa"),
                               Params(passivity_control="tdpa", delay=0.002, uncertainty=-0.5,
                                      mass=0.05, device_damping=0.1)], ids=["case2", "other"])
def test_observer_energy_is_the_exact_work_of_the_held_force(engine, p):
    tr = simulate(p, TABLE5_GAINS + [(30.0, 0.8)], engine=engine, duration=0.3)
    # The work of the force held over [t_j, t_j+1) is F_j (x_j+1 - x_j), whatever the motion
    # inside the period: the observer must be its running sum (before the PC's own sample).
    work = np.cumsum(tr.force[:, :-1] * np.diff(tr.x, axis=1), axis=1)
    ok = ~tr.diverged
    np.testing.assert_allclose(tr.energy[ok, 1:], work[ok], rtol=1e-9,
                               atol=1e-12 * np.abs(work[ok]).max())


def test_tdpa_damper_acts_only_on_an_energy_deficit_and_is_capped():
    p = Params(passivity_control="tdpa")
    tr = simulate(p, TABLE5_GAINS, engine="discrete", duration=0.5)
    acting = tr.pc_damping > 0
    assert acting.any()
    assert np.all(tr.energy[acting] < 0)
    assert tr.pc_damping.max() <= p.plant_mass / p.period * (1 + 1e-12)
    pc = TDPA(p, 2)
    pc.energy[:] = [-1e-3, 1e-3]
    f, alpha = pc.force(np.array([1.0, 1.0]), np.array([0.1, 0.1]))
    assert alpha[1] == 0.0 and alpha[0] == pytest.approx(min(1e-3 / (1e-3 * 0.01), 15.0))


@pytest.mark.parametrize("p", [Params(passivity_control="eba"),
                               Params(passivity_control="eba", delay=0.0, uncertainty=0.0),
                               Params(passivity_control="eba", delay=0.004, mass=0.2,
                                      device_damping=0.5, period=0.002, uncertainty=0.5)],
                         ids=["case2", "case1", "heavy"])
def test_the_reservoir_is_never_negative(p):
    k = np.geomspace(10.0, 5000.0, 7)
    gains = np.column_stack([k, np.linspace(0.1, 12.0, 7)])
    tr = simulate(p, gains, engine="discrete", duration=0.5)
    assert tr.energy.min() >= -1e-12
    # And the reservoir is what it says: the port's work plus the damping's lower bound.
    dx = np.diff(tr.x, axis=1)
    ref = np.cumsum(tr.force[:, :-1] * dx + p.plant_damping * dx ** 2 / p.period, axis=1)
    np.testing.assert_allclose(tr.energy[:, 1:], ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("control", ["tdpa", "eba"])
def test_a_wall_that_never_runs_short_is_left_untouched(control):
    # Soft stable walls absorb energy from the first sample on: neither controller acts, and
    # MuJoCo gives the plain loop's bits.
    gains = [(20.0, 0.5), (5.0, 0.8)]
    plain = simulate(Params(), gains, engine="mujoco", duration=0.5)
    tr = simulate(Params(passivity_control=control), gains, engine="mujoco", duration=0.5)
    assert np.all(tr.pc_damping == 0)
    for name in ("x", "force", "command", "error"):
        assert np.array_equal(getattr(tr, name), getattr(plain, name)), name


@pytest.mark.parametrize("engine", ["discrete", "mujoco"])
def test_table5_pairs_bounded_with_energy_bounding(engine):
    plain = simulate(Params(), TABLE5_GAINS, engine=engine, duration=2.0)
    assert plain.diverged.all()
    tr = simulate(Params(passivity_control="eba"), TABLE5_GAINS, engine=engine, duration=2.0)
    assert not tr.diverged.any()
    assert np.abs(tr.x).max() < 0.5 and np.abs(tr.force).max() < 300.0


def test_linear_engine_refuses_passivity_control():
    with pytest.raises(ParameterError, match="passivity_control must be none"):
        simulate(Params(passivity_control="eba"), [(10.0, 0.1)], engine="tf")
    with pytest.raises(ParameterError, match="passivity_control must be one of"):
        Params(passivity_control="pid")


def test_simulate_cli_energy_outputs(run_cli, tmp_path):
    rc, out, err = run_cli("simulate.py", "--paper-gains", "zn", "--passivity-control", "eba",
                           "--engine", "discrete", "--duration", "0.5", "--json", "e.json",
                           "--csv", "e.csv", "--plot", "e.png")
    assert rc == 0, err
    doc = json.loads((tmp_path / "e.json").read_text())
    pa = doc["passivity"]["discrete"]
    assert pa["control"] == "eba" and pa["energy_min"] >= -1e-12 and pa["corrected_samples"] > 0
    assert doc["stability"]["applies"] is False
    head = (tmp_path / "e.csv").read_text().splitlines()[0]
    assert head == "t,x,v,force,error,energy,correction"
    assert (tmp_path / "e_energy.png").read_bytes()[:4] == b"\x89PNG"
    assert "reservoir min" in out


@pytest.mark.slow
def test_passivity_report_command(run_cli, tmp_path):
    rc, out, err = run_cli("passivity_study.py", "--engine", "discrete", "--duration", "0.5",
                           "--samples", "300", "--points", "3", "--quiet")
    assert rc == 0, err
    doc = json.loads((tmp_path / "reports" / "passivity_reproduction.json").read_text())
    md = (tmp_path / "reports" / "passivity_reproduction.md").read_text()
    assert len(doc["table5"]) == 9 and len(doc["springs"]) == 36 and len(doc["zwidth"]) == 6
    eba = [r for r in doc["table5"] if r["control"] == "eba"]
    assert all(r["bounded"] for r in eba) and "Table 5 pairs bounded: none 0 of 3" in out
    assert "## 4. The goal" in md
