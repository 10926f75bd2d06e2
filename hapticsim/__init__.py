"""hapticsim: a sampled-data virtual-wall simulator and haptic interface controller tuner.

The loop is the paper's 1-DOF haptic device pressing on a spring-damper virtual wall, with
sampling, hold, delay and parametric uncertainty (see SPEC.md). Typical use::

    from hapticsim import Params, simulate, compute_metrics, stability
    from hapticsim.paper import paper_gains
    traj = simulate(Params(), paper_gains("zn"), engine="mujoco", duration=0.2)
    print(compute_metrics(traj).row(0), stability(Params(), paper_gains("zn")).row(0))

The names below are imported on first use, so that ``hapticsim.render`` can choose MuJoCo's
OpenGL backend before anything imports ``mujoco`` (which fixes the backend at import).
"""

from importlib import import_module

_EXPORTS = {
    "ENGINES": "engines", "simulate": "engines",
    "Metrics": "metrics", "compute_metrics": "metrics",
    "Gains": "params", "ParameterError": "params", "Params": "params",
    "Stability": "stability", "stability": "stability",
    "Trajectory": "trajectory",
}
__all__ = sorted(_EXPORTS)
__version__ = "0.1.0"


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hapticsim' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
