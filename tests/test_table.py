"""The tables' header (names over units in brackets) and the spectral radius as printed."""

import pytest

from hapticsim.cli._table import header, radius


def test_the_units_sit_in_brackets_under_their_names():
    names, units = header([("k", "N/m", 8), ("F_h/k", "m", 8), ("gap", "", 6)],
                          lead=("method", 7))
    assert names == "method        k   F_h/k   gap"
    assert units == "          [N/m]     [m]"
    # Each unit ends where its name ends (both right-aligned in the column).
    for name, unit in (("k", "[N/m]"), ("F_h/k", "[m]")):
        assert names.index(name) + len(name) == units.index(unit) + len(unit)


def test_a_column_is_widened_to_hold_its_name_and_unit():
    names, units = header([("ITAE discrete", "N s^2", 5)])
    assert names == " ITAE discrete" and units == "       [N s^2]"


@pytest.mark.parametrize("rho, digits, words", [
    (0.997802, 6, "0.997802"),
    (1.077713, 6, "1.077713"),
    (1.0, 6, "1"),
    (1 + 1.2e-9, 6, "1 + 1.2e-09"),     # would print 1.000000 beside a stable 1.000000
    (1 - 1.2e-9, 6, "1 - 1.2e-09"),
    (1.1469, 4, "1.1469"),
    (0.99996, 4, "1 - 4e-05"),
])
def test_a_radius_never_prints_as_1_unless_it_is_1(rho, digits, words):
    assert radius(rho, digits) == words
    # Stable and unstable radii read apart.
    if rho != 1.0:
        below = words.startswith("1 - ") or (" " not in words and float(words) < 1)
        assert below == (rho < 1)
