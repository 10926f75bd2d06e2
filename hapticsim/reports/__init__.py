"""The reports: the paper reproduction, friction and passivity-control reports.

- :mod:`~hapticsim.reports.paper`: the paper's tables and figures reproduced
  (:mod:`~hapticsim.reports.paper_markdown`: its Markdown);
- :mod:`~hapticsim.reports.friction`: the friction report;
- :mod:`~hapticsim.reports.passivity`: the passivity-control report.
"""
