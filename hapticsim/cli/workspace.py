"""What a device's Cartesian wall can be across its workspace: per contact point and wall normal.

For each point (a contact configuration and a wall normal, the wall through the end effector
there): the effective mass and damping along the normal, the largest stable stiffness of that
linearisation, the ITAE-optimal gains among walls that hold F_h within --max-penetration, and
those gains simulated on MuJoCo with the device; then the robust gains for every point (worst ITAE
over them), checked on MuJoCo at each. Prints a table and writes JSON, CSV and a plot into --out
DIR.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from hapticsim.cli import _common as _cli
from hapticsim.cli import _table
from hapticsim.cli._outputs import OutputFile, add_output_args, output_paths
from hapticsim.loop.params import ParameterError
from hapticsim.output.io import json_ready, json_text
from hapticsim.output.scenario import Scenario
from hapticsim.output.report import ReportFiles
from hapticsim.tuning.objective import DEFAULT_GAIN_MARGIN

#: The files of --out DIR (and the flag that puts each elsewhere).
FILES = (OutputFile("workspace.json", "the study: every point, the robust gains", "--json"),
         OutputFile("workspace.csv", "a row per point", "--csv"),
         OutputFile("workspace.png", "per point the largest stable and the tuned "
                    "stiffness and the effective mass", "--png"))


def add_arguments(p):
    """The subcommand's flags."""
    p.add_argument("--model", metavar="PATH", required=True,
                   help="the device MJCF (the device convention of docs/loop.md)")
    p.add_argument("--point", action="append", metavar="Q1,..:NX,NY,NZ",
                   help="a contact configuration (joint positions) and a wall normal, "
                        "repeatable (default: the model's contact configuration with its wall "
                        "normal and with the two other world axes)")
    p.add_argument("--max-penetration", type=float, default=0.005,
                   help="the tuned walls hold F_h within this, m (%(default)s)")
    p.add_argument("--gain-margin", type=float, default=DEFAULT_GAIN_MARGIN, metavar="G",
                   help="stiffness gain margin G >= 1 of every tuned wall: stable while k grows "
                        "by G (%(default)s, 6 dB; 1: up to the boundary; docs/walls.md)")
    p.add_argument("--duration", type=float, default=0.3, help="horizon, s (%(default)s)")
    add_output_args(p, FILES, default="out/workspace")
    _cli.add_scenario_args(p, defaults={"uncertainty": 0.0, "delay": 0.001, "force": 1.0})


def _parse_point(text: str, nq: int):
    try:
        q, n = text.split(":")
        q = [float(v) for v in q.split(",")]
        n = [float(v) for v in n.split(",")]
    except ValueError:
        raise ParameterError(f"--point must be Q1,..,Q{nq}:NX,NY,NZ; got {text!r}") from None
    if len(q) != nq or len(n) != 3:
        raise ParameterError(f"--point must give {nq} joint positions and 3 normal components; "
                             f"got {text!r}")
    return q, n


def _device_words(model, device, points) -> str:
    """The device the study simulates, for the scenario line: the range of its effective mass
    and damping along the points' normals (the 1-DOF loop of each point below)."""
    from hapticsim.plants.device import at_contact, effective_dynamics

    eff = [effective_dynamics(at_contact(device, q, n))[:2] for q, n in points]
    masses = sorted(m * 1e3 for m, _ in eff)
    dampings = sorted(b for _, b in eff)

    def span(lo, hi, digits, unit):
        same = f"{lo:.{digits}g}" == f"{hi:.{digits}g}"
        return f"{lo:.{digits}g} {unit}" if same else f"{lo:.{digits}g} to {hi:.{digits}g} {unit}"

    return (f"--model {model}, along each point's wall normal m_eff = "
            f"{span(masses[0], masses[-1], 4, 'g')} and b_eff = "
            f"{span(dampings[0], dampings[-1], 3, 'N s/m')} (the loop linearised at each point "
            "below)")


def run(args) -> int:
    """Run the subcommand on parsed flags; returns the exit status."""
    from hapticsim.plants.device import load_device
    from hapticsim.studies.workspace import study_workspace

    if not (args.gain_margin >= 1 and args.gain_margin < float("inf")):
        raise ParameterError(f"--gain-margin must be a finite number >= 1 (1: up to the "
                             f"boundary), got {args.gain_margin!r}")
    params = _cli.params_from_args(args)
    dev = load_device(args.model, params)
    if args.point:
        points = [_parse_point(t, dev.model.nq) for t in args.point]
    else:
        n0 = dev.wall_normal
        axes = [np.eye(3)[i] for i in range(3) if abs(abs(n0[i]) - 1.0) > 1e-12]
        points = [(dev.q0, n0)] + [(dev.q0, 0.0 - a) for a in axes[:2]]
    paths = output_paths(args, FILES)
    outputs = {f.flag[2:]: paths[f.name] for f in FILES}
    print(_cli.scenario_words(args, params, device=_device_words(args.model, dev, points)))
    study = study_workspace(args.model, params, points, duration=args.duration,
                            max_penetration=args.max_penetration,
                            gain_margin=args.gain_margin)
    configs = [",".join(f"{v:.3g}" for v in pt.qpos) for pt in study.points]
    normals = [",".join(f"{v:.3g}" for v in pt.normal) for pt in study.points]
    wq = max(map(len, configs + ["configuration"])) + 1
    wn = max(map(len, normals + ["normal"])) + 1
    head, units = _table.header(
        [("point", "", 6), ("configuration", "", wq), ("normal", "", wn), ("m_eff", "g", 8),
         ("b_eff", "N s/m", 8), ("k_max", "N/m", 9), ("k ITAE", "N/m", 9), ("c ITAE", "N s/m", 8),
         ("ITAE lin", "N s^2", 10), ("ITAE mujoco", "N s^2", 12)])
    print(f"{head}  regime")
    print(units)
    rows = []
    for i, pt in enumerate(study.points):
        q, n = configs[i], normals[i]
        print(f"{i + 1:>6}{q:>{wq}}{n:>{wn}}{pt.effective_mass * 1e3:>8.4g}"
              f"{pt.effective_damping:>8.3g}{pt.max_stable_stiffness:>9.5g}"
              f"{pt.itae_gains[0]:>9.5g}{pt.itae_gains[1]:>8.4g}{pt.itae:>10.4g}"
              f"{pt.mujoco_itae:>12.4g}  {pt.mujoco_regime}")
        rows.append([i + 1, q, n, pt.effective_mass, pt.effective_damping,
                     pt.max_stable_stiffness, pt.damping_at_max, *pt.itae_gains, pt.itae,
                     pt.mujoco_itae, pt.mujoco_regime])
    k, c = study.robust_gains
    print(_table.wrapped(
        f"robust gains for every point: k = {k:.5g} N/m, c = {c:.4g} N s/m, worst linearised "
        f"ITAE {study.robust_itae:.4g}; on MuJoCo: " + ", ".join(
            f"point {i + 1} {itae:.4g} {reg}" for i, (itae, reg) in
            enumerate(study.robust_mujoco))))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["point", "configuration", "normal", "effective_mass", "effective_damping",
                "max_stable_stiffness", "damping_at_max", "itae_stiffness", "itae_damping",
                "itae_linearised", "itae_mujoco", "regime_mujoco"])
    w.writerows(rows)
    doc = json_ready({**study.to_dict(), "params": params.to_dict(),
                      "scenario": Scenario.of(params, engine="mujoco", duration=args.duration,
                                              model=args.model).to_dict(),
                      "max_penetration": args.max_penetration})
    from hapticsim.output.plotting import plot_workspace

    png = plot_workspace(
        [f"{i + 1}" for i in range(len(study.points))],
        [p.max_stable_stiffness for p in study.points], [p.itae_gains[0] for p in study.points],
        [p.effective_mass for p in study.points], robust=k,
        title=f"{Path(args.model).name}: T = {params.period} s, td = {params.delay} s")
    ReportFiles({outputs["csv"]: buf.getvalue(), outputs["json"]: json_text(doc),
                 outputs["png"]: png}).write()
    print(_table.wrapped(f"wrote {outputs['json']}, {outputs['csv']} and {outputs['png']}"))
    return 0


main = _cli.standalone(__name__, prog="workspace.py")
