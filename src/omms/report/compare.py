"""Compare several scenarios or controllers on the same loop: one table, overlaid figures.

``omms compare SCENARIO... [--set KEY=VALUE]... [--out DIR]`` runs each
scenario (a built-in name or a TOML file; the ``--set`` overrides apply to
all of them) and writes ``comparison.md``, ``comparison.json`` and
``figures/`` into DIR. Each scenario is labelled by its name; scenarios that
share a name but differ (``paper`` and ``runs/X/scenario.toml`` of another
paper run) become ``paper`` and ``paper#2`` (:func:`labels`); the same
scenario twice is refused. Per scenario, the table gives:

* max and RMS of e1..e6 after the transient (mm and deg in the table, SI in JSON);
* max |u| (V) and max |tau| (N m);
* the time spent in saturation (s): any actuator clipped;
* a chattering index: total variation of u (V/s) and tau (N m/s) per second,
  summed over the three channels;
* settling times of e_o and of e (s, :func:`omms.analysis.settling_time`);
* min |det J| along the run (m^2).
"""
from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from ..model.kinds import RunStatus
from ..io import outdir
from ..analysis import TRANSIENT, settling_time
from ..config import ConfigError
from ..scenario import Scenario
from ..sim.simulation import SimulationResult, simulate

__all__ = ["comparison_terminal", "comparison_row", "compare", "comparison_markdown", "labels"]

_ERR = (("e1", 1e3, "mm"), ("e2", 1e3, "mm"), ("e3", 180 / math.pi, "deg"),
        ("e4", 1e3, "mm"), ("e5", 1e3, "mm"), ("e6", 180 / math.pi, "deg"))


def comparison_row(result: SimulationResult) -> dict:
    """The comparison metrics of one run, SI units (angles in rad)."""
    t = result.t
    late = t >= TRANSIENT
    dur = max(float(t[-1] - t[0]), 1e-12)
    T = result.scenario.sim.dt_control
    row = {"scenario": result.scenario.name, "status": result.status}
    for name, _, _ in _ERR:
        x = result[name][late]
        row[f"{name}_max"] = float(np.abs(x).max()) if x.size else float("nan")
        row[f"{name}_rms"] = float(np.sqrt(np.mean(x * x))) if x.size else float("nan")
    u = np.stack([result[f"u{i}"] for i in (1, 2, 3)])
    tau = np.stack([result[f"tau{i}"] for i in (1, 2, 3)])
    row["u_max"] = float(np.abs(u).max())
    row["tau_max"] = float(np.abs(tau).max())
    row["saturation_time_s"] = float(np.count_nonzero(result["nsat"] > 0) * T)
    row["chattering_u"] = float(np.abs(np.diff(u, axis=1)).sum() / dur)
    row["chattering_tau"] = float(np.abs(np.diff(tau, axis=1)).sum() / dur)
    row["settling_eo_s"] = max(settling_time(t, result[n]) for n in ("e1", "e2", "e3"))
    row["settling_e_s"] = max(settling_time(t, result[n]) for n in ("e4", "e5", "e6"))
    row["min_abs_detJ_m2"] = float(np.abs(result["detJ"]).min())
    return row


def comparison_markdown(rows: list[dict]) -> str:
    """The comparison as a markdown table (errors in mm and deg)."""
    head = ["scenario"] + [f"max {n} ({u})" for n, _, u in _ERR] + \
        [f"rms {n} ({u})" for n, _, u in _ERR] + \
        ["max u (V)", "max tau (N m)", "saturated (s)", "TV u (V/s)", "TV tau (N m/s)",
         "settle e_o (s)", "settle e (s)", "min det J (m^2)", "status"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["scenario"]]
        cells += [f"{r[f'{n}_max'] * s:.3g}" for n, s, _ in _ERR]
        cells += [f"{r[f'{n}_rms'] * s:.3g}" for n, s, _ in _ERR]
        cells += [f"{r['u_max']:.3g}", f"{r['tau_max']:.3g}", f"{r['saturation_time_s']:.3g}",
                  f"{r['chattering_u']:.4g}", f"{r['chattering_tau']:.4g}",
                  f"{r['settling_eo_s']:.3g}", f"{r['settling_e_s']:.3g}",
                  f"{r['min_abs_detJ_m2']:.3g}", r["status"]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: Widest line of the terminal table (:func:`comparison_terminal`), characters.
TERMINAL_WIDTH = 100


def _fit(text: str, width: int) -> str:
    return text if len(text) <= width else text[:max(1, width - 3)] + "..."


def comparison_terminal(rows: list[dict], width: int = TERMINAL_WIDTH) -> str:
    """The comparison's headline numbers in a table no wider than ``width`` characters.

    Max e1..e6 after the transient (mm, deg; "-" for a run shorter than it), max |u| (V)
    and "completed" or "stopped", pipe-separated; a long name is shortened with "...",
    and each stopped run's status follows the table in full, wrapped to ``width``. The
    full table is comparison.md.
    """
    import textwrap
    head = ["scenario"] + [f"{n} {u}" for n, _, u in _ERR] + ["u V", "status"]
    body = []
    for r in rows:
        cells = [r["scenario"]] + [f"{r[f'{n}_max'] * s:.3g}" if math.isfinite(r[f"{n}_max"])
                                   else "-" for n, s, _ in _ERR]
        done = RunStatus.of(r["status"]) is RunStatus.COMPLETED
        body.append(cells + [f"{r['u_max']:.3g}",
                             str(RunStatus.COMPLETED if done else RunStatus.STOPPED)])
    nums = [max(len(head[j]), *(len(b[j]) for b in body)) for j in range(1, len(head))]
    fixed = 4 + sum(w + 3 for w in nums)       # "| ", " | " before each, " |"
    name_w = max(len(head[0]), min(width - fixed, max(len(b[0]) for b in body)))
    widths = [name_w] + nums

    def line(cells):
        out = [_fit(cells[0], name_w).ljust(name_w)]
        out += [c.rjust(w) for c, w in zip(cells[1:-1], nums)] + [cells[-1].ljust(nums[-1])]
        return "| " + " | ".join(out) + " |"

    rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    lines = [line(head), rule] + [line(b) for b in body]
    for r in rows:
        if RunStatus.of(r["status"]) is not RunStatus.COMPLETED:
            lines += textwrap.wrap(f"{r['scenario']}: {r['status']}", width,
                                   subsequent_indent="  ")
    return "\n".join(lines) + "\n"


def labels(scenarios: list[Scenario]) -> list[str]:
    """One label per scenario for the table and the figures: its name, and where several
    scenarios that differ share a name, ``NAME#2``, ``NAME#3``... for the second, third.

    Raises ConfigError for the same scenario given twice (identical resolved values):
    its rows would be copies.
    """
    from ..scenario import dumps
    texts = [dumps(s) for s in scenarios]
    for j, t in enumerate(texts):
        if t in texts[:j]:
            i = texts.index(t)
            raise ConfigError("compare", f"scenarios {i + 1} and {j + 1} ('{scenarios[j].name}')"
                              " are identical: nothing to compare (names must differ, or the "
                              "values)")
    taken = {s.name for s in scenarios}
    seen: dict[str, int] = {}
    out = []
    for s in scenarios:
        seen[s.name] = seen.get(s.name, 0) + 1
        label = s.name
        if seen[s.name] > 1:
            k = seen[s.name]
            while f"{s.name}#{k}" in taken:      # a scenario may itself be named 'paper#2'
                k += 1
            label = f"{s.name}#{k}"
            taken.add(label)
        out.append(label)
    return out


def compare(scenarios: list[Scenario], out: str, figures: bool = True,
            duration: float | None = None, *, progress=None,
            names: list[str] | None = None, results: list | None = None) -> list[dict]:
    """Run ``scenarios`` and write the comparison into folder ``out``; returns the rows.

    ``names``: the label of each scenario in the table and the figures (default
    :func:`labels`); a scenario runs under its label, which changes no number.
    ``results``: a list that receives the runs' SimulationResults (for a report of them).
    The folder gets omms.io.outdir's manifest, first and once complete.
    """
    names = labels(scenarios) if names is None else list(names)
    scenarios = [s if s.name == n else dataclasses.replace(s, name=n)
                 for s, n in zip(scenarios, names)]
    os.makedirs(out, exist_ok=True)
    outdir.mark(out, "compare", scenarios, complete=False)
    runs = []
    for i, s in enumerate(scenarios):
        runs.append(simulate(s, duration=duration))
        if progress is not None:
            progress(i + 1, len(scenarios))
    rows = [comparison_row(r) for r in runs]
    from . import json_text
    with open(os.path.join(out, "comparison.json"), "w") as fh:
        fh.write(json_text(rows))          # strict JSON: null for an undefined metric
    with open(os.path.join(out, "comparison.md"), "w") as fh:
        fh.write(f"# Comparison (metrics after the first {TRANSIENT:g} s)\n\n")
        fh.write(comparison_markdown(rows))
    if figures:
        from ..figures.plotting import overlay_figures
        overlay_figures(runs, os.path.join(out, "figures"))
    outdir.mark(out, "compare", scenarios, complete=True)
    if results is not None:
        results.extend(runs)
    return rows
