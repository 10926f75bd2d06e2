"""hapticsim: a sampled-data virtual-wall simulator and haptic interface controller tuner.

The loop is the paper's 1-DOF haptic device pressing on a spring-damper virtual wall, with
sampling, hold, delay and parametric uncertainty (docs/loop.md). Typical use::

    from hapticsim import Params, simulate, compute_metrics, stability
    from hapticsim.loop.paper import paper_gains
    case2 = Params.case(2)                # the paper's case 2: td = 10 ms, Delta = 1
    traj = simulate(case2, paper_gains("zn"), engine="mujoco", duration=0.2)
    print(compute_metrics(traj).row(0), stability(case2, paper_gains("zn")).row(0))

``Params()`` is the Table 1 device as given (Delta = 0), and ``Params(mass=..., ...)`` a device
of your own as given, as the same flags mean on the command line.

The package is built in layers, each a folder that imports only those before it:
:mod:`hapticsim.loop` (parameters, the coupling law, trajectories), :mod:`hapticsim.plants`,
:mod:`hapticsim.engines`, :mod:`hapticsim.analysis`, :mod:`hapticsim.output`,
:mod:`hapticsim.tuning`, :mod:`hapticsim.studies`, :mod:`hapticsim.reports` and
:mod:`hapticsim.cli`. This module is the facade over the first four.

Importing the package, or any of its modules, sets no global state: no matplotlib backend, no
environment variable, no MuJoCo warning hook (the model loaders set it when they first build a
model, and the renderer chooses its OpenGL backend when it starts, docs/layout.md).
"""

import importlib

#: The facade's names and the module each comes from. They are imported on first use (PEP 562),
#: so that the command line can answer Ctrl-C pressed while NumPy, SciPy and the engines load
#: (hapticsim.cli.main) in one line instead of a traceback from the middle of an import.
_FACADE = {
    "Metrics": "hapticsim.analysis.metrics", "compute_metrics": "hapticsim.analysis.metrics",
    "Stability": "hapticsim.analysis.stability", "stability": "hapticsim.analysis.stability",
    "ENGINES": "hapticsim.engines", "simulate": "hapticsim.engines",
    "Gains": "hapticsim.loop.params", "ParameterError": "hapticsim.loop.params",
    "Params": "hapticsim.loop.params", "Trajectory": "hapticsim.loop.trajectory",
}

__all__ = [
    "ENGINES", "Gains", "Metrics", "ParameterError", "Params", "Stability", "Trajectory",
    "compute_metrics", "simulate", "stability",
]
__version__ = "0.1.0"


def __getattr__(name):
    module = _FACADE.get(name)
    if module is None:
        raise AttributeError(f"module 'hapticsim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value          # the next look-up finds it without this function
    return value


def __dir__():
    return sorted({*globals(), *_FACADE})
