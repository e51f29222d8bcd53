"""The page of several runs (``omms report A B ...``): the runs side by side (status,
claims) and the same figures overlaid, one panel per channel, one colour per run, with
the bounds and guides every run shares (omms.html.plots.overlay_figure)."""
from __future__ import annotations

import os

from .motion import top_view
from .page import COLOURS, Cell, Page, Section, fmt
from .plots import (FIGURES, MAX_POINTS, MIN_POINTS, count_signals, overlay_figure,
                    points_per_trace)
from .readers import RunData, relabel
from .run import context, experiment_section, plot_note

__all__ = ["runs_page"]


def _claims_rows(runs: list[RunData]) -> list:
    ids = []
    for r in runs:
        ids += [c.get("id") for c in r.summary.get("claims", []) if c.get("id") not in ids]
    rows = []
    for cid in ids:
        cells, text = [], ""
        for r in runs:
            c = next((c for c in r.summary.get("claims", []) if c.get("id") == cid), None)
            text = text or (c or {}).get("text", "")
            if c is None:
                cells.append(Cell("—", "na"))
            else:
                cls = {None: "na", True: "yes", False: "no"}[c.get("holds")]
                cells.append(Cell(f"{fmt(c.get('measured'))} {c.get('unit', '')}", cls))
        rows.append([Cell(cid, code=True), text] + cells)
    return rows


def runs_page(runs: list[RunData], extra: list | None = None) -> Page:
    """The page of several runs; ``extra`` sections first (a comparison's table)."""
    runs = relabel(runs)
    figures = [f for f in FIGURES
               if f.applies is None or all(f.applies(r.result) for r in runs)]
    points = points_per_trace(count_signals(figures, len(runs)))
    ctxs, labels = [context(r) for r in runs], [r.label for r in runs]
    figs = [f for f in (overlay_figure(fig, ctxs, labels, points) for fig in figures)
            if f is not None]
    figs.append(top_view(runs, max(MIN_POINTS, MAX_POINTS // len(runs))))
    rows = []
    for j, r in enumerate(runs):
        ass = [c for c in r.summary.get("claims", []) if c.get("holds") is not None]
        rows.append([Cell("", colour=COLOURS[j % len(COLOURS)]), r.label,
                     os.path.abspath(r.folder), str(r.result.scenario.seed),
                     str(r.summary.get("status")), fmt(r.summary.get("duration_s")),
                     f"{sum(1 for c in ass if c['holds'])}/{len(ass)}"])
    head = ["", "run", "folder", "seed", "status", "simulated [s]", "claims holding"]
    sections = list(extra or []) + [
        Section("runs", "Runs", "table", {"head": head, "rows": rows}),
        Section("claims", "Claims, measured (green: holds, red: not, grey: not assessed)",
                "table", {"head": ["id", "claim"] + [r.label for r in runs],
                          "rows": _claims_rows(runs)}),
        Section("plots", "Signals, overlaid", "plots",
                {"note": plot_note(runs[0].result, points), "figures": figs,
                 "overlay": True})]
    for k, r in enumerate(runs):
        exp = experiment_section(r)
        if exp is not None:
            sections.append(Section(f"s52-{k}", f"Section 5.2: {r.label}", "experiment", exp))
    return Page(f"omms: {len(runs)} runs: " + ", ".join(r.label for r in runs),
                ", ".join(os.path.abspath(r.folder) for r in runs), sections, figs)
