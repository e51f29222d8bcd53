"""The summary of a batch: ``DIR/summary.json`` and ``DIR/summary.md`` from its ``runs.csv``.

What it holds
=============
* the number of runs per status: ``completed``, ``stopped_early`` (the simulation
  stopped, e.g. on a loss of tracking), ``failed``, and ``missing`` (runs of the batch
  without a row), and each status as written in ``runs.csv``;
* for each metric column (omms.analysis.metrics flattened as ``NAME_STAT``), over the
  **completed** runs only (a stopped run's metrics are over a shorter time, a failed
  run has none): ``n`` (the runs where it is defined: a metric "after the transient"
  is undefined, NaN in ``runs.csv``, in a run shorter than the transient), ``median``,
  ``p10``, ``p90`` (numpy's linear interpolation), ``min``, ``max``, and ``worst`` with
  the run it comes from. The rule for ``worst``: every metric is a magnitude of an
  error, an effort or a time (max |x|, RMS, settling time), larger is worse, so
  ``worst = max``; except the columns of :data:`SMALLER_IS_WORSE`
  (``min_abs_detJ_m2``: nearer a singular platform Jacobian), where ``worst = min``;
* ``claims_holding``: how many completed runs hold each number of claims, and the median;
* ``identical``: whether all completed runs (two or more) gave the same metric row
  (NaN equal to NaN), with a ``note`` saying so -- a seed sweep of a scenario that
  draws nothing random that matters is one run repeated, not a study.

Both files are written atomically (a temporary file, ``fsync``, ``os.replace``);
``summary.json`` is strict JSON (an undefined number is ``null``).
"""
from __future__ import annotations

import collections
import math
import os

import numpy as np

from ..model.kinds import RunStatus

__all__ = ["SMALLER_IS_WORSE", "PERCENTILES", "summarize_rows", "summary_markdown",
           "write_summary"]

#: Metric columns where the smallest value is the worst (module docstring).
SMALLER_IS_WORSE = frozenset({"min_abs_detJ_m2"})
#: The lower and upper percentiles reported, %.
PERCENTILES = (10, 90)

_WORST_RULE = ("worst = max (every metric is a magnitude of an error, an effort or a time: "
               "larger is worse), except min_abs_detJ_m2: worst = min (nearer a singular "
               "platform Jacobian)")


def _number(v) -> float | None:
    """A cell of ``runs.csv`` (omms.batch.read_table) as a float, None if not a number."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v)


def _same(a, b) -> bool:
    fa, fb = _number(a), _number(b)
    if fa is not None and fb is not None:
        return fa == fb or (math.isnan(fa) and math.isnan(fb))
    return a == b


def _stats(rows: list[dict], col: str) -> dict:
    vals = [(_number(r.get(col)), r["run"]) for r in rows]
    finite = [(x, run) for x, run in vals if x is not None and math.isfinite(x)]
    out = {"n": len(finite), "median": None, f"p{PERCENTILES[0]}": None,
           f"p{PERCENTILES[1]}": None, "min": None, "max": None, "worst": None,
           "worst_run": None}
    if not finite:
        return out
    x = np.array([v for v, _ in finite])
    lo, hi = np.percentile(x, PERCENTILES)
    k = int(np.argmin(x) if col in SMALLER_IS_WORSE else np.argmax(x))
    out.update({"median": float(np.median(x)), f"p{PERCENTILES[0]}": float(lo),
                f"p{PERCENTILES[1]}": float(hi), "min": float(x.min()), "max": float(x.max()),
                "worst": float(x[k]), "worst_run": int(finite[k][1])})
    return out


def summarize_rows(rows: list[dict], base_columns: list[str], scenario: str, n_runs: int, *,
                   vary_columns: list[str] = ()) -> dict:
    """The ``summary.json`` content of a batch's rows (omms.batch.read_table).

    ``base_columns`` are the columns every row has (run, seed, the drawn values, status,
    ...); the others are the metric columns. ``vary_columns``: the drawn values' columns.
    """
    rows = sorted(rows, key=lambda r: r["run"])
    status = collections.Counter(str(r["status"]) for r in rows)
    done = [r for r in rows if r["status"] == RunStatus.COMPLETED]
    failed = status.get(RunStatus.FAILED.value, 0)
    counts = {"runs": n_runs, "rows": len(rows), "completed": len(done),
              "stopped_early": len(rows) - len(done) - failed, "failed": failed,
              "missing": max(0, n_runs - len(rows))}
    metric_cols = []
    for r in rows:
        metric_cols += [k for k in r if k not in base_columns and k not in metric_cols]
    holding = collections.Counter(int(r["claims_holding"]) for r in done
                                  if _number(r.get("claims_holding")) is not None)
    identical = len(done) >= 2 and all(
        _same(r.get(c), done[0].get(c)) for r in done[1:] for c in metric_cols + ["claims_holding"])
    note = None
    if identical:
        which = "runs" if len(done) == len(rows) else "completed runs"
        note = (f"all {len(done)} {which} gave the same metrics: the scenario draws nothing "
                "random that matters")
        # Name the drawn values only where they differed between those runs.
        differ = [c for c in vary_columns if not all(_same(r.get(c), done[0].get(c))
                                                     for r in done[1:])]
        if differ:
            note += f" (nor do the values drawn for {', '.join(differ)})"
    walls = [w for w in (_number(r.get("wall_time_s")) for r in rows) if w is not None]
    return {
        "scenario": scenario,
        "counts": counts,
        "statuses": dict(sorted(status.items())),
        "over": "completed runs",
        "worst_rule": _WORST_RULE,
        "identical": identical,
        "note": note,
        "claims_holding": {
            "distribution": {str(k): holding[k] for k in sorted(holding)},
            "median": float(np.median(list(holding.elements()))) if holding else None},
        "wall_time_s": {"total": float(sum(walls)) if walls else None,
                        "median": float(np.median(walls)) if walls else None,
                        "max": float(max(walls)) if walls else None},
        "metrics": {c: _stats(done, c) for c in metric_cols},
    }


def _g(v) -> str:
    return "n/a" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)


def summary_markdown(summary: dict) -> str:
    """``summary.md``: the counts, the note, claims_holding and the metrics' table."""
    c = summary["counts"]
    lines = [f"# Batch of {c['runs']} runs of '{summary['scenario']}'", "",
             f"Runs: {c['completed']} completed, {c['stopped_early']} stopped early, "
             f"{c['failed']} failed" + (f", {c['missing']} without a row" if c["missing"]
                                        else "") + f" (of {c['runs']}).", ""]
    others = {s: n for s, n in summary["statuses"].items() if s != RunStatus.COMPLETED}
    if others:
        lines += ["| status | runs |", "|---|---|"]
        lines += [f"| {s.replace('|', chr(92) + '|')} | {n} |" for s, n in others.items()]
        lines.append("")
    dist = summary["claims_holding"]["distribution"]
    if dist:
        lines += ["Claims holding (completed runs): "
                  + ", ".join(f"{k} in {n} run{'s' if n != 1 else ''}" for k, n in dist.items())
                  + f"; median {_g(summary['claims_holding']['median'])}.", ""]
    metrics = summary["metrics"]
    if summary["identical"]:
        # One run repeated: its values, not a distribution that would look like a study.
        lines += [summary["note"] + ".", "", "| metric | value |", "|---|---|"]
        lines += [f"| {k} | {'undefined' if s['median'] is None else _g(s['median'])} |"
                  for k, s in metrics.items()]
    elif metrics:
        lo, hi = (f"p{p}" for p in PERCENTILES)
        lines += [f"Over the {c['completed']} completed runs; n: the runs where the metric is "
                  "defined; " + summary["worst_rule"] + ".", "",
                  f"| metric | n | median | {lo} | {hi} | worst | worst run |",
                  "|---|---|---|---|---|---|---|"]
        lines += [f"| {k} | {s['n']} | {_g(s['median'])} | {_g(s[lo])} | {_g(s[hi])} | "
                  f"{_g(s['worst'])} | {_g(s['worst_run'])} |" for k, s in metrics.items()]
    else:
        lines.append("No completed run: no metrics.")
    return "\n".join(lines) + "\n"


def write_summary(out_dir: str, rows: list[dict], *, base_columns: list[str], scenario: str,
                  n_runs: int, vary_columns: list[str] = ()) -> dict:
    """Write ``out_dir/summary.json`` and ``out_dir/summary.md`` atomically; returns the
    summary. Raises OSError if they cannot be written."""
    from ..io.atomic import write_atomic
    from ..report import json_text
    summary = summarize_rows(rows, base_columns, scenario, n_runs, vary_columns=vary_columns)
    write_atomic(os.path.join(out_dir, "summary.json"), json_text(summary).encode())
    write_atomic(os.path.join(out_dir, "summary.md"), summary_markdown(summary).encode())
    return summary
