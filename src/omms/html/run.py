"""The page of one run (``omms run``): the scenario (name, seed, status, the resolved
TOML), the claims table, the Section 5.2 tables of a twin run or a run with sensors, the
interactive figures of the spec (omms.html.plots: Figs. 10-27 with every bound, average
and guide the PNGs draw, measured against true where the sensors or the observer make
them differ) and the top view (Figs. 28-29), and the metrics."""
from __future__ import annotations

import os

from ..analysis import count_claims
from ..figures.spec import Context
from ..kernels.records import COLUMN_UNITS
from .motion import top_view
from .page import DEG, MM, Cell, Page, Section, fmt, holds_cell
from .plots import MAX_POINTS, count_signals, figures_of, points_per_trace, run_figure
from .readers import RunData

__all__ = ["run_page", "context", "metric_unit", "plot_note", "experiment_section",
           "claims_data"]


def context(run: RunData) -> Context:
    """The figure spec's context of a run: its claims as summary.json records them (the
    bounds and expected values its figures draw), computed only for a summary without
    them."""
    claims = run.summary.get("claims") if isinstance(run.summary, dict) else None
    return Context.of(run.result, claims if isinstance(claims, list) else None)


def metric_unit(signal: str) -> tuple[float, str]:
    """Display scale and unit of a signal's metrics: mm for positions, deg for angles,
    else the column's SI unit."""
    if signal in ("e1", "e2", "e4", "e5"):
        return MM, "mm"
    if signal in ("e3", "e6"):
        return DEG, "deg"
    return 1.0, COLUMN_UNITS.get(signal, "")


def claims_data(claims: list[dict]) -> dict:
    """The claims table's data (``sections/claims.html.j2``)."""
    n = count_claims(claims)
    return {"claims": claims, "expected": any("expected" in c for c in claims),
            "held": n.held, "assessed": n.assessed, "skipped": n.not_assessed}


def _metrics_data(metrics: dict) -> dict:
    head = ["signal", "unit", "max after the transient", "RMS after the transient", "max",
            "settling time [s]"]
    rows, other = [], []
    for name, m in metrics.items():
        if not isinstance(m, dict):
            other.append(f"{name} = {fmt(m)}")
            continue
        s, unit = metric_unit(name)
        scaled = [None if m.get(k) is None else m[k] * s
                  for k in ("max_after_transient", "rms_after_transient", "max")]
        rows.append([Cell(name, code=True), unit] + [fmt(v) for v in scaled]
                    + [fmt(m.get("settling_time_s"))])
    return {"head": head, "rows": rows, "cls": "metrics", "after": "; ".join(other)}


def _records(rows) -> bool:
    return isinstance(rows, list) and bool(rows) and all(isinstance(r, dict) for r in rows)


def _records_table(rows: list[dict]) -> dict:
    """A list of flat records (the Section 5.2 table) as a table, keys as columns."""
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    body = [[holds_cell(r.get(k)) if k.startswith("holds") else fmt(r.get(k)) for k in keys]
            for r in rows]
    return {"head": keys, "rows": body, "cls": "records"}


def experiment_section(run: RunData) -> dict | None:
    """Section 5.2: the twin against the analytic model (``experiment``, a twin run) and
    the paper's bounds on the errors as the sensors measure them and as they are
    (``section_5_2``, a run with sensors); None when the run has neither."""
    parts = {}
    rows = run.summary.get("experiment")
    if _records(rows):
        parts["experiment"] = _records_table(rows)
    elif run.experiment_md:
        parts["experiment_md"] = run.experiment_md
    rows = run.summary.get("section_5_2")
    if _records(rows):
        parts["section_5_2"] = _records_table(rows)
    return parts or None


def plot_note(res, points: int) -> dict:
    """What the plots' note says: the samples per signal, how they are reduced."""
    return {"samples": res.t.size, "bins": points // 2 if res.t.size > points else None}


def _scenario_items(run: RunData) -> list:
    s, scen = run.summary, run.result.scenario
    return [("name", scen.name), ("description", scen.description), ("seed", scen.seed),
            ("plant", scen.plant), ("status", s.get("status")),
            ("stopped at", None if s.get("stop_time_s") is None
             else f"{s['stop_time_s']:g} s: {s.get('stop_reason') or ''}"),
            ("simulated", f"{fmt(s.get('duration_s'))} s in {s.get('steps')} steps of "
                          f"{fmt(s.get('dt_control_s'))} s"),
            ("wall time", f"{fmt(s.get('wall_time_s'))} s"),
            ("claims measured on", s.get("claims_of")),
            ("folder", os.path.abspath(run.folder))]


def run_page(run: RunData) -> Page:
    """The page of one run."""
    res = run.result
    ctx = context(run)
    figures = figures_of(res)
    points = points_per_trace(count_signals(figures, 1))
    figs = [f for f in (run_figure(fig, ctx, points) for fig in figures) if f is not None]
    figs.append(top_view([run], MAX_POINTS))
    sections = [Section("scenario", "Scenario", "scenario",
                        {"items": _scenario_items(run), "toml": run.toml}),
                Section("claims", "Claims", "claims",
                        claims_data(run.summary.get("claims", [])))]
    exp = experiment_section(run)
    if exp is not None:
        sections.append(Section("section-5-2", "Section 5.2", "experiment", exp))
    sections.append(Section("plots", "Signals", "plots",
                            {"note": plot_note(res, points), "figures": figs}))
    sections.append(Section("metrics", "Metrics", "table",
                            _metrics_data(run.summary.get("metrics", {}))))
    sub = f"{run.summary.get('status')}; {os.path.abspath(run.folder)}"
    return Page(f"omms run '{res.scenario.name}' (seed {res.scenario.seed})", sub, sections,
                figs)
