"""The paper's numbers, in one place (*Optimal interface controller design for haptic system*;
docs/loop.md cites it).

Table 5 reports gains as (K, B); docs/loop.md maps them onto this project's names: the paper's K is
the virtual damping c (N s/m) and its B the virtual stiffness k (N/m).
"""

from __future__ import annotations

from dataclasses import dataclass

from hapticsim.loop.params import Gains, ParameterError, Params

__all__ = [
    "TABLE1",
    "CASE1",
    "CASE2",
    "TABLE3_STIFFNESS_BOUNDS",
    "TABLE3_DAMPING_BOUNDS",
    "TABLE3_GENERATIONS",
    "TABLE4",
    "VELOCITY_FRACTION",
    "DEFAULT_ITERATIONS",
    "PaperRow",
    "TABLE5",
    "paper_gains",
]

#: Table 1 device as given (Delta = 0, td = 10 ms): ``Params()``.
TABLE1 = Params()
#: Section 3.1, case 1: the ideal system, no delay and no uncertainty (``Params.case(1)``).
CASE1 = Params.case(1)
#: Section 3.1, case 2: delay and uncertainty (td = 10 ms, Delta = 1), the paper's default from
#: then on (``Params.case(2)``).
CASE2 = Params.case(2)

#: Table 3's GA bounds, mapped: c = K in [3, 8] N s/m, k = B in [300, 2000] N/m.
TABLE3_STIFFNESS_BOUNDS = (300.0, 2000.0)
TABLE3_DAMPING_BOUNDS = (3.0, 8.0)
TABLE3_GENERATIONS = 150

#: Table 4: m-PSO settings (the GA uses the same population, so both spend 50 evaluations an
#: iteration).
TABLE4 = {"c1": 2.0, "c2": 2.0, "population": 50, "w_max": 0.9, "w_min": 0.4, "iterations": 50}
#: Eqs. (10)-(11): v_max = 0.1 (k_max - k_min) per dimension.
VELOCITY_FRACTION = 0.1
#: Iterations of each method by default: Table 4's for m-PSO, Table 3's generations for the GA.
DEFAULT_ITERATIONS = {"mpso": TABLE4["iterations"], "ga": TABLE3_GENERATIONS}


@dataclass(frozen=True)
class PaperRow:
    """One column of Table 5: the gains a method found and what the paper reports for them.

    Attributes
    ----------
    gains : Gains
        (k in N/m, c in N s/m), mapped from the paper's (B, K).
    settling_time : float
        t_s as printed, s.
    overshoot : float
        M_p as printed, percent.
    """

    method: str
    gains: Gains
    settling_time: float
    overshoot: float


TABLE5 = {
    "zn": PaperRow("zn", Gains.from_paper(K=12.0, B=1000.0), 0.060, 7.8),
    "ga": PaperRow("ga", Gains.from_paper(K=4.26, B=810.30), 0.037, 3.25),
    "mpso": PaperRow("mpso", Gains.from_paper(K=10.04, B=1245.7), 0.020, 0.9),
}


def paper_gains(name: str) -> Gains:
    """The Table 5 gains of ``name`` (``zn``, ``ga`` or ``mpso``), as (k, c).

    Raises
    ------
    ValueError
        If ``name`` is not a Table 5 method.
    """
    try:
        return TABLE5[name].gains
    except KeyError:
        raise ParameterError(f"paper gains must be one of {', '.join(TABLE5)}; "
                             f"got {name!r}") from None
