"""Read a run folder written by ``omms run`` back into a :class:`SimulationResult`.

A run folder (README, "What a run writes") holds ``manifest.json`` (omms.io.outdir),
``scenario.toml`` (the resolved scenario), ``timeseries.csv`` (``%.17g``: every float64
written exactly), optionally ``timeseries.parquet`` (``omms run --parquet``: float64,
each column's unit in its field metadata) and ``summary.json`` (status, stop time and
reason, wall time). :func:`load_run` prefers the Parquet file when it is there and pyarrow
is installed (it reads in milliseconds what the CSV takes seconds to parse); the columns
come back bit for bit either way.

What does not come back exactly: ``wall_time``, which summary.json keeps to 1 ms.
"""
from __future__ import annotations

import json
import os
import warnings

import numpy as np

from ..config import ConfigError, install_hint
from ..kernels.records import COLUMN_UNITS, COLUMNS
from ..scenario import scenario_id
from .outdir import MANIFEST
from ..scenario import Scenario, load
from ..sim.simulation import SimulationResult

__all__ = ["load_run", "read_csv", "read_parquet", "FIELD"]

#: The field a bad run folder is reported under (as ``omms animate RUN_DIR`` does).
FIELD = "RUN_DIR"


def _warn(msg: str) -> None:
    warnings.warn(msg, stacklevel=3)


def _manifest(run_dir: str) -> dict | None:
    """The folder's manifest, None for a folder from before the manifest; a folder of
    another kind of output (a comparison) is a ConfigError."""
    path = os.path.join(run_dir, MANIFEST)
    if not os.path.exists(path):
        return None
    try:
        with open(path, encoding="utf-8") as fh:
            man = json.load(fh)
        kind = man.get("kind")
    except (OSError, ValueError, AttributeError) as exc:
        raise ConfigError(FIELD, f"{path} is not omms's manifest ({exc})") from None
    if kind != "run":
        raise ConfigError(FIELD, f"{run_dir} holds omms {kind or 'output'} output, not a run "
                          "(give a folder written by omms run)")
    return man


def _summary(run_dir: str) -> dict:
    path = os.path.join(run_dir, "summary.json")
    if not os.path.exists(path):
        raise ConfigError(FIELD, f"{run_dir} has no summary.json: the run did not finish "
                          "writing (rerun it: omms run DIR/scenario.toml)")
    try:
        with open(path, encoding="utf-8") as fh:
            summary = json.load(fh)
        summary["status"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(FIELD, f"{path} is not a run's summary ({exc})") from None
    return summary


def read_parquet(path: str) -> tuple[np.ndarray, dict]:
    """The ``(n, len(COLUMNS))`` time series of a ``timeseries.parquet`` (Fortran order) and
    the file's ``omms`` metadata (:meth:`SimulationResult.to_parquet`; {} if none).

    Raises ConfigError(RUN_DIR) for a file that does not read, of another version of omms
    (other columns), or whose units differ from :data:`COLUMN_UNITS`; ImportError without
    pyarrow.
    """
    from ..sim.result import _optional
    pq = _optional("pyarrow.parquet", "reading timeseries.parquet")
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as exc:       # pyarrow's ArrowInvalid is a ValueError
        raise ConfigError(FIELD, f"{path} does not read as Parquet ({exc})") from None
    if tuple(table.column_names) != COLUMNS:
        raise ConfigError(FIELD, f"{path} was written by another version of omms (its "
                          "columns differ)")
    for f in table.schema:
        unit = (f.metadata or {}).get(b"unit", b"").decode()
        if unit != COLUMN_UNITS[f.name]:
            raise ConfigError(FIELD, f"{path}: column {f.name} is in {unit or 'no unit'!r}, "
                              f"not {COLUMN_UNITS[f.name]!r}")
    data = np.empty((table.num_rows, len(COLUMNS)), order="F")
    for i, col in enumerate(table.columns):
        if col.null_count:
            raise ConfigError(FIELD, f"{path}: column {COLUMNS[i]} has missing values")
        data[:, i] = col.to_numpy()
    if data.shape[0] == 0:
        raise ConfigError(FIELD, f"{path} is empty (no rows)")
    try:
        meta = json.loads((table.schema.metadata or {}).get(b"omms", b"{}"))
    except ValueError:
        meta = {}
    return data, meta if isinstance(meta, dict) else {}


class _Rows:
    """The data lines of ``timeseries.csv`` (after the header), with their line numbers;
    without the last line if it is cut short (no final newline)."""

    def __init__(self, fh, drop_last: bool):
        self.fh, self.drop_last, self.count = fh, drop_last, 0

    def __iter__(self):
        prev = None
        for line in self.fh:
            if prev is not None:
                self.count += 1
                yield prev
            prev = line
        if prev is not None and not self.drop_last:
            self.count += 1
            yield prev


def _bad_line(path: str, ncols: int) -> str:
    """Where and why ``path`` does not parse (the error path only: rereads the file)."""
    with open(path) as fh:
        fh.readline()
        for lineno, line in enumerate(fh, start=2):
            fields = line.rstrip("\n").split(",")
            if len(fields) != ncols:
                return f"line {lineno} has {len(fields)} fields, not {ncols}"
            for name, f in zip(COLUMNS, fields):
                try:
                    float(f)
                except ValueError:
                    return f"line {lineno}, column {name}: {f.strip()[:20]!r} is not a number"
    return "it does not parse as numbers"


def read_csv(path: str, warn) -> np.ndarray:
    """The rows of a ``timeseries.csv`` written by omms run, checked.

    A last row cut short (the file does not end with a newline, as a run killed or
    out of disk while writing leaves it) is dropped with a warning; any other bad
    row is a ConfigError naming its line.
    """
    size = os.path.getsize(path)
    if size == 0:
        raise ConfigError("RUN_DIR", f"{path} is empty")
    with open(path, "rb") as fb:
        fb.seek(-1, os.SEEK_END)
        torn = fb.read(1) != b"\n"
    ncols = len(COLUMNS)
    with open(path) as fh:
        first = fh.readline()
        header = first.rstrip("\n")
        if not header.strip() or (torn and first == header and
                                  ",".join(COLUMNS).startswith(header)):
            raise ConfigError("RUN_DIR", f"{path} is empty (a header at most, no rows)")
        if tuple(header.split(",")) != COLUMNS:
            raise ConfigError("RUN_DIR", f"{path} was written by another version of omms")
        rows = _Rows(fh, drop_last=torn)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")            # "input contained no data"
                data = np.loadtxt(rows, delimiter=",", ndmin=2)
        except ValueError:
            raise ConfigError("RUN_DIR", f"{path}: {_bad_line(path, ncols)}") from None
    if data.shape[0] == 0:
        raise ConfigError("RUN_DIR", f"{path} is empty (a header, no rows)")
    if data.shape[1] != ncols:
        raise ConfigError("RUN_DIR", f"{path}: {_bad_line(path, ncols)}")
    if torn:
        warn(f"{path}: its last row (line {rows.count + 2}) is cut short; reading the "
             f"{data.shape[0]} rows before it")
    return data


def load_run(run_dir: str, warn=None) -> SimulationResult:
    """The :class:`SimulationResult` a run folder holds, as ``omms run`` wrote it.

    Parameters
    ----------
    run_dir : str
        A folder written by ``omms run`` (or :func:`omms.report.write_run`).
    warn : callable, optional
        Called with a one-line message for what is read but doubtful: a scenario.toml
        edited since the run (its hash differs from the manifest's), a timeseries.parquet
        that is not this run's (left by an earlier run; the CSV is read), a last CSV row
        cut short (dropped). Default :func:`warnings.warn`.

    Returns
    -------
    SimulationResult
        ``scenario`` from scenario.toml; ``data`` from timeseries.parquet if present and
        pyarrow is installed, else timeseries.csv (bit for bit either way); ``status``,
        ``stop_time`` (s), ``stop_reason`` and ``wall_time`` (s, to 1 ms) from summary.json.

    Raises
    ------
    ConfigError
        ``RUN_DIR: reason``, one line: not a folder, not a run's (no scenario.toml, no time
        series, another kind of output), not finished writing (no summary.json), or a file
        that does not read.
    """
    warn = warn or _warn
    if not os.path.isdir(run_dir):
        raise ConfigError(FIELD, f"{run_dir} is not a folder (give a folder written by "
                          "omms run)")
    man = _manifest(run_dir)
    scen_path = os.path.join(run_dir, "scenario.toml")
    csv_path = os.path.join(run_dir, "timeseries.csv")
    pq_path = os.path.join(run_dir, "timeseries.parquet")
    if not os.path.exists(scen_path):
        raise ConfigError(FIELD, f"{run_dir} has no scenario.toml (give a folder written by "
                          "omms run)")
    if not (os.path.exists(csv_path) or os.path.exists(pq_path)):
        raise ConfigError(FIELD, f"{run_dir} has no timeseries.csv (give a folder written by "
                          "omms run)")
    scenario: Scenario = load(scen_path)
    # The run's identity: the manifest's hash of the scenario it ran (scenario.toml's for
    # a folder from before the manifest).
    ids = list((man or {}).get("scenarios") or [scenario_id(scenario)])
    if scenario_id(scenario) not in ids:
        warn(f"{scen_path} was edited after the run (its hash is not the manifest's); the "
             "result holds it beside the run's time series")
    summary = _summary(run_dir)
    data = None
    if os.path.exists(pq_path):
        try:
            data, meta = read_parquet(pq_path)
        except ImportError:
            if not os.path.exists(csv_path):
                raise ConfigError(FIELD, f"{run_dir} has only timeseries.parquet, which needs "
                                  f"pyarrow: {install_hint('data')}") from None
        else:
            # A Parquet file left from an earlier run of another scenario (or cut short)
            # beside this run's CSV: the CSV is the run's.
            stale = (meta.get("scenario_id", ids[0]) not in ids
                     or data.shape[0] != summary.get("steps", data.shape[0])
                     or meta.get("status", summary["status"]) != summary["status"])
            if stale and os.path.exists(csv_path):
                warn(f"{pq_path} is not this run's (its scenario, rows or status differ "
                     "from summary.json); reading timeseries.csv")
                data = None
            elif stale:
                raise ConfigError(FIELD, f"{pq_path} is not this run's (its scenario, rows "
                                  "or status differ from summary.json)")
    if data is None:
        data = np.asfortranarray(read_csv(csv_path, warn))
    stop = summary.get("stop_time_s")
    return SimulationResult(scenario, data, status=str(summary["status"]),
                            wall_time=float(summary.get("wall_time_s") or 0.0),
                            stop_time=None if stop is None else float(stop),
                            stop_reason=summary.get("stop_reason") or "")
