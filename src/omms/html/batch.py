"""The page of a batch (``omms batch``: ``runs.csv``): the counts per status, the
distribution of each metric over the completed runs (median, p10, p90, worst, and a
histogram per metric as inline SVG, omms.html.svg) and the runs worst first, with their
drawn parameters; each metric's worst run links to its row. No plotly: a table and a
few small charts."""
from __future__ import annotations

import math
import os

import numpy as np

from ..kernels.records import COLUMN_UNITS
from ..model.kinds import RunStatus
from .page import COLOURS, Cell, Page, Section, fmt
from .readers import Batch, read_batch
from .run import metric_unit
from .svg import Axes, Chart, Ref, Series, layout

__all__ = ["batch_page", "metric_signal", "slug"]


def slug(s: str) -> str:
    """``s`` as an element id: every character but letters and digits a dash."""
    return "".join(c if c.isalnum() else "-" for c in s)


def metric_signal(col: str) -> tuple[str, str]:
    """``e1_max_after_transient`` -> ("e1", "max_after_transient"); ``e1_meas_max`` ->
    ("e1_meas", "max"): the longest column name the metric starts with."""
    for name in sorted(COLUMN_UNITS, key=len, reverse=True):
        if col.startswith(name + "_"):
            return name, col[len(name) + 1:]
    return col, ""


def _metric_scale(col: str) -> tuple[float, str]:
    sig, stat = metric_signal(col)
    if stat == "settling_time_s":
        return 1.0, "s"
    if col == "min_abs_detJ_m2":
        return 1.0, "m²"
    return metric_unit(sig) if stat else (1.0, "")


def _bins(vals: list[float]) -> np.ndarray:
    """Histogram bin edges: about sqrt(n) + 1 bins, 5 to 30; one bin around a value
    that every run shares."""
    lo, hi = min(vals), max(vals)
    if hi - lo <= 1e-12 * max(abs(lo), abs(hi), 1e-300):
        d = abs(lo) * 0.01 or 0.5
        return np.array([lo - d, hi + d])
    return np.linspace(lo, hi, int(np.clip(math.ceil(math.sqrt(len(vals))) + 1, 5, 30)) + 1)


def _histograms(summary: dict, rows: list[dict]) -> list[dict]:
    """One chart per signal: a histogram of each of its metrics over the completed runs,
    with the median (dashed) and the worst (red) marked."""
    done = [r for r in rows if r.get("status") == RunStatus.COMPLETED]
    groups: dict[str, list[str]] = {}
    for col in summary.get("metrics", {}):
        groups.setdefault(metric_signal(col)[0], []).append(col)
    charts = []
    for sig, cols in groups.items():
        axes = []
        for k, col in enumerate(cols):
            scale, unit = _metric_scale(col)
            vals = [float(r[col]) * scale for r in done
                    if isinstance(r.get(col), (int, float)) and math.isfinite(r[col])]
            stat = metric_signal(col)[1] or col
            series = []
            if vals:
                edges = _bins(vals)
                counts, _ = np.histogram(vals, edges)
                width = float(edges[1] - edges[0])
                digits = max(4, int(math.floor(math.log10(max(abs(edges[0]), abs(edges[-1]))))
                                    - math.floor(math.log10(width))) + 2)
                tips = [f"{a:.{digits}g} to {b:.{digits}g} {unit}: {n} run{'' if n == 1 else 's'}"
                        for a, b, n in zip(edges, edges[1:], counts.tolist())]
                series.append(Series(stat, edges.tolist(), counts.tolist(), "hist", COLOURS[0],
                                     legend=False, tips=tips))
            st = summary["metrics"][col]
            refs = [Ref(st[key] * scale, "x", colour, dash, 1.5)
                    for key, colour, dash in (("median", "#000", "dash"),
                                              ("worst", "#d62728", "solid"))
                    if st.get(key) is not None]
            axes.append(Axes(series, refs, f"{stat} [{unit}]" if unit else stat,
                             "runs" if k == 0 else ""))
        charts.append(layout(Chart(f"hist-{slug(sig)}", f"{sig}: over {len(done)} completed "
                                   "runs (dashed: median, red: worst)", axes, 250)))
    return charts


def _info(b: Batch) -> dict:
    summary, rows = b.summary, b.rows
    c = summary.get("counts", {})
    dist = summary.get("claims_holding", {}).get("distribution", {})
    items = [("scenario", summary.get("scenario")),
             ("runs", f"{c.get('completed', 0)} completed, {c.get('stopped_early', 0)} stopped "
                      f"early, {c.get('failed', 0)} failed, {c.get('missing', 0)} without a row "
                      f"(of {c.get('runs', len(rows))})"),
             ("drawn values", ", ".join(b.vary) or "the seed only"),
             ("claims holding", ", ".join(f"{k} in {n} run{'s' if n != 1 else ''}"
                                          for k, n in dist.items()) or None),
             ("total wall time", f"{fmt((summary.get('wall_time_s') or {}).get('total'))} s"),
             ("folder", os.path.abspath(b.folder))]
    return {"items": items, "note": summary.get("note"), "toml": b.toml,
            "statuses": [[str(s), str(n)] for s, n in summary.get("statuses", {}).items()]}


def _metrics(summary: dict) -> dict:
    rows = []
    for col, st in summary.get("metrics", {}).items():
        scale, unit = _metric_scale(col)
        wr = st.get("worst_run")
        rows.append([Cell(col, code=True), unit, str(st.get("n"))]
                    + [fmt(None if st.get(k) is None else st[k] * scale)
                       for k in ("median", "p10", "p90", "worst")]
                    + [Cell("—") if wr is None else Cell(f"run {wr}", href=f"#run-{wr}")])
    return {"rule": summary.get("worst_rule", ""), "rows": rows,
            "head": ["metric", "unit", "n", "median", "p10", "p90", "worst", "worst run"]}


def _runs(b: Batch) -> dict:
    """The runs, worst first: stopped or failed, then fewest claims holding, then the runs
    that are the worst in the most metrics."""
    worst_of: dict = {}
    for col, st in b.summary.get("metrics", {}).items():
        if st.get("worst_run") is not None:
            worst_of.setdefault(int(st["worst_run"]), []).append(col)

    def rank(r):
        ch = r.get("claims_holding")
        return (r.get("status") == RunStatus.COMPLETED, ch if isinstance(ch, (int, float)) else -1,
                -len(worst_of.get(r.get("run"), [])), r.get("run"))
    rows = []
    for r in sorted(b.rows, key=rank):
        w = worst_of.get(r.get("run"), [])
        rows.append([Cell(r.get("run"), anchor=f"run-{r.get('run')}"), str(r.get("seed"))]
                    + [fmt(r.get(v), 6) for v in b.vary]
                    + [str(r.get("status")), str(r.get("reason") or ""),
                       fmt(r.get("claims_holding")),
                       f"{len(w)}: " + ", ".join(w[:6]) + (" ..." if len(w) > 6 else "")
                       if w else ""])
    return {"head": ["run", "seed"] + list(b.vary)
            + ["status", "reason", "claims holding", "worst in"], "rows": rows, "cls": "runs"}


def batch_page(folder: str) -> Page:
    """The page of a batch folder."""
    b = read_batch(folder)
    charts = _histograms(b.summary, b.rows)
    sections = [Section("batch", "Batch", "batch", _info(b)),
                Section("metrics", "Metrics over the runs", "batch_metrics", _metrics(b.summary)),
                Section("histograms", "Distributions", "charts", {"charts": charts}),
                Section("runs", "Runs, worst first (with the values drawn for them)", "table",
                        _runs(b))]
    return Page(f"omms batch of '{b.summary.get('scenario')}'", os.path.abspath(folder),
                sections, charts=len(charts))
