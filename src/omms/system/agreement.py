"""How a real-time run agrees with the offline simulation of the same scenario and seed.

Two measures, both over the times the two runs cover:

* **Section 5.2's bounds** (omms.sim.experiment.PAPER_BOUNDS): the paper's experiment stayed
  within +-X of its simulation (e1 0.7 mm, ..., theta3 1.8 deg); here max |real-time -
  offline| of each signal against the same X;
* **the margin of issue 10**: max |e_i| after ``after`` s (10 s) of each run, which should
  agree within 20 % or an absolute floor (0.1 mm for e1, e2, e4, e5; 0.05 deg for e3,
  e6), whichever is larger.

And one about the real-time run alone, **the bounds as docs/realistic.md holds them**:
max |e_i| after 10 s within Section 5.2's X (e1 0.7 mm, e2 0.8 mm, e3 2.3 deg, e4 1.3 mm,
e5 0.6 mm, e6 1.4 deg), the measure by which the ``realistic`` scenario "holds the
experiment's bounds" (studies/realistic_seeds.py).

With a clean link the runs differ only through timing (the master measures 1 ms before
its tick and its set-points reach the slaves 1-3 ms after it; docs/control-system.md).
"""
from __future__ import annotations

import math

import numpy as np

from ..sim.experiment import PAPER_BOUNDS
from ..sim.simulation import SimulationResult, simulate

__all__ = ["MARGIN", "FLOORS", "offline", "equality", "agreement", "agreement_markdown"]

#: The relative margin on max |e_i| after 10 s, and its absolute floors (SI: m, rad).
MARGIN = 0.20
FLOORS = {"e1": 1e-4, "e2": 1e-4, "e3": math.radians(0.05), "e4": 1e-4, "e5": 1e-4,
          "e6": math.radians(0.05)}
_SCALE = {n: (1e3, "mm") if n in ("e1", "e2", "e4", "e5") else (180 / math.pi, "deg")
          for n in FLOORS}


def offline(realtime: SimulationResult) -> SimulationResult:
    """``omms run`` of the real-time run's scenario, seed and duration (the same plant)."""
    return simulate(realtime.scenario, duration=float(realtime.t[-1]))


def equality(rt: SimulationResult, off: SimulationResult) -> dict:
    """How far the two time series are from equal, column by column: max |rt - off| over
    the rows both cover, relative to the column's scale in the offline run (its largest
    magnitude; absolute where that is 0), NaN where both are NaN. ``{"worst": x,
    "column": name, "rows": n, "identical_columns": m}``: a lockstep run on an ideal wire
    should give the offline run's numbers, to the float rounding of the slaves' arithmetic
    (docs/control-system.md)."""
    n = min(rt.data.shape[0], off.data.shape[0])
    a, b = rt.data[:n], off.data[:n]
    worst, where, same = 0.0, "", 0
    for j, name in enumerate(rt.columns):
        x, y = a[:, j], b[:, j]
        both = np.isnan(x) & np.isnan(y)
        if np.all(both | (x == y)):
            same += 1
            continue
        finite = y[np.isfinite(y)]
        scale = float(np.max(np.abs(finite))) if finite.size else 0.0
        d = np.where(both, 0.0, np.abs(x - y))
        d = np.where(np.isnan(d), np.inf, d)
        r = float(np.max(d)) / (scale if scale > 0 else 1.0)
        if r > worst:
            worst, where = r, name
    return {"worst": worst, "column": where, "rows": int(n), "identical_columns": same,
            "columns": len(rt.columns)}


def agreement(rt: SimulationResult, off: SimulationResult, after: float = 10.0) -> dict:
    """``{"section_5_2": rows, "margin": rows, "holds_5_2", "holds_margin"}``.

    Rows of ``section_5_2``: ``{signal, paper, measured, unit, holds}`` with ``measured``
    max |rt - off| in display units. Rows of ``margin``: ``{signal, realtime, offline,
    allowed, unit, holds}``, max |e| after ``after`` s in display units (None if the run
    is shorter).
    """
    n = min(rt.t.size, off.t.size)
    rows = []
    for name, bound, scale, unit in PAPER_BOUNDS:
        d = np.abs(rt[name][:n] - off[name][:n]) * scale
        m = float(np.nanmax(d)) if n else math.nan
        rows.append({"signal": name, "paper": bound, "measured": round(m, 4), "unit": unit,
                     "holds": bool(m <= bound)})
    margin = []
    late = rt.t[:n] >= after
    for name, floor in FLOORS.items():
        scale, unit = _SCALE[name]
        if not late.any():
            margin.append({"signal": name, "realtime": None, "offline": None, "allowed": None,
                           "unit": unit, "holds": None})
            continue
        a = float(np.nanmax(np.abs(rt[name][:n][late])))
        b = float(np.nanmax(np.abs(off[name][:n][late])))
        allowed = max(MARGIN * b, floor)
        margin.append({"signal": name, "realtime": round(a * scale, 4),
                       "offline": round(b * scale, 4), "allowed": round(allowed * scale, 4),
                       "unit": unit, "holds": bool(abs(a - b) <= allowed)})
    assessed = [r["holds"] for r in margin if r["holds"] is not None]
    bounds = []
    for name, bound, scale, unit in PAPER_BOUNDS[:6]:
        a = float(np.nanmax(np.abs(rt[name][:n][late]))) * scale if late.any() else None
        bounds.append({"signal": name, "bound": bound, "realtime": None if a is None
                       else round(a, 4), "unit": unit, "holds": None if a is None
                       else bool(a <= bound)})
    return {"after_s": after, "equal": equality(rt, off), "section_5_2": rows,
            "margin": margin, "bounds": bounds,
            "holds_5_2": all(r["holds"] for r in rows),
            "holds_margin": all(assessed) if assessed else None,
            "holds_bounds": all(r["holds"] for r in bounds) if late.any() else None}


def agreement_markdown(ag: dict, name: str) -> str:
    """``agreement.md``: the two tables of :func:`agreement`."""
    eq = ag["equal"]
    lines = [f"# Real-time run of '{name}' against the offline run (same scenario and seed)", "",
             f"Every column of the {eq['rows']} rows within {eq['worst']:.3g} of its scale "
             f"(worst: {eq['column'] or '-'}; {eq['identical_columns']} of {eq['columns']} "
             "columns identical).", "",
             "## Section 5.2: the paper's experiment within +-X of its simulation; here "
             "real time within +-X of offline", "",
             "| signal | paper: X | max \\|real time - offline\\| | unit | holds |",
             "|---|---|---|---|---|"]
    for r in ag["section_5_2"]:
        lines.append(f"| {r['signal']} | {r['paper']} | {r['measured']:.4g} | {r['unit']} | "
                     f"{'yes' if r['holds'] else 'no'} |")
    lines += ["", f"## max \\|e\\| after {ag['after_s']:g} s: within {MARGIN:.0%} of offline "
              "(or 0.1 mm / 0.05 deg)", "",
              "| signal | real time | offline | allowed difference | unit | holds |",
              "|---|---|---|---|---|---|"]
    for r in ag["margin"]:
        if r["holds"] is None:
            lines.append(f"| {r['signal']} | - | - | - | {r['unit']} | not assessed (run "
                         f"shorter than {ag['after_s']:g} s) |")
        else:
            lines.append(f"| {r['signal']} | {r['realtime']:.4g} | {r['offline']:.4g} | "
                         f"{r['allowed']:.4g} | {r['unit']} | {'yes' if r['holds'] else 'no'} |")
    lines += ["", f"## The real-time run alone: max \\|e\\| after {ag['after_s']:g} s within "
              "Section 5.2's X (as docs/realistic.md)", "",
              "| signal | bound | real time | unit | holds |", "|---|---|---|---|---|"]
    for r in ag["bounds"]:
        if r["holds"] is None:
            lines.append(f"| {r['signal']} | {r['bound']} | - | {r['unit']} | not assessed |")
        else:
            lines.append(f"| {r['signal']} | {r['bound']} | {r['realtime']:.4g} | {r['unit']} | "
                         f"{'yes' if r['holds'] else 'no'} |")
    return "\n".join(lines) + "\n"

