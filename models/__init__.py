"""MJCF scenarios of hapticsim, installed as the package data ``hapticsim.models``."""
