"""Output: files, figures and videos.

- :mod:`~hapticsim.output.io`: the output folder, atomic writes, JSON and CSV;
- :mod:`~hapticsim.output.report`: a report's files, rendered first, then all written or none;
- :mod:`~hapticsim.output.plotting`: the figures (matplotlib, headless);
- :mod:`~hapticsim.output.render`: off-screen MuJoCo rendering (EGL, OSMesa fallback) and video.
"""
