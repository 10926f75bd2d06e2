"""A user's device through the MJCF convention: the slider bit for bit, the effective mass of a
2-link arm against its closed form, the linearised prediction against rollouts, and the one-line
errors of a model that breaks the convention."""

import json
from pathlib import Path

import numpy as np
import pytest

from hapticsim import Params, compute_metrics, simulate, stability
from hapticsim.analysis.regime import classify
from hapticsim.loop.params import ParameterError
from hapticsim.plants.device import effective_dynamics, linearised, load_device
from hapticsim.plants.mjcf import model_path

ARM = Path(__file__).parent / "fixtures" / "planar_arm.xml"
L1, L2 = 0.2, 0.15
M1, M2, IZ1, IZ2 = 0.05, 0.03, 2e-5, 1e-5
ARMATURE, DAMPING = np.array([1e-4, 5e-5]), np.array([0.002, 0.001])


@pytest.mark.parametrize("p", [Params.case(2), Params(delay=0.0, uncertainty=1.0),
                               Params(velocity="true", delay=0.002, uncertainty=1.0),
                               Params(quantization=1e-5, force_limit=20.0, wall="one-sided",
                                      delay=0.001, wall_position=0.001, uncertainty=-0.4)],
                         ids=["case2", "td0", "true-velocity", "nonlinear-options"])
@pytest.mark.parametrize("engine", ["mujoco", "discrete"])
def test_the_slider_through_the_model_path_gives_the_same_bits(p, engine):
    gains = [(30.0, 0.8), (300.0, 3.0), (1000.0, 12.0)]
    a = simulate(p, gains, engine=engine, duration=0.2)
    b = simulate(p, gains, engine=engine, duration=0.2, model=model_path())
    for name in ("x", "v", "force", "command", "error"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.diverged_index, b.diverged_index)


def closed_form(q, n):
    """m_eff, b_eff of the point-mass 2-link arm, written out by hand."""
    q1, q2 = q
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
    j1 = np.array([[-L1 * s1, 0.0], [L1 * c1, 0.0]])               # elbow point
    j2 = np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])
    m = (M1 * j1.T @ j1 + M2 * j2.T @ j2 + IZ1 * np.array([[1.0, 0], [0, 0]])
         + IZ2 * np.ones((2, 2)) + np.diag(ARMATURE))
    j = np.asarray(n[:2]) @ j2
    w = np.linalg.solve(m, j)
    m_eff = 1.0 / (j @ w)
    return m_eff, m_eff ** 2 * (w @ (DAMPING * w))


@pytest.mark.parametrize("q", [(0.3, 1.2), (-0.7, 0.4), (1.1, 2.3), (0.0, 0.05)])
def test_effective_mass_of_a_two_link_arm_against_the_closed_form(q):
    dev = load_device(ARM, Params(uncertainty=0.0))
    for n in ([0.6, 0.8, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]):
        n = np.array(n)
        d = type(dev)(**{**dev.__dict__, "wall_normal": n})
        m_eff, b_eff, _ = effective_dynamics(d, q)
        ref_m, ref_b = closed_form(q, n)
        assert m_eff == pytest.approx(ref_m, rel=1e-10)
        assert b_eff == pytest.approx(ref_b, rel=1e-10)


def test_uncertainty_scales_inertia_and_damping():
    nominal = effective_dynamics(load_device(ARM, Params(uncertainty=0.0)))
    worst = effective_dynamics(load_device(ARM, Params(uncertainty=1.0, psi=0.5, omega=0.2)))
    assert worst[0] == pytest.approx(1.5 * nominal[0], rel=1e-12)
    # b_eff = m_eff^2 j M^-1 D M^-1 j^T: M and m_eff scale alike, D by 1.2.
    assert worst[1] == pytest.approx(1.2 * nominal[1], rel=1e-12)


@pytest.mark.slow
def test_linearised_prediction_against_rollouts_for_small_motions():
    # A 0.1 N push moves the end effector millimetres: the arm is linear there, and the 1-DOF
    # root test with m_eff and b_eff predicts every rollout away from the boundary.
    from hapticsim.analysis.regime import decide

    p = Params(uncertainty=0.0, force=0.1, delay=0.002)
    lp = linearised(p, ARM)
    k = np.geomspace(5.0, 3000.0, 10)
    c = np.geomspace(0.02, 3.0, 6)
    K, C = (a.ravel() for a in np.meshgrid(k, c))
    rho = stability(lp, stiffness=K, damping=C).spectral_radius
    # The device is slow (m_eff / b_eff ~ 0.5 s): its modes sit near z = 1 on this grid.
    keep = (rho < 0.999) | (rho > 1.001)
    gains = np.column_stack([K[keep], C[keep]])
    first = []

    def runs(i, d):
        tr = simulate(p, gains if i is None else gains[i], engine="mujoco", duration=d,
                      model=ARM)
        first.append(tr)
        return tr

    reg, _ = decide(runs, 2.0, cap=8.0)
    tr = first[0]                                 # the 2 s runs of every pair
    expect = np.where(rho[keep] < 1.0, "settles", "diverges")
    # Every verdict the rollouts give is the root test's. Within 2 s a slow wall (an error
    # not yet in the band over the last quarter, a growth not yet doubling) is undecided,
    # never given the wrong verdict; extended up to 8 s, every one is decided.
    short = classify(tr)
    assert short.decided.sum() >= 0.7 * keep.sum()
    assert np.array_equal(short.label[short.decided], expect[short.decided])
    assert keep.sum() >= 40 and reg.decided.all() and np.array_equal(reg.label, expect)
    # And the responses themselves agree to a few percent where they settle.
    ref = simulate(p, np.column_stack([K[keep], C[keep]]), engine="discrete", duration=2.0,
                   model=ARM)
    ok = expect == "settles"
    err = np.abs(tr.x - ref.x).max(axis=1) / np.abs(ref.x).max(axis=1)
    assert np.median(err[ok]) < 0.05


def test_a_large_push_leaves_the_linearisation():
    # 1 N on a 20 N/m wall: 5 cm into the wall, far enough for the arm's inertia to change; the
    # linearised loop settles, the arm does not follow it.
    p = Params(uncertainty=0.0, force=1.0, delay=0.002)
    g = [(20.0, 0.2)]
    arm = simulate(p, g, engine="mujoco", duration=1.0, model=ARM)
    lin = simulate(p, g, engine="discrete", duration=1.0, model=ARM)
    assert np.abs(arm.x - lin.x).max() > 0.2 * np.abs(lin.x).max()


def _variant(tmp_path, old, new):
    text = ARM.read_text()
    assert old in text
    path = tmp_path / "variant.xml"
    path.write_text(text.replace(old, new))
    return path


BROKEN = [
    ('<site name="end_effector"', '<site name="tip"', "no site named 'end_effector'"),
    ('<numeric name="wall_normal" data="0.6 0.8 0"/>', "", "wall_normal"),
    ('<numeric name="wall_point" data="0.20167787807527665 0.20872828932287607 0"/>',
     '<numeric name="wall_point" data="0 0"/>', "must hold 3 finite numbers"),
    ('<motor name="elbow_motor" joint="elbow" gear="2" ctrlrange="-10 10"/>', "",
     "1 motors for 2 joints"),
    ('<motor name="elbow_motor" joint="elbow"', '<motor name="elbow_motor" joint="shoulder"',
     "joint 'shoulder' has two motors"),
    ('<motor name="elbow_motor" joint="elbow" gear="2" ctrlrange="-10 10"/>',
     '<position name="elbow_motor" joint="elbow" kp="1"/>', "is not a motor on a joint or a fixed"),
    ('<joint name="elbow" type="hinge"', '<joint name="elbow" type="ball"',
     "is not a hinge or slide joint"),
    ('<actuator>', '<actuator>\n    <motor name="hand" joint="shoulder" gear="1"/>',
     "'hand' does not push the end effector along wall_normal"),
    ("<mujoco model", "<mujoco modl", "not a valid MJCF file"),
]


@pytest.mark.parametrize("old, new, words", BROKEN)
def test_convention_errors_name_what_is_missing(tmp_path, old, new, words):
    path = _variant(tmp_path, old, new)
    with pytest.raises(ParameterError) as exc:
        load_device(path, Params.case(2))
    msg = str(exc.value)
    assert words in msg and "\n" not in msg and str(path) in msg


@pytest.mark.parametrize("kw, name", [({"coulomb": 0.1}, "coulomb"),
                                      ({"initial_position": 0.01}, "initial_position"),
                                      ({"hand_mass": 0.1}, "hand_mass")])
def test_loop_options_the_model_path_does_not_take(kw, name):
    with pytest.raises(ParameterError, match=f"{name} must be 0 with device model"):
        load_device(ARM, Params(**kw))


def test_simulate_cli_reports_the_device(run_cli, tmp_path):
    rc, out, err = run_cli("simulate.py", "--model", ARM, "--force", "0.1", "--delay", "0.002",
                           "--uncertainty", "0", "--stiffness", "100", "--damping", "0.5",
                           "--engine", "mujoco", "--duration", "4", "--json", "d.json")
    assert rc == 0, err
    doc = json.loads((tmp_path / "d.json").read_text())
    dev = doc["device"]
    assert set(dev) >= {"site", "wall_normal", "contact_configuration", "effective_mass",
                        "effective_damping"}
    ref_m, ref_b = closed_form((0.3, 1.2), [0.6, 0.8, 0.0])
    assert dev["effective_mass"] == pytest.approx(ref_m, rel=1e-10)
    assert dev["contact_configuration"] == [0.3, 1.2] and dev["wall_normal"] == [0.6, 0.8, 0.0]
    assert "linearised prediction" in doc["stability"]["note"] and doc["regime"] == "settles"
    rc, _, err = run_cli("simulate.py", "--model", tmp_path / "missing.xml")
    assert rc == 2 and len(err.strip().splitlines()) == 1
    # The library names the device model; the command line, the flag the user typed.
    assert f"--model {tmp_path / 'missing.xml'}: no such file" in err


def test_linearised_is_the_slider_itself_and_idempotent():
    for p in (Params.case(2), Params(uncertainty=-0.3, delay=0.002)):
        assert linearised(p, model_path()) == p
    p = Params(uncertainty=1.0, psi=0.5, omega=0.2, force=0.1)
    lp = linearised(p, ARM)
    assert linearised(lp, ARM) == lp
    # eq. (4) on the 1-DOF linearisation is the device's own scaling at that Delta.
    m_eff, b_eff, _ = effective_dynamics(load_device(ARM, p))
    assert lp.effective_mass == pytest.approx(m_eff, rel=1e-12)
    assert lp.effective_damping == pytest.approx(b_eff, rel=1e-12)


@pytest.mark.slow
def test_tune_map_and_sweep_take_the_model(run_cli, tmp_path):
    common = ["--model", ARM, "--force", "0.1", "--uncertainty", "0", "--delay", "0.002"]
    rc, out, err = run_cli("tune.py", *common, "--engine", "mujoco", "--method", "mpso",
                           "--population", "6", "--iterations", "2", "--quiet", "--out", "t")
    assert rc == 0, err
    doc = json.loads((tmp_path / "t/results.json").read_text())
    ref_m, _ = closed_form((0.3, 1.2), [0.6, 0.8, 0.0])
    assert doc["device"]["effective_mass"] == pytest.approx(ref_m, rel=1e-10)
    assert doc["params"]["mass"] == pytest.approx(ref_m, rel=1e-10)   # the linearisation
    rec = doc["recommended"]
    # The recommended pair's MuJoCo ITAE is the device's own.
    p = Params(uncertainty=0.0, force=0.1, delay=0.002)
    tr = simulate(p, [(rec["stiffness"], rec["damping"])], engine="mujoco", duration=0.3,
                  model=ARM)
    assert rec["metrics"]["itae"] == pytest.approx(compute_metrics(tr).itae[0], rel=1e-12)
    assert "linearisation along the wall normal" in " ".join(out.split())
    rc, out, err = run_cli("map.py", *common, "--empirical", "3", "--samples", "1500",
                           "--json", "m.json")
    assert rc == 0, err
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["device"]["wall_normal"] == [0.6, 0.8, 0.0] and m["empirical_agreement"]["total"] == 9
    # sweep sets td and Delta with its own --delays and --deltas (it refuses --delay).
    rc, out, err = run_cli("sweep.py", "--model", ARM, "--force", "0.1", "--deltas", "0",
                           "--delays", "0.002",
                           "--population", "4", "--iterations", "2", "--quiet", "--csv", "s.csv",
                           "--png", "s.png", "--zwidth-png", "z.png")
    assert rc == 0, err
