"""The files a tune run writes in --out: results.json
(:meth:`hapticsim.tuning.study.Study.results`), history.csv and the figures, and the Pareto
front's.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from hapticsim.cli._outputs import OutputFile
from hapticsim.cli._tune_tables import ADVICE_FLAGS
from hapticsim.output.io import json_text

__all__ = ["history_csv", "write_outputs", "write_pareto"]


#: The files a run writes in --out (and, while it runs, checkpoint.json and .npz).
_OUTPUTS = (OutputFile("results.json", "every method's row, the recommendation, the verdict"),
            OutputFile("history.csv", "each method's best per iteration"),
            OutputFile("responses.png", "the rows' step responses"),
            OutputFile("convergence.png", "best objective per iteration"),
            OutputFile("bars.png", "settling time and overshoot per row"),
            OutputFile("pareto.csv", "with --pareto, the front"),
            OutputFile("pareto.png", "with --pareto, the front drawn"))


def history_csv(study) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["method", "iteration", "nfev", "best", "mean", "stiffness", "damping"])
    for r in study.rows:
        if r.result is None:
            continue
        for h in r.result.history:
            w.writerow([r.method, h["nit"], h["nfev"], repr(h["best"]), repr(h["mean"]),
                        repr(h["x"][0]), repr(h["x"][1])])
    return buf.getvalue()


def write_outputs(out: Path, study) -> dict:
    """The rendered files of the run (path -> content), for one :class:`ReportFiles`."""
    from hapticsim.output.plotting import plot_bars, plot_convergence, plot_responses

    params = study.objective.params
    doc = study.results(advice=ADVICE_FLAGS)
    files = {out / "results.json": json_text(doc), out / "history.csv": history_csv(study)}
    if not study.rows:
        return files
    files[out / "responses.png"] = plot_responses(
        study.rollouts(), title=f"{study.objective.engine}: T = {params.period} s, td = "
                                f"{params.delay} s, Delta = {params.uncertainty}",
        legend={r.method: f"{r.method}: k = {r.stiffness:.4g} N/m, c = {r.damping:.4g} N s/m"
                for r in study.rows})
    files[out / "convergence.png"] = plot_convergence(
        {r.method: r.result.history for r in study.rows if r.result is not None},
        ylabel=f"best {study.objective.metric.upper()}")
    files[out / "bars.png"] = plot_bars(
        [r.method for r in study.rows], [r.metrics["settling_time"] for r in study.rows],
        [r.metrics["overshoot"] for r in study.rows], horizon=study.objective.duration)
    return files


def write_pareto(out: Path, front, study) -> dict:
    """pareto.csv and pareto.png (the Table 5 pairs, the objective's optimum and the stiffest
    wall marked), rendered (path -> content)."""
    from hapticsim.output.plotting import plot_pareto

    files = {out / "pareto.csv": front.csv()}
    marks = {}
    for r in study.rows:
        if r.method == "global" or r.method.startswith("paper-"):
            label = ("optimum of " + front.metric_name.upper() if r.method == "global"
                     else f"Table 5 {r.method[6:]}")
            marks[label] = (r.stiffness, r.objective, r.feasible)
    marks["stiffest stable wall"] = (float(front.stiffness[-1]), float(front.metric[-1]), True)
    o = study.objective
    files[out / "pareto.png"] = plot_pareto(
        front, marks=marks, title=f"{o.engine}, robust {o.robust}: T = {o.params.period} s, "
                                  f"td = {o.params.delay} s, Delta = {o.params.uncertainty}")
    return files
