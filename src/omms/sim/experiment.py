"""Section 5.2: the experiment's bounds, as the robot's own sensors report the errors and
as they truly are.

For a scenario with ``plant = "mujoco"``, :func:`experiment_table` runs the same
scenario on the analytic plant as well. It measures how far the twin's errors
e1..e6 and joint angles stray from the simulation's ("the experimental results are
bounded along the simulation results within +-X"), and compares that with the
paper's experimental bounds (Section 5.2).

The paper's experimental errors come from its instruments: odometry and the
potentiometers, and Eq. 47's touch sensor, which cannot see the error along the track.
So each table shows both readings side by side: the errors the controller measured
(``e1_meas..e6_meas``, what the paper could plot) and the true ones. For any run with
hardware sensors, :func:`bounds_table` does the same for the bounds read as
docs/realistic.md does (max |e_i| after the transient within X).
"""
from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from ..model.kinds import Plant
from .simulation import SimulationResult, simulate

__all__ = ["PAPER_BOUNDS", "experiment_table", "experiment_markdown", "experiment_figures",
           "bounds_table", "bounds_markdown", "has_sensors"]

#: Section 5.2: experiment within +-X of simulation (name, bound, display scale, unit).
PAPER_BOUNDS = (("e1", 0.7, 1e3, "mm"), ("e2", 0.8, 1e3, "mm"), ("e3", 2.3, 180 / math.pi, "deg"),
                ("e4", 1.3, 1e3, "mm"), ("e5", 0.6, 1e3, "mm"), ("e6", 1.4, 180 / math.pi, "deg"),
                ("theta1", 2.1, 180 / math.pi, "deg"), ("theta2", 1.7, 180 / math.pi, "deg"),
                ("theta3", 1.8, 180 / math.pi, "deg"))


def has_sensors(scenario) -> bool:
    """Whether the controller of ``scenario`` measures through hardware sensors (its
    ``e*_meas`` can differ from the true errors)."""
    return scenario.sensors.mode != "ideal"


def _maxabs(x) -> float:
    return float(np.nanmax(np.abs(x))) if x.size else float("nan")


def experiment_table(twin: SimulationResult, progress=None) -> tuple[list[dict], SimulationResult]:
    """Rows ``{signal, paper, measured, true, unit, holds, holds_true}`` and the analytic run
    they compare with.

    ``true`` is max |twin - simulation| of the true signals over the time both runs cover,
    ``measured`` the same with the twin's errors as its controller measured them
    (``e*_meas``, what the paper's instruments gave; the joint angles have no measured
    column, so for them ``measured`` is the true value), in display units. ``holds`` judges
    ``measured`` against the paper's bound, ``holds_true`` the true one.
    """
    sim = simulate(dataclasses.replace(twin.scenario, plant=Plant.ANALYTIC.value), progress=progress,
                   duration=float(twin.t[-1]))
    n = min(twin.t.size, sim.t.size)
    rows = []
    for name, bound, scale, unit in PAPER_BOUNDS:
        true = _maxabs(twin[name][:n] - sim[name][:n]) * scale
        seen = name + "_meas" if name.startswith("e") else name
        meas = _maxabs(twin[seen][:n] - sim[name][:n]) * scale
        rows.append({"signal": name, "paper": bound, "measured": round(meas, 4),
                     "true": round(true, 4), "unit": unit, "holds": bool(meas <= bound),
                     "holds_true": bool(true <= bound)})
    return rows, sim


def experiment_markdown(rows: list[dict], status: str) -> str:
    """``experiment.md``: the twin within +-X of the simulation, measured and true."""
    lines = ["| signal | paper: experiment within +- of simulation | twin as its sensors "
             "measured it | twin truly | unit | holds (measured) | holds (true) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['signal']} | {r['paper']} | {r['measured']:.4g} | "
                     f"{r['true']:.4g} | {r['unit']} | {'yes' if r['holds'] else 'no'} | "
                     f"{'yes' if r['holds_true'] else 'no'} |")
    return ("\n".join(lines) + "\n\nThe paper's experimental errors are what its instruments "
            "reported: 'measured' uses the errors the controller measured (e*_meas; the joint "
            "angles are logged only as they truly are), 'truly' the twin's true ones.\n"
            f"\nTwin run: {status}\n")


def bounds_table(result: SimulationResult, after: float = 10.0) -> list[dict] | None:
    """Section 5.2's bounds on one run: max |e_i| after ``after`` s, as measured and true.

    Returns rows ``{signal, paper, measured, true, unit, holds, holds_true}`` for e1..e6
    (display units: mm, deg; ``measured`` from ``e*_meas``), or None for a run without
    hardware sensors (the two are the same) or shorter than ``after``.
    """
    if not has_sensors(result.scenario):
        return None
    late = result.t >= after
    if not late.any():
        return None
    rows = []
    for name, bound, scale, unit in PAPER_BOUNDS[:6]:
        meas = _maxabs(result[name + "_meas"][late]) * scale
        true = _maxabs(result[name][late]) * scale
        rows.append({"signal": name, "paper": bound, "measured": round(meas, 4),
                     "true": round(true, 4), "unit": unit, "holds": bool(meas <= bound),
                     "holds_true": bool(true <= bound)})
    return rows


def bounds_markdown(rows: list[dict], after: float = 10.0) -> str:
    """The :func:`bounds_table` as a markdown section (for claims.md)."""
    lines = [f"## Section 5.2's bounds: max |e| after {after:g} s, as the sensors measured it "
             "and as it truly is", "",
             "| signal | paper: X | measured (e*_meas) | true | unit | holds (measured) | "
             "holds (true) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['signal']} | {r['paper']} | {r['measured']:.4g} | {r['true']:.4g} "
                     f"| {r['unit']} | {'yes' if r['holds'] else 'no'} | "
                     f"{'yes' if r['holds_true'] else 'no'} |")
    return "\n".join(lines) + "\n"


def experiment_figures(twin: SimulationResult, sim: SimulationResult, folder: str) -> list[str]:
    """Figs. 30-38: e1..e6 and theta1..3, simulation against twin (PNG files written)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    os.makedirs(folder, exist_ok=True)
    names = []
    for fig_no, (name, _, scale, unit) in zip(range(30, 39), PAPER_BOUNDS):
        fig = Figure(figsize=(8, 3.2), dpi=90)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
        ax.plot(sim.t, sim[name] * scale, lw=0.9, label="simulation (analytic model)")
        ax.plot(twin.t, twin[name] * scale, lw=0.9, label="twin (MuJoCo)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(True, alpha=0.4)
        ax.legend(loc="best", fontsize="small")
        ax.set_title(f"Fig. {fig_no}: {name}, simulation and twin  [{twin.scenario.name}]")
        fig.subplots_adjust(bottom=0.17, top=0.88, left=0.1, right=0.97)
        fname = f"fig{fig_no}_{name}_twin.png"
        fig.savefig(os.path.join(folder, fname))
        names.append(fname)
    return names
