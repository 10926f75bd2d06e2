"""The tables' header (names over units in brackets) and the spectral radius as printed."""

from pathlib import Path

import pytest

from hapticsim.cli._table import WIDTH, header, radius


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


def _log(tmp_path):
    """A simulate CSV for identify to read."""
    from hapticsim.cli import simulate as command

    command.main(["--engine", "discrete", "--stiffness", "100", "--damping", "1",
                  "--csv", str(tmp_path / "log.csv")])
    return "log.csv"


_TUNE = ["--engine", "discrete", "--population", "6", "--iterations", "3", "--quiet"]
_DEVICE = ["--mass", "0.04", "--device-damping", "0.03", "--period", "0.0005", "--delay",
           "0.0015"]
_PHANTOM = str(Path(__file__).resolve().parents[1] / "models" / "phantom_premium.xml")

# The main commands on small budgets, with the options that lengthen their lines: a device
# effect, friction, an undecided run, a device model.
_COMMANDS = {
    "simulate": ["simulate", "--stiffness", "100", "--damping", "1", "--engine", "discrete",
                 "--engine", "mujoco", "--bode", "b.png"],
    "simulate-undecided": ["simulate", "--engine", "discrete", "--stiffness", "20",
                           "--damping", "0.4", "--coulomb", "0.05", "--velocity-filter",
                           "first-order", "--velocity-cutoff", "100"],
    "tune": ["tune", *_TUNE, "--out", "t"],
    "tune-stiffness": ["tune", *_TUNE, *_DEVICE, "--method", "ga", "--objective", "stiffness",
                       "--velocity-filter", "first-order", "--velocity-cutoff", "100",
                       "--amplifier-bandwidth", "500", "--out", "t"],
    "map": ["map", "--empirical", "0"],
    "sweep": ["sweep", "--delays", "0.001", "--velocity-filter", "first-order",
              "--velocity-cutoffs", "100", "200", "--population", "6", "--iterations", "2",
              "--quiet", "--out", "s"],
    "workspace": ["workspace", "--model", _PHANTOM, "--duration", "0.1", "--out", "w"],
    "identify": ["identify", "LOG", "--out", "i"],
}


# The stiffness objective on a filtered, lagged device (the longest rows) takes a while.
@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow)
                                  if n == "tune-stiffness" else n for n in _COMMANDS])
def test_every_line_a_command_prints_fits_100_columns(run_cli, tmp_path, name):
    args = list(_COMMANDS[name])
    if "LOG" in args:
        args[args.index("LOG")] = _log(tmp_path)
    rc, out, err = run_cli(*args)
    assert rc in (0, 3), err
    lines = out.splitlines()
    if args[0] == "tune":
        # The verdict is the last statement, wrapped like the rest.
        last = max(i for i, line in enumerate(lines) if not line.startswith(" "))
        assert lines[last].startswith(("recommended: ", "no "))
    long = [line for line in lines if len(line) > WIDTH]
    assert not long, "\n".join(long)
    assert len(lines) > 3
