import math

import pytest

from hapticsim import Gains, ParameterError, Params
from hapticsim.loop.paper import CASE1, CASE2, TABLE5, paper_gains


def test_defaults_are_table1_as_given():
    # Params() is the device as given (Delta = 0) at the command line's default td = 10 ms.
    p = Params()
    assert (p.mass, p.device_damping, p.period, p.delay, p.psi, p.omega) == (
        0.01, 0.022, 0.001, 0.01, 0.5, 0.5)
    assert p.uncertainty == 0.0 and p.force == 5.0 and p.delay_samples == 10
    assert (p.effective_mass, p.effective_damping) == (p.mass, p.device_damping)
    own = Params(mass=0.04, device_damping=0.03)
    assert (own.effective_mass, own.effective_damping) == (0.04, 0.03)


@pytest.mark.parametrize("number, delay, delta", [(1, 0.0, 0.0), (2, 0.01, 1.0)])
def test_the_papers_cases_by_name(number, delay, delta):
    p = Params.case(number)
    assert (p.delay, p.uncertainty) == (delay, delta)
    assert p == Params(delay=delay, uncertainty=delta) == (CASE1, CASE2)[number - 1]
    assert p.mass == 0.01 and p.device_damping == 0.022 and p.period == 0.001
    # keywords replace the case's values and the defaults alike
    q = Params.case(number, period=0.0005, uncertainty=-0.5)
    assert (q.period, q.delay, q.uncertainty) == (0.0005, delay, -0.5)


@pytest.mark.parametrize("number", [0, 3, "2", True, 2.5])
def test_a_case_not_in_the_paper_is_refused_in_one_line(number):
    with pytest.raises(ParameterError, match=r"^case must be one of the paper's cases 1, 2; got"):
        Params.case(number)


def test_a_case_keeps_validating():
    with pytest.raises(ParameterError, match="delay must be a whole number of periods"):
        Params.case(2, delay=0.0015)


@pytest.mark.parametrize("delta, m_d, b_d", [(1.0, 0.015, 0.033), (0.0, 0.01, 0.022),
                                             (-1.0, 0.005, 0.011), (0.5, 0.0125, 0.0275)])
def test_uncertainty_of_eq4(delta, m_d, b_d):
    p = Params(uncertainty=delta)
    assert math.isclose(p.effective_mass, m_d, rel_tol=1e-12)
    assert math.isclose(p.effective_damping, b_d, rel_tol=1e-12)


@pytest.mark.parametrize("changes, words", [
    ({"mass": -0.01}, ["mass", "> 0"]),
    ({"mass": float("nan")}, ["mass", "finite"]),
    ({"device_damping": -1}, ["device_damping", ">= 0"]),
    ({"period": 0}, ["period", "> 0"]),
    ({"delay": 0.0015}, ["delay", "whole number of periods"]),
    ({"delay": -0.001}, ["delay", ">= 0"]),
    ({"uncertainty": 1.5}, ["uncertainty", "[-1, 1]"]),
    ({"psi": 1.0, "uncertainty": -1.0}, ["mass", "> 0"]),
    ({"force": 0.0}, ["force", "> 0"]),
    ({"force": float("inf")}, ["force", "finite"]),
    ({"velocity": "forward"}, ["velocity", "backward"]),
    ({"wall": "soft"}, ["wall", "one-sided"]),
    ({"quantization": -1e-6}, ["quantization", ">= 0"]),
    ({"force_limit": 0.0}, ["force_limit", "> 0"]),
    ({"mass": "heavy"}, ["mass", "real number"]),
])
def test_bad_parameters_name_the_parameter_and_rule(changes, words):
    with pytest.raises(ParameterError) as err:
        Params(**changes)
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg


@pytest.mark.parametrize("delay, period, d", [(0.01, 0.001, 10), (0.003, 0.001, 3),
                                              (0.0, 0.002, 0), (0.0009, 0.0003, 3)])
def test_delay_in_whole_periods(delay, period, d):
    assert Params(delay=delay, period=period).delay_samples == d


@pytest.mark.parametrize("k, c", [(float("nan"), 1.0), (1.0, float("inf")), (-1.0, 1.0),
                                  (1.0, -0.1)])
def test_bad_gains(k, c):
    with pytest.raises(ParameterError, match="stiffness|damping"):
        Gains(k, c)


def test_frozen():
    with pytest.raises(AttributeError):
        Params().mass = 1.0


@pytest.mark.parametrize("name, K, B", [("zn", 12, 1000), ("ga", 4.26, 810.30),
                                        ("mpso", 10.04, 1245.7)])
def test_table5_mapping(name, K, B):
    # docs/loop.md: the paper's K is the damping c, its B the stiffness k.
    g = paper_gains(name)
    assert (g.damping, g.stiffness) == (K, B)
    assert TABLE5[name].gains == Gains.from_paper(K=K, B=B)


# The loop's linearity, decided once (hapticsim.loop.linearity): each element alone, and the
# linear part the root test describes.
@pytest.mark.parametrize("changes, element, decides", [
    ({"coulomb": 0.1}, "Coulomb friction", True),
    ({"passivity_control": "tdpa"}, "passivity control", True),
    ({"quantization": 1e-5}, "quantisation", False),
    ({"force_limit": 2.0}, "force limit", False),
    ({"wall": "one-sided"}, "one-sided wall", False),
])
def test_each_nonlinear_element_is_named_once(changes, element, decides):
    p = Params(**changes)
    assert [n.element for n in p.nonlinearities] == [element]
    assert not p.linear and p.rollouts_decide is decides
    assert (p.rollout_reason != "") is decides
    lin = p.linear_part()
    assert lin.linear and lin == Params()
    assert p.linear_part(keep=(element,)) == p


def test_the_paper_loop_is_linear_and_its_own_linear_part():
    p = Params()
    assert p.linear and not p.rollouts_decide and p.nonlinearities == ()
    assert p.linear_part() == p


def test_linear_part_keeps_only_what_it_is_told():
    p = Params(coulomb=0.2, passivity_control="tdpa", quantization=1e-5)
    kept = p.linear_part(keep=("passivity control",))
    assert kept == Params(passivity_control="tdpa")
    assert p.linear_part() == Params()
    assert p.rollout_reason == "Coulomb friction f_c = 0.2 N and passivity control tdpa"
    # local damping is a linear law: the linear part keeps it
    ld = Params(coulomb=0.2, passivity_control="local-damping", local_damping=3.0)
    assert ld.linear_part() == Params(passivity_control="local-damping", local_damping=3.0)
    assert ld.rollout_reason == "Coulomb friction f_c = 0.2 N"
    with pytest.raises(ParameterError, match="keep must name elements of"):
        p.linear_part(keep=("friction",))


@pytest.mark.parametrize("kw, message", [
    ({"velocity_filter": "first-order", "velocity_cutoff": 500.0},
     "velocity_cutoff must be below the Nyquist frequency 1 / (2 T) = 500 Hz; got 500 Hz"),
    ({"velocity_filter": "butterworth2", "velocity_cutoff": 900.0}, "below the Nyquist"),
    ({"velocity_filter": "first-order", "velocity_cutoff": -5.0}, "velocity_cutoff must be > 0"),
    ({"velocity_filter": "first-order"}, "needs velocity_cutoff"),
    ({"velocity_cutoff": 50.0}, "velocity_cutoff applies only with a velocity_filter"),
    ({"velocity_filter": "first-order", "velocity_cutoff": 50.0, "velocity": "true"},
     "velocity must be 'backward'"),
    ({"velocity_filter": "second-order", "velocity_cutoff": 50.0},
     "velocity_filter must be one of"),
    ({"amplifier_bandwidth": 0.0}, "amplifier_bandwidth must be > 0, got 0"),
    ({"amplifier_bandwidth": -10.0}, "amplifier_bandwidth must be > 0"),
    ({"amplifier_bandwidth": float("nan")}, "amplifier_bandwidth must be finite"),
    ({"motor_mass": 0.005}, "motor_mass is set, transmission_stiffness is not"),
    ({"transmission_stiffness": 1e4}, "transmission_stiffness is set, motor_mass is not"),
    ({"motor_mass": -0.005, "transmission_stiffness": 1e4}, "motor_mass must be > 0"),
    ({"motor_mass": 0.005, "transmission_stiffness": 0.0}, "transmission_stiffness must be > 0"),
    ({"motor_mass": 0.005, "transmission_stiffness": 1e4, "motor_damping": -1.0},
     "motor_damping must be >= 0"),
    ({"motor_mass": 0.005, "transmission_stiffness": 1e4, "transmission_damping": -0.1},
     "transmission_damping must be >= 0"),
    ({"motor_damping": 0.1}, "motor_damping applies only with a flexible transmission"),
    ({"transmission_damping": 0.1}, "transmission_damping applies only with a flexible"),
    ({"coulomb": 0.1, "amplifier_bandwidth": 100.0}, "coulomb friction cannot be combined"),
    ({"coulomb": 0.1, "motor_mass": 0.005, "transmission_stiffness": 1e4},
     "coulomb friction cannot be combined"),
])
def test_device_effects_refuse_bad_values_in_one_line(kw, message):
    with pytest.raises(ParameterError) as info:
        Params(**kw)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_device_effects_are_named_and_make_the_loop_general_but_linear():
    p = Params(velocity_filter="first-order", velocity_cutoff=50.0, amplifier_bandwidth=200.0,
               motor_mass=0.005, transmission_stiffness=1e4)
    assert p.linear and not p.rollouts_decide and p.general_loop
    assert p.hardware == ("first-order velocity filter at 50 Hz", "amplifier bandwidth 200 Hz",
                          "transmission m_m = 0.005 kg, b_m = 0 N s/m, k_t = 10000 N/m, "
                          "b_t = 0 N s/m")
    assert Params().hardware == () and not Params().general_loop
    assert Params(passivity_control="local-damping").general_loop


def test_the_case_docstring_examples_run():
    import doctest

    import hapticsim.loop.params

    result = doctest.testmod(hapticsim.loop.params)
    assert result.attempted >= 2 and result.failed == 0
