"""Studies that run above the tuning layer.

- :mod:`~hapticsim.studies.friction`: the regime of a grid of walls under Coulomb friction;
- :mod:`~hapticsim.studies.workspace`: a device's wall across its workspace.
"""
