"""The folders omms writes, as the report reads them: what kind a folder is
(:func:`folder_kind`), a run (:func:`read_run`), a batch (:func:`read_batch`), a
comparison (:func:`read_comparison`) and a tuning study (:func:`read_study`).

A folder that is not omms's output raises ConfigError(RUN_DIR) with one line saying why.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import os
import tomllib
from dataclasses import dataclass

from ..batch import read_table
from ..batch.summary import summarize_rows
from ..config import ConfigError
from ..io.runio import load_run
from ..report import summarize
from ..scenario import dumps

__all__ = ["FIELD", "RunData", "Batch", "Study", "read_run", "in_memory", "folder_kind",
           "read_batch", "read_comparison", "read_study", "relabel", "TRIAL_COLUMNS"]

#: The field a bad folder is reported under: ``omms: error: RUN_DIR: reason``.
FIELD = "RUN_DIR"
#: The columns of trials.csv that are not searched parameters (omms.tune's trials table).
TRIAL_COLUMNS = ("number", "state", "objective", *(f"e{i}_ratio" for i in range(1, 7)),
                 *(f"theta{i}_ratio" for i in range(1, 4)), "saturation", "chattering",
                 "failed_runs", "duration_s")


@dataclass(frozen=True)
class RunData:
    """A run folder as the report reads it.

    ``result`` is omms.load_run's SimulationResult (SI columns, angles in rad);
    ``summary`` the folder's ``summary.json``; ``toml`` the resolved ``scenario.toml``
    text; ``experiment_md`` the twin's ``experiment.md`` (None elsewhere); ``label``
    the run's name on the page.
    """

    folder: str
    label: str
    result: object
    summary: dict
    toml: str
    experiment_md: str | None


@dataclass(frozen=True)
class Batch:
    """A batch folder: its ``summary`` (``summary.json``, or computed from the rows when
    the batch has not written one), the ``rows`` of ``runs.csv``, the drawn values'
    columns ``vary`` and the ``batch.toml`` text."""

    folder: str
    summary: dict
    rows: list
    vary: list
    toml: str


@dataclass(frozen=True)
class Study:
    """A tuning study's folder as the report reads it.

    ``record`` is the parsed ``tune.toml`` (``toml`` its text); ``summary`` and
    ``validation`` are ``summary.json`` and ``validation.json``, None where the study
    wrote none; ``trials`` the rows of ``trials.csv`` (numbers parsed, an empty cell as
    None); ``params`` the searched parameters' columns.
    """

    folder: str
    record: dict
    toml: str
    summary: dict | None
    trials: list
    params: list
    validation: dict | None


def read_text(path: str) -> str | None:
    """A text file, None if it does not exist."""
    if not os.path.exists(path):
        return None
    with open(path, encoding="utf-8", errors="replace") as fh:
        return fh.read()


def read_json(path: str):
    """A JSON file; ConfigError(RUN_DIR) when it does not read."""
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError) as exc:
        raise ConfigError(FIELD, f"{path} does not read as JSON ({exc})") from None


def _optional_json(path: str) -> dict | None:
    """A JSON object a study may not have written: None when the file is missing (or
    holds no object); ConfigError when it does not read."""
    if not os.path.exists(path):
        return None
    d = read_json(path)
    return d if isinstance(d, dict) else None


def read_run(folder: str) -> RunData:
    """Read a run folder (the only place the report reads one): omms.load_run for the
    time series and scenario, ``summary.json`` for the claims and metrics. Raises
    ConfigError(RUN_DIR) for a folder that is not a finished run's."""
    result = load_run(folder)
    return RunData(folder, result.scenario.name, result,
                   read_json(os.path.join(folder, "summary.json")),
                   read_text(os.path.join(folder, "scenario.toml")) or "",
                   read_text(os.path.join(folder, "experiment.md")))


def in_memory(folder: str, result) -> RunData:
    """A run that was not written to a folder of its own (``omms compare --html``)."""
    return RunData(folder, result.scenario.name, result, summarize(result),
                   dumps(result.scenario), None)


def relabel(runs: list[RunData]) -> list[RunData]:
    """Runs relabelled so that no two share a label: ``name (folder)``, then ``#k``."""
    names = [r.label for r in runs]
    out, seen = [], set()
    for r in runs:
        label = r.label
        if names.count(label) > 1:
            label = f"{label} ({os.path.basename(os.path.normpath(r.folder))})"
        base, k = label, 2
        while label in seen:
            label, k = f"{base} #{k}", k + 1
        seen.add(label)
        out.append(dataclasses.replace(r, label=label))
    return out


def folder_kind(folder: str) -> str:
    """``"run"``, ``"batch"``, ``"compare"`` or ``"tune"``: what omms wrote into ``folder``.

    Raises ConfigError(RUN_DIR) for a missing folder, a study without ``trials.csv`` (one
    that has not written its outputs yet), or a folder that holds none of them (no
    ``timeseries.csv``/``summary.json``, ``runs.csv``, ``comparison.json`` or
    ``tune.toml`` with ``trials.csv``).
    """
    if not os.path.isdir(folder):
        raise ConfigError(FIELD, f"{folder} is not a folder (give a folder written by omms "
                          "run, batch, compare or tune)")
    has = set(os.listdir(folder))
    # First: tune.toml says what the folder is, whatever else sits beside it (a
    # summary.json, as in a batch's folder).
    if "tune.toml" in has:
        if "trials.csv" not in has:
            raise ConfigError(FIELD, f"{folder} holds a tuning study without trials.csv "
                              "(omms tune writes it when the study ends; rerun the same "
                              "command to resume)")
        return "tune"
    man = {}
    if "manifest.json" in has:
        try:
            man = read_json(os.path.join(folder, "manifest.json"))
        except ConfigError:
            man = {}
        man = man if isinstance(man, dict) else {}
    if "runs.csv" in has and ("batch.toml" in has or "summary.json" in has):
        return "batch"
    if man.get("kind") == "compare" or "comparison.json" in has:
        if "comparison.json" not in has:
            raise ConfigError(FIELD, f"{folder} holds a comparison that did not finish "
                              "(no comparison.json)")
        return "compare"
    if "scenario.toml" in has and ("timeseries.csv" in has or "timeseries.parquet" in has):
        return "run"
    raise ConfigError(FIELD, f"{folder} is not a run, batch, compare or tune folder (no "
                      "timeseries.csv, runs.csv, comparison.json or tune.toml in it)")


def read_batch(folder: str) -> Batch:
    """A batch folder (omms.batch.read_table for ``runs.csv``; omms.batch.summary's
    summarize_rows when there is no ``summary.json``)."""
    rows = read_table(os.path.join(folder, "runs.csv"))
    header = list(rows[0]) if rows else []
    toml = read_text(os.path.join(folder, "batch.toml")) or ""
    try:
        rec = tomllib.loads(toml) if toml else {}
    except tomllib.TOMLDecodeError:
        rec = {}
    # The drawn values' columns sit between "seed" and "status" (omms.batch's columns).
    vary = header[header.index("seed") + 1:header.index("status")] \
        if "seed" in header and "status" in header else []
    summary = None
    if os.path.exists(os.path.join(folder, "summary.json")):
        summary = read_json(os.path.join(folder, "summary.json"))
    if not isinstance(summary, dict) or "metrics" not in summary:
        base = header[:header.index("claims_holding") + 1] if "claims_holding" in header else header
        summary = summarize_rows(rows, base, rec.get("scenario", {}).get("name", "?"),
                                 int(rec.get("runs", len(rows))), vary_columns=vary)
    return Batch(folder, summary, rows, vary, toml)


def read_comparison(folder: str) -> tuple[list, str, list[RunData]]:
    """``(rows of comparison.json, comparison.md text, run folders inside it)``."""
    rows = read_json(os.path.join(folder, "comparison.json"))
    if not isinstance(rows, list):
        raise ConfigError(FIELD, f"{folder}/comparison.json is not a comparison (a list of rows)")
    md = read_text(os.path.join(folder, "comparison.md")) or ""
    inner = []
    # Run folders inside the comparison (if omms compare ever keeps them).
    for entry in sorted(os.listdir(folder)):
        sub = os.path.join(folder, entry)
        if os.path.isdir(sub) and os.path.exists(os.path.join(sub, "timeseries.csv")):
            inner.append(sub)
    return rows, md, inner


def _cell(v: str):
    """A trials.csv cell: an int, a float (``nan`` too), None for "", else the text (a
    ``choice`` value)."""
    if v == "":
        return None
    try:
        f = float(v)
    except ValueError:
        return v
    return int(f) if v.strip().lstrip("+-").isdigit() else f


def read_study(folder: str) -> Study:
    """A tuning study's folder: ``tune.toml``, ``trials.csv`` and, where the study wrote
    them, ``summary.json`` and ``validation.json``."""
    toml = read_text(os.path.join(folder, "tune.toml")) or ""
    try:
        rec = tomllib.loads(toml)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(FIELD, f"{folder}/tune.toml does not read as TOML ({exc})") from None
    path = os.path.join(folder, "trials.csv")
    try:
        with open(path, encoding="utf-8", errors="replace", newline="") as fh:
            table = list(csv.reader(fh))
    except (OSError, csv.Error) as exc:
        raise ConfigError(FIELD, f"cannot read {path} ({exc})") from None
    header = table[0] if table else []
    if "number" not in header or "objective" not in header:
        raise ConfigError(FIELD, f"{path} is not omms tune's trials table (no number and "
                          "objective columns)")
    # A row of another width (a hand-edited file) cannot be placed under the header.
    trials = [{k: _cell(v) for k, v in zip(header, row)} for row in table[1:]
              if len(row) == len(header)]
    params = [h for h in header if h not in TRIAL_COLUMNS]
    return Study(folder, rec, toml, _optional_json(os.path.join(folder, "summary.json")),
                 trials, params, _optional_json(os.path.join(folder, "validation.json")))
