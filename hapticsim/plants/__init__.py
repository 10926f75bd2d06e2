"""The plants: what the coupling force acts on.

- :mod:`~hapticsim.plants.linear`: the rigid handle's state-space model and its exact ZOH
  discretisation;
- :mod:`~hapticsim.plants.mjcf`: the 1-DOF slider's MJCF model (``models/``), loaded with the
  scenario's mass, damping and friction, its state read by name;
- :mod:`~hapticsim.plants.closed_loop`: the whole loop as one discrete linear system, for any
  linear law and device (the general loop's matrices and characteristic polynomial);
- :mod:`~hapticsim.plants.device`: multi-DOF device models against a Cartesian wall, and their
  linearisation along the wall normal;
- :mod:`~hapticsim.plants.mujoco_warnings`: MuJoCo's warnings as Python warnings.
"""
