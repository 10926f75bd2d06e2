import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from hapticsim import Params
from hapticsim.plants import mjcf as hm
from hapticsim.plants.mjcf import ModelIndex, load_model, model_path

# MJCF elements that have no name attribute in the schema, or are settings rather than things.
UNNAMED = {"mujoco", "compiler", "option", "flag", "visual", "quality", "global", "headlight",
           "asset", "worldbody", "actuator", "sensor", "inertial", "custom"}


@pytest.mark.parametrize("delta", [-1.0, -0.3, 0.0, 0.5, 1.0])
@pytest.mark.parametrize("mass, damping", [(0.01, 0.022), (0.2, 1.5)])
def test_compiled_mass_and_damping(mass, damping, delta):
    p = Params(mass=mass, device_damping=damping, uncertainty=delta)
    model = load_model(p)
    idx = ModelIndex.of(model)
    assert idx.mass(model) == pytest.approx(mass * (1 + 0.5 * delta), rel=1e-12)
    assert idx.damping(model) == pytest.approx(damping * (1 + 0.5 * delta), rel=1e-12)
    # The dynamics see that mass: the joint-space inertia is m_D, with no armature.
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.M.ravel()[0] == pytest.approx(p.effective_mass, rel=1e-12)


def test_model_file_defaults_are_table1():
    model = mujoco.MjModel.from_xml_path(model_path())
    idx = ModelIndex.of(model)
    assert idx.mass(model) == 0.01 and idx.damping(model) == 0.022
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.nq == 1 and model.nv == 1 and model.nu == 2


def test_timestep_and_wall_follow_params():
    model = load_model(Params(period=0.0005, delay=0.001, wall_position=0.02, uncertainty=1.0),
                       substeps=2)
    assert model.opt.timestep == pytest.approx(0.00025)
    assert model.body("wall").pos[0] == pytest.approx(0.02)


def test_wall_makes_no_contact_force():
    model = load_model(Params.case(2))
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)


@pytest.mark.parametrize("name", ["haptic_slider.xml", "phantom_premium.xml"])
def test_every_element_named(name):
    tree = ET.parse(model_path(name))
    # A fixed tendon's <joint joint="..."/> entries are references to named joints.
    members = {id(el) for fixed in tree.iter("fixed") for el in fixed}
    unnamed = [el.tag for el in tree.iter() if el.tag not in UNNAMED | {"tendon", "keyframe"}
               and "name" not in el.attrib and id(el) not in members]
    assert unnamed == []
    tags = {el.tag for el in tree.iter()}
    assert {"camera", "light", "joint", "motor"} <= tags


def test_mujoco_warnings_are_python_warnings_not_a_log_file(tmp_path):
    """A NaN state makes MuJoCo warn; the warning reaches Python and no MUJOCO_LOG.TXT is left."""
    import subprocess
    import sys

    code = ("import warnings, mujoco, hapticsim.plants.mjcf as hm\n"
            "from hapticsim import Params\n"
            "from hapticsim.plants.mujoco_warnings import MujocoWarning\n"
            "m = hm.load_model(Params()); d = mujoco.MjData(m)\n"
            "d.qpos[0] = float('nan')\n"
            "with warnings.catch_warnings(record=True) as caught:\n"
            "    warnings.simplefilter('always')\n"
            "    mujoco.mj_step(m, d)\n"
            "print([str(w.message) for w in caught if w.category is MujocoWarning])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, check=True).stdout
    assert "MuJoCo: Nan, Inf or huge value in QPOS" in out
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


#: Changes of Params that the compiled model does not hold (the engine applies them)...
_ENGINE_ONLY = [{"force": 2.0}, {"delay": 0.0}, {"initial_position": 0.001},
                {"velocity": "true"}, {"quantization": 1e-6}, {"force_limit": 3.0},
                {"wall": "one-sided"}, {"force_profile": "ramp", "ramp_time": 0.02},
                {"psi": 0.3}, {"passivity_control": "tdpa"},
                {"velocity_filter": "first-order", "velocity_cutoff": 50.0},
                {"coulomb": 0.2}]
#: ... and changes it does hold.
_MODEL = [{"mass": 0.02}, {"device_damping": 0.03}, {"uncertainty": 1.0}, {"hand_mass": 0.01},
          {"hand_damping": 0.01}, {"hand_stiffness": 10.0}, {"period": 0.0005},
          {"wall_position": 0.001}, {"amplifier_bandwidth": 100.0},
          {"motor_mass": 0.005, "transmission_stiffness": 1e4}]


@pytest.mark.parametrize("change, same", [(c, True) for c in _ENGINE_ONLY]
                         + [(c, False) for c in _MODEL], ids=lambda v: str(v))
def test_parameter_sets_share_a_compiled_model_when_their_mjcf_is_the_same(change, same):
    # The reference: the MJCF that the parameters write (MjSpec.to_xml) is the same or not.
    from hapticsim.engines.mujoco import cached_model

    a, b = Params(), Params(**change)
    assert (hm.load_spec(a).to_xml() == hm.load_spec(b).to_xml()) is same
    assert (cached_model(a) is cached_model(b)) is same


@pytest.mark.parametrize("friction, same", [("events", True), ("constraint", False)])
def test_the_friction_force_is_in_the_model_under_mujocos_constraint_only(friction, same):
    from hapticsim.engines.mujoco import cached_model

    a, b = Params(coulomb=0.2), Params(coulomb=0.3)
    xml = [hm.load_spec(p, substeps=10, friction=friction).to_xml() for p in (a, b)]
    assert (xml[0] == xml[1]) is same
    assert (cached_model(a, 10, friction) is cached_model(b, 10, friction)) is same
    assert cached_model(a, 10, friction) is not cached_model(a, 1, friction)
