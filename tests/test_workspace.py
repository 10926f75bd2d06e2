"""A device's wall across its workspace: the linearised analysis point by point, checked on
MuJoCo, and the robust gains for every point."""

import json

import pytest

from hapticsim import Params, simulate
from hapticsim.loop.params import ParameterError
from hapticsim.plants.device import at_contact, effective_dynamics, load_device
from hapticsim.plants.mjcf import model_path
from hapticsim.studies.workspace import study_workspace

PHANTOM = model_path("phantom_premium.xml")
POINTS = [((0.0, 0.1, 0.3), (0, -1, 0)), ((0.4, 0.3, 0.5), (0, -1, 0)),
          ((-0.5, -0.2, 0.9), (1, 0, 0))]


@pytest.fixture(scope="module")
def study():
    return study_workspace(PHANTOM, Params(uncertainty=0.0, delay=0.001, force=1.0), POINTS,
                           max_penetration=0.005)


def test_each_point_is_its_own_linearisation(study):
    dev = load_device(PHANTOM, Params(uncertainty=0.0, delay=0.001, force=1.0))
    for pt, (q, n) in zip(study.points, POINTS):
        m_eff, b_eff, _ = effective_dynamics(at_contact(dev, q, n))
        assert pt.effective_mass == pytest.approx(m_eff, rel=1e-12)
        # With no device damping the loop scales with the mass: k_max / m_eff is one number.
        assert b_eff == 0.0
    ratio = [pt.max_stable_stiffness / pt.effective_mass for pt in study.points]
    assert max(ratio) / min(ratio) - 1 < 1e-4
    # The masses differ across the workspace, and so do the walls.
    masses = [pt.effective_mass for pt in study.points]
    assert max(masses) / min(masses) > 1.2


def test_tuned_gains_hold_the_push_and_agree_with_mujoco(study):
    for pt in study.points:
        assert pt.itae_gains[0] >= 1.0 / 0.005 * (1 - 1e-9)        # F_h / max_penetration
        assert pt.mujoco_regime == "settles"
        assert pt.mujoco_itae == pytest.approx(pt.itae, rel=0.02)


def test_robust_gains_settle_everywhere_and_bound_every_point(study):
    k, c = study.robust_gains
    assert k >= 200.0 * (1 - 1e-9)
    for (itae, regime), pt in zip(study.robust_mujoco, study.points):
        assert regime == "settles"
        assert itae <= study.robust_itae * 1.02 and itae >= pt.itae * (1 - 1e-3)


def test_the_hand_pushes_along_each_point_normal():
    p = Params(uncertainty=0.0, delay=0.0, force=1.0)
    dev = load_device(PHANTOM, p)
    for q, n in POINTS:
        placed = at_contact(dev, q, n)
        # No wall (k = c = 0): the tip starts moving along the normal only.
        tr = simulate(p, [(0.0, 0.0)], engine="mujoco", duration=0.005, model=placed)
        assert tr.x[0, -1] > 0
        assert placed.q0.tolist() == list(q)


def test_bad_points_are_one_line_errors():
    dev = load_device(PHANTOM, Params.case(2))
    with pytest.raises(ParameterError, match="3 finite joint positions"):
        at_contact(dev, (0.0, 0.1), (0, -1, 0))
    with pytest.raises(ParameterError, match="not all 0"):
        at_contact(dev, (0.0, 0.1, 0.3), (0, 0, 0))
    with pytest.raises(ParameterError, match="at least one"):
        study_workspace(PHANTOM, Params.case(2), [])


@pytest.mark.slow
def test_workspace_command(run_cli, tmp_path):
    rc, out, err = run_cli("workspace.py", "--model", PHANTOM, "--json", "w.json", "--csv",
                           "w.csv", "--png", "w.png")
    assert rc == 0, err
    doc = json.loads((tmp_path / "w.json").read_text())
    assert len(doc["points"]) == 3 and "robust gains for every point" in out
    from hapticsim.loop.params import Params
    from hapticsim.output.scenario import Scenario, file_sha256

    scenario = Scenario.from_dict(doc["scenario"])        # the device file by path and hash
    assert scenario.params == Params.from_dict(doc["params"])
    assert scenario.model_sha256 == file_sha256(PHANTOM) and scenario.engine == "mujoco"
    assert (tmp_path / "w.png").read_bytes()[:4] == b"\x89PNG"
    rc, _, err = run_cli("workspace.py", "--model", PHANTOM, "--point", "0,1:0,1,0")
    assert rc == 2 and "--point must give 3 joint positions" in err


def test_the_first_line_says_the_effective_masses_the_table_shows(run_cli, tmp_path):
    rc, out, err = run_cli("workspace.py", "--model", PHANTOM, "--duration", "0.1", "--json",
                           "w.json", "--csv", "w.csv", "--png", "w.png")
    assert rc == 0, err
    masses = [p["effective_mass"] * 1e3 for p in
              json.loads((tmp_path / "w.json").read_text())["points"]]
    first = " ".join(out[:out.index("\n point")].split())
    # Not the 1-DOF default m_D = 0.01 kg: the device's own range along the points' normals.
    assert "m_D" not in first
    assert f"m_eff = {min(masses):.4g} to {max(masses):.4g} g" in first
    assert max(masses) > 1.2 * min(masses)


def test_every_tuned_wall_keeps_the_gain_margin(study):
    # Each point's wall and the robust pair stay exactly stable while k grows by G (the
    # default 2), at each point's own linearisation.
    from hapticsim.tuning.objective import DEFAULT_GAIN_MARGIN

    from hapticsim.analysis.stability import stable
    from hapticsim.plants.device import linearised

    p = Params(uncertainty=0.0, delay=0.001, force=1.0)
    dev = load_device(PHANTOM, p)
    g = study.gain_margin
    assert g == DEFAULT_GAIN_MARGIN and study.to_dict()["gain_margin"] == g
    for pt, (q, n) in zip(study.points, POINTS):
        lp = linearised(p, at_contact(dev, q, n))
        for k, c in (pt.itae_gains, study.robust_gains):
            assert stable(lp, g * k, c)
        assert pt.itae_gains[0] <= pt.max_stable_stiffness / g


def test_a_gain_margin_below_one_is_refused():
    with pytest.raises(ParameterError, match="gain_margin must be a finite number >= 1"):
        study_workspace(PHANTOM, Params(uncertainty=0.0, delay=0.001, force=1.0), POINTS[:1],
                        gain_margin=0.5)


@pytest.mark.parametrize("value", ["0.5", "nan", "inf"])
def test_the_gain_margin_flag_is_refused_below_one(run_cli, tmp_path, value):
    rc, _, err = run_cli("workspace.py", "--model", PHANTOM, "--gain-margin", value,
                         "--json", "w.json")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "--gain-margin must be a finite number >= 1" in err
    assert not (tmp_path / "w.json").exists()
