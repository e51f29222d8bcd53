"""The page of a comparison (``omms compare``: ``comparison.json``): the comparison table
and bar charts of its metrics (log scale, so that a small error shows beside a large
one), as inline SVG (omms.html.svg). ``omms compare`` keeps no time series: the page says
so, and overlays the runs' signals (omms.html.runs, with plotly) only if run folders sit
inside the folder or the runs are still in memory (``omms compare --html``)."""
from __future__ import annotations

import os

from markupsafe import Markup

from .page import COLOURS, DEG, MM, Page, Section, fmt
from .readers import in_memory, read_comparison, read_run
from .runs import runs_page
from .svg import Axes, Chart, Series, layout

__all__ = ["compare_page", "BARS"]

#: The errors of comparison.json (SI) as shown: name, display scale, unit.
_ERR = tuple((f"e{i}", DEG, "deg") if i in (3, 6) else (f"e{i}", MM, "mm")
             for i in range(1, 7))
#: Comparison metrics drawn as bars: (title, [(key, label)], display scale, unit).
BARS = (
    ("max |e| after the transient, positions", [(f"e{i}_max", f"e{i}") for i in (1, 2, 4, 5)],
     MM, "mm"),
    ("max |e| after the transient, angles", [(f"e{i}_max", f"e{i}") for i in (3, 6)], DEG, "deg"),
    ("RMS e after the transient, positions", [(f"e{i}_rms", f"e{i}") for i in (1, 2, 4, 5)],
     MM, "mm"),
    ("RMS e after the transient, angles", [(f"e{i}_rms", f"e{i}") for i in (3, 6)], DEG, "deg"),
    ("chattering: total variation per second", [("chattering_u", "u [V/s]"),
                                                 ("chattering_tau", "τ [N m/s]")], 1.0, ""),
    ("settling times", [("settling_eo_s", "e<sub>o</sub>"), ("settling_e_s", "e")], 1.0, "s"),
)


def _table(rows: list[dict]) -> dict:
    head = (["scenario"] + [f"max {n} [{u}]" for n, _, u in _ERR]
            + [f"RMS {n} [{u}]" for n, _, u in _ERR]
            + ["max |u| [V]", "max |τ| [N m]", "saturated [s]", "TV u [V/s]", "TV τ [N m/s]",
               Markup("settle e<sub>o</sub> [s]"), "settle e [s]", "min |det J| [m²]", "status"])
    body = []
    for r in rows:
        def sc(k, s=1.0, r=r):
            return fmt(None if r.get(k) is None else r[k] * s)
        body.append([str(r.get("scenario"))] + [sc(f"{n}_max", s) for n, s, _ in _ERR]
                    + [sc(f"{n}_rms", s) for n, s, _ in _ERR]
                    + [sc("u_max"), sc("tau_max"), sc("saturation_time_s"), sc("chattering_u"),
                       sc("chattering_tau"), sc("settling_eo_s"), sc("settling_e_s"),
                       sc("min_abs_detJ_m2"), str(r.get("status"))])
    return {"head": head, "rows": body}


def _bars(rows: list[dict]) -> tuple[list[dict], list[str]]:
    """The bar charts, and what a chart leaves out: a value of 0 or none has no bar on
    a log scale (a chart with no bar at all says so itself)."""
    charts, notes = [], []
    for k, (title, keys, scale, unit) in enumerate(BARS):
        series, missing = [], []
        for j, r in enumerate(rows):
            name = str(r.get("scenario"))
            ys = [None if r.get(key) is None else r[key] * scale for key, _ in keys]
            labels = [Markup(lab).striptags() for _, lab in keys]
            gone = [lab for lab, y in zip(labels, ys) if y is None or y <= 0]
            if gone:
                missing.append(f"{name} ({', '.join(gone)})")
            series.append(Series(name, [lab for _, lab in keys], ys, "bars",
                                 COLOURS[j % len(COLOURS)],
                                 tips=[f"{name}: {lab} = {fmt(y)} {unit}".rstrip()
                                       for lab, y in zip(labels, ys)]))
        if missing and any(y is not None and y > 0 for s in series for y in s.y):
            notes.append(f"{title}: no bar for {'; '.join(missing)}")
        charts.append(layout(Chart(f"bars-{k}", title, [Axes(series, ylabel=unit, ylog=True)],
                                   320)))
    return charts, notes


def compare_page(folder: str, results=None) -> Page:
    """The page of a comparison folder; ``results``: its runs, still in memory."""
    rows, md, inner_dirs = read_comparison(folder)
    first = md.splitlines()[0].lstrip("# ") if md else "Comparison"
    charts, notes = _bars(rows)
    after = ("A value of 0 or none has no bar on a log scale. " + ". ".join(notes) + "."
             if notes else "")
    sections = [Section("comparison", first, "table", _table(rows)),
                Section("bars", "Metrics, side by side (log scale)", "charts",
                        {"charts": charts, "after": after})]
    inner = [in_memory(folder, r) for r in results or ()] or [read_run(d) for d in inner_dirs]
    figs = []
    if inner:
        more = runs_page(inner)
        sections += more.sections
        figs = more.figures
    else:
        sections.append(Section("signals", "Signals", "note", {"text": Markup(
            "This comparison folder keeps no time series (omms compare writes only its table "
            "and PNG overlays), so there are no interactive signals here: <code>omms compare "
            "... --html</code> writes them while the runs are in memory, or <code>omms run A "
            "--out a; omms run B --out b; omms report a b</code>.")}))
    return Page(f"omms comparison: {', '.join(str(r.get('scenario')) for r in rows)}",
                os.path.abspath(folder), sections, figs, charts=len(charts))
