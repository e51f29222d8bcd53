"""Batch runs: N variants of a scenario, in parallel, one row of metrics per run.

Variants
========
Run ``i`` (0-based) of a batch gets ``seed = base seed + i`` and, for each
``--vary KEY=SPEC``, a value drawn from a generator seeded by
``(base seed, i, position of the KEY in the list)``. The draws do not depend
on how many runs the batch has, nor on the order in which runs finish. SPEC is one of:

=========================  ===================================================
``uniform(a, b)``          uniform in [a, b)
``loguniform(a, b)``       log-uniform in [a, b), 0 < a <= b (a gain that spans decades)
``normal(mu, sigma)``      normal
``lognormal(mu, sigma)``   log-normal (of the underlying normal)
``choice(a, b, ...)``      one of the values, equally likely
``grid(a, b, n)``          n evenly spaced values from a to b
``values(a, b, ...)``      the listed values
=========================  ===================================================

The values of ``choice`` and ``values`` are numbers (``2``, ``1.5e-3``), booleans
(``true``/``false``, or ``True``/``False``) or strings, either quoted (``'random'``,
``"random"``; needed for a string with a comma, a space or a quote) or bare
(``choice(random, binary)``: a bare word -- a letter or ``_`` then letters, digits,
``_``, ``.``, ``-`` -- that is not a number or a boolean is taken as a string).

``grid`` and ``values`` are not random: all of them together form a Cartesian
product, enumerated in order, and run ``i`` takes entry ``i mod size``.
KEY is a dotted scenario key (``controller.gains.Q``), optionally with an index
for one component of a vector (``controller.gains.K[2]``); a scalar drawn for a
vector key sets all its components. ``seed`` cannot be varied (run ``i`` has seed
``base seed + i``; set the base with ``--set seed=N``).

Before anything is written, every run is built and checked as ``omms run`` checks
a run (values, and the duration against the control period and
:data:`omms.sim.simulation.MAX_STEPS`); a bad one refuses the whole batch
(:class:`~omms.config.ConfigError`, naming the run).

Output
======
``DIR/batch.lock``
    Held (``fcntl.flock``, exclusive) for the batch's whole life: one writer per
    folder. A second batch into the same folder is refused (ConfigError naming the
    holder's pid; ``omms batch`` exits 2). The file stays; it is free as soon as
    no batch runs (the kernel releases the lock of a killed process).
``DIR/batch.toml``
    The batch (resolved scenario, runs, vary specs, duration), written
    atomically once the inputs are checked and the lock is held; a folder whose
    ``batch.toml`` differs (other than in ``runs``) is refused.
``DIR/runs.csv``
    A header, then one row per run as it finishes, in finishing order: ``run``,
    ``seed``, the drawn values, ``status``, ``reason``, ``wall_time_s``,
    ``claims_holding`` and the per-run metrics of :func:`omms.analysis.metrics`
    flattened as ``NAME_STAT`` (these come with the first completed run: if only
    failed runs came before it, the table is rewritten with them, atomically, and
    the failed rows' metric cells are empty). Each row is one complete
    ``\\n``-terminated line (a value's own line breaks become spaces) written with
    one ``write``, then ``fsync``-ed, so that a kill leaves whole rows (a row that
    meets a full disk is truncated away again). ``status`` is the simulation's
    (``completed``, or why the run stopped early, e.g. ``stopped at t = ...``;
    ``reason`` empty), or ``failed``: the run raised (``reason``: the exception on
    one line, e.g. ``controller.law: Law.step raised ...``) or its worker process
    died twice while running it (below). :func:`read_table` reads the rows back.
``DIR/summary.json``, ``DIR/summary.md``
    Written atomically at the end of a batch that has all its rows written (also after
    failed runs): runs per status, each metric's median, p10/p90 and worst over the
    completed runs, the distribution of ``claims_holding``, and a note when all
    completed runs gave the same metrics (omms.batch.summary). If they cannot be
    written the batch stops (:class:`BatchStopped`, exit 1); a rerun writes them.

Resume: rerunning the same batch into the same DIR (``runs`` may grow) skips the
runs that have a row (and says how many) and runs the others; ``failed`` rows are
tried again. A damaged table -- a torn last row from a kill or a full disk, a
hand-truncated row, rows interleaved by two writers of an older version: any line
without its newline, of another width than the header, whose ``run`` or ``seed``
is not an integer, or repeating a run -- is repaired first: the bad rows are
dropped, with a message saying how many, and the table is rewritten atomically (a
temporary file, ``fsync``, ``os.replace``). A table of the version before
``reason`` existed is given the column.

Worker processes: at most two runs per local worker are handed out at a time (one
running, one queued, so that no worker idles while the driver writes a row), so
that a worker's death (killed, out of memory, a crash in a Python law) is known
to concern the runs then in flight. They are run again, one at a time, in new
workers; a run in flight at :data:`WORKER_DEATHS` (2) deaths, the last time
alone, becomes a ``failed`` row, and the batch goes on. Each death is reported in
one line. Workers leave by themselves when the driver is killed. On Dask the
scheduler handles lost workers (its ``allowed-failures``), and a run that raises
or is lost is a ``failed`` row.

Exit status of ``omms batch``
    0: every run has a row and none failed (runs that stopped early count as done);
    1: some runs failed (rerun to try them again), or the batch stopped because
    ``runs.csv`` could not be written -- a full disk (``ENOSPC``, ``EDQUOT``, or
    ``EFBIG`` from a file size limit) or another ``OSError``
    (:class:`BatchStopped`, one line naming the file, the error and the runs
    kept; the rows written stay and the table can be resumed);
    2: bad input (one line, ``omms: error: FIELD: reason``, before anything is
    written), a folder held by another batch, or holding a different batch.
"""
from __future__ import annotations

import ast
import collections
import contextlib
import csv
import dataclasses
import errno
import functools
import io
import itertools
import math
import multiprocessing
import os
import re
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Callable, Iterable, Iterator

import numpy as np
import tomli_w
import tomllib

from ..io.atomic import Busy, lock, write_all, write_atomic
from ..model.kinds import Plant
from ..config import ConfigError
from ..scenario import Scenario, apply_overrides, dumps

__all__ = ["VarySpec", "BatchStopped", "parse_vary", "expand", "check_options", "check_runs",
           "run_one", "run_batch", "read_table", "execute", "connect"]

_SPEC = re.compile(r"^\s*([a-z]+)\s*\((.*)\)\s*$")
_RANDOM = {"uniform": 2, "loguniform": 2, "normal": 2, "lognormal": 2, "choice": None}
_FIXED = {"grid": 3, "values": None}
_BARE = re.compile(r"^[A-Za-z_][\w.\-]*$")
_INT = re.compile(r"^-?\d+$")
#: Worker deaths a run may be in flight for before it is recorded as failed.
WORKER_DEATHS = 2
#: Seconds between a worker's checks that the driver still lives.
_PARENT_POLL_S = 0.5
_DISK_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


class BatchStopped(RuntimeError):
    """The batch could not go on (the table cannot be written); the rows done are kept."""


@dataclass(frozen=True)
class VarySpec:
    """One ``--vary KEY=SPEC``: the key, optional component index, kind and arguments."""

    key: str
    index: int | None
    kind: str
    args: tuple

    @property
    def column(self) -> str:
        return self.key if self.index is None else f"{self.key}[{self.index}]"

    def __str__(self) -> str:
        """``KEY=SPEC`` again (what :func:`parse_vary` reads)."""
        return f"{self.column}={self.kind}({', '.join(repr(a) for a in self.args)})"

    def fixed_values(self) -> list:
        if self.kind == "grid":
            a, b, n = self.args
            return list(np.linspace(a, b, int(n)))
        return list(self.args)

    def draw(self, rng: np.random.Generator):
        if self.kind == "uniform":
            return float(rng.uniform(*self.args))
        if self.kind == "loguniform":
            a, b = self.args
            return float(np.exp(rng.uniform(np.log(a), np.log(b))))
        if self.kind == "normal":
            return float(rng.normal(*self.args))
        if self.kind == "lognormal":
            return float(rng.lognormal(*self.args))
        return self.args[int(rng.integers(len(self.args)))]


def _split_args(text: str) -> list[str]:
    """The comma-separated items of a SPEC's parentheses (commas inside quotes kept)."""
    items, cur, quote = [], [], None
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
            cur.append(ch)
        elif ch == ",":
            items.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    items.append("".join(cur))
    if len(items) > 1 and not items[-1].strip():
        items.pop()                       # a trailing comma, as Python allows
    return [s.strip() for s in items]


def _arg_value(item: str):
    """One SPEC argument: a Python/TOML literal, ``true``/``false``, or a bare word."""
    if item in ("true", "false"):
        return item == "true"
    try:
        return ast.literal_eval(item)
    except (ValueError, SyntaxError):
        if _BARE.match(item):
            return item
        raise


def parse_vary(item: str) -> VarySpec:
    """Parse ``"KEY=SPEC"`` (see the module docstring); raises ConfigError."""
    key, sep, spec = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError("--vary", f"expected KEY=SPEC, got {item!r}")
    index = None
    m = re.match(r"^(.*)\[(\d+)\]$", key)
    if m:
        key, index = m.group(1), int(m.group(2))
    if key == "seed":
        raise ConfigError("--vary seed", "cannot be varied: run i has seed = base seed + i "
                          "(set the base with --set seed=N)")
    m = _SPEC.match(spec)
    if not m or m.group(1) not in {**_RANDOM, **_FIXED}:
        raise ConfigError(f"--vary {key}", "SPEC must be uniform(a,b), loguniform(a,b), "
                          "normal(mu,sigma), lognormal(mu,sigma), choice(...), grid(a,b,n) "
                          "or values(...)")
    kind = m.group(1)
    try:
        items = _split_args(m.group(2)) if m.group(2).strip() else []
        if any(not s for s in items):
            raise ValueError("empty item")
        args = tuple(_arg_value(s) for s in items)
    except (ValueError, SyntaxError):
        raise ConfigError(f"--vary {key}", f"cannot read the arguments of {spec.strip()!r} "
                          "(numbers, true/false, 'quoted' or bare-word strings)") from None
    need = {**_RANDOM, **_FIXED}[kind]
    if need is not None and len(args) != need:
        raise ConfigError(f"--vary {key}", f"{kind} takes {need} arguments, got {len(args)}")
    if not args:
        raise ConfigError(f"--vary {key}", f"{kind} needs at least one value")
    numeric = kind in ("uniform", "loguniform", "normal", "lognormal", "grid")
    if numeric and not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args):
        raise ConfigError(f"--vary {key}", f"{kind} takes numbers, got {spec.strip()!r}")
    if kind in ("normal", "lognormal") and args[1] < 0:
        raise ConfigError(f"--vary {key}", f"{kind}(mu, sigma) needs sigma >= 0")
    if kind in ("uniform", "loguniform") and args[1] < args[0]:
        raise ConfigError(f"--vary {key}", f"{kind}(a, b) needs a <= b")
    if kind == "loguniform" and not args[0] > 0:
        raise ConfigError(f"--vary {key}", "loguniform(a, b) needs a > 0")
    if kind == "grid" and (int(args[2]) != args[2] or args[2] < 1):
        raise ConfigError(f"--vary {key}", "grid(a, b, n) needs a whole n >= 1")
    if not numeric and not all(isinstance(a, (int, float, str, bool)) for a in args):
        raise ConfigError(f"--vary {key}", f"{kind} takes numbers, strings or booleans")
    return VarySpec(key, index, kind, tuple(args))


def _override(base: Scenario, spec: VarySpec, value) -> str:
    current = base
    for part in spec.key.split("."):
        if not hasattr(current, part):
            raise ConfigError(spec.key, "unknown key")
        current = getattr(current, part)
    if dataclasses.is_dataclass(current) or (isinstance(current, tuple) and current
                                             and dataclasses.is_dataclass(current[0])):
        raise ConfigError(spec.column, "is a table; vary one of its values instead")
    if isinstance(current, tuple):
        vals = list(current)
        if spec.index is None:
            vals = [value] * len(vals)
        elif spec.index < len(vals):
            vals[spec.index] = value
        else:
            raise ConfigError(spec.column, f"index out of range (length {len(vals)})")
        return f"{spec.key}={_toml_value(vals)}"
    if spec.index is not None:
        raise ConfigError(spec.column, "is not a vector")
    return f"{spec.key}={_toml_value(value)}"


def _toml_value(v) -> str:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return tomli_w.dumps({"v": v})[4:].strip()


def _specs(vary: Iterable) -> list[VarySpec]:
    specs = [parse_vary(v) if isinstance(v, str) else v for v in vary]
    seen = set()
    for s in specs:
        if s.column in seen:
            raise ConfigError(f"--vary {s.column}", "given twice")
        seen.add(s.column)
    return specs


def expand(base: Scenario, n_runs: int, vary: Iterable[str] = ()) -> list[tuple[int, Scenario, dict]]:
    """The batch's runs: ``(run id, scenario, drawn values)`` for ``i = 0 .. n_runs-1``."""
    specs = _specs(vary)
    fixed = [s for s in specs if s.kind in _FIXED]
    product = list(itertools.product(*[s.fixed_values() for s in fixed])) or [()]
    runs = []
    for i in range(n_runs):
        drawn = {}
        overrides = []
        combo = dict(zip((s.column for s in fixed), product[i % len(product)]))
        for j, s in enumerate(specs):
            if s.kind in _FIXED:
                value = combo[s.column]
            else:
                value = s.draw(np.random.default_rng([base.seed, i, j]))
            value = value.item() if isinstance(value, np.generic) else value
            drawn[s.column] = value
            overrides.append(_override(base, s, value))
        run = apply_overrides(base, overrides) if overrides else base
        # The seed is a validated integer's sum: no need to validate the whole scenario again.
        runs.append((i, dataclasses.replace(run, seed=base.seed + i), drawn))
    return runs


def check_options(n_runs: int, workers: int | None = None, duration: float | None = None,
                  connect_timeout: float | None = None) -> None:
    """Refuse bad batch options (ConfigError): runs, workers, duration (s), timeout (s)."""
    if n_runs < 1:
        raise ConfigError("--runs", f"must be >= 1 (got {n_runs})")
    if workers is not None and workers < 1:
        raise ConfigError("--workers", f"must be >= 1 (got {workers})")
    if duration is not None and not (math.isfinite(duration) and duration >= 0):
        raise ConfigError("--duration", "must be a finite time >= 0 s (0 or omitted: the "
                          f"path's full time), got {duration:g}")
    if connect_timeout is not None and not (math.isfinite(connect_timeout)
                                            and connect_timeout > 0):
        raise ConfigError("--connect-timeout", f"must be a finite number of seconds > 0 "
                          f"(got {connect_timeout:g})")


def check_runs(runs: list[tuple[int, Scenario, dict]], duration: float | None = None) -> None:
    """Refuse the batch if one of its runs would be refused by ``omms run`` (ConfigError).

    The check of :func:`omms.sim.simulation.run_steps` (the duration, s, against the control
    period and the longest run), on each run with its own ``dt_control``.
    """
    from ..sim.simulation import run_steps
    for i, scen, drawn in runs:
        try:
            run_steps(scen, duration)
        except ConfigError as exc:
            which = ", ".join(f"{k} = {v!r}" for k, v in drawn.items())
            raise ConfigError(exc.path, f"{exc.reason} (run {i}{': ' + which if which else ''})"
                              ) from None


def _flat_metrics(m: dict) -> dict:
    out = {}
    for name, val in m.items():
        if isinstance(val, dict):
            for stat, x in val.items():
                out[f"{name}_{stat}"] = x
        else:
            out[name] = val
    return out


def _base_columns(vary: Iterable = ()) -> list[str]:
    """The columns every row has, failed ones included; a run's metrics follow them."""
    return ["run", "seed", *[s.column for s in _specs(vary)], "status", "reason",
            "wall_time_s", "claims_holding"]


def _merge(header: list[str], keys: Iterable[str]) -> list[str]:
    return list(header) + [k for k in keys if k not in header]


def run_one(scen: Scenario, run_id: int, drawn: dict, duration: float | None = None) -> dict:
    """Simulate one run (the Scenario travels to a worker pickled) -> its table row."""
    from ..analysis import claims, columns, metrics
    from ..sim.simulation import simulate
    t0 = time.perf_counter()
    res = simulate(scen, duration=duration)
    row = {"run": run_id, "seed": scen.seed, **drawn, "status": res.status, "reason": "",
           "wall_time_s": time.perf_counter() - t0, "claims_holding": 0}
    cols = columns(res)      # read the columns once for both
    row.update(_flat_metrics(metrics(cols)))
    row["claims_holding"] = sum(1 for c in claims(cols) if c["holds"])
    return row


def _one_line(exc: BaseException) -> str:
    text = str(exc) if isinstance(exc, ConfigError) else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split())[:500]


def _failed_row(run_id: int, seed: int, drawn: dict, reason: str, wall: float = 0.0) -> dict:
    return {"run": run_id, "seed": seed, **drawn, "status": "failed", "reason": reason,
            "wall_time_s": wall}


def _attempt(scen: Scenario, run_id: int, drawn: dict, duration: float | None = None) -> dict:
    """:func:`run_one`, with any exception turned into a ``failed`` row (in the worker)."""
    return _attempt_with(run_one, scen, run_id, drawn, duration)


def _attempt_with(fn: Callable[..., dict], scen: Scenario, run_id: int, drawn: dict,
                  *rest) -> dict:
    """``fn(scen, run_id, drawn, *rest)``, an exception turned into a ``failed`` row."""
    t0 = time.perf_counter()
    try:
        return fn(scen, run_id, drawn, *rest)
    except Exception as exc:          # noqa: BLE001 -- the batch goes on; the row says why
        return _failed_row(run_id, scen.seed, drawn, _one_line(exc), time.perf_counter() - t0)


# --- the table --------------------------------------------------------------------------

def _cells(line: str) -> list[str] | None:
    try:
        return next(csv.reader([line], strict=True))
    except (csv.Error, StopIteration):
        return None


def _parse(text: str) -> tuple[list[str] | None, list[list[str]], int]:
    """``(header, rows as cells, damaged lines)`` of a ``runs.csv``'s text.

    A line without its newline (torn), of another width than the header, whose
    ``run`` or ``seed`` is not an integer, or repeating a run already seen, is damaged.
    """
    lines = text.split("\n")
    torn = lines.pop()                    # "" when the text ends with a whole line
    damaged = 1 if torn.strip() else 0
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    header = _cells(lines[0]) if lines else None
    if header is None or "run" not in header or "seed" not in header:
        return None, [], damaged + sum(1 for ln in lines if ln.strip())
    i_run, i_seed = header.index("run"), header.index("seed")
    rows, seen = [], set()
    for line in lines[1:]:
        if not line.strip():
            continue
        cells = _cells(line)
        if (cells is None or len(cells) != len(header) or not _INT.match(cells[i_run])
                or not _INT.match(cells[i_seed]) or int(cells[i_run]) in seen):
            damaged += 1
            continue
        seen.add(int(cells[i_run]))
        rows.append(cells)
    return header, rows, damaged


def read_table(path: str) -> list[dict]:
    """Rows of a ``runs.csv`` (numbers as floats where they parse; damaged rows left out)."""
    if not os.path.exists(path):
        return []
    with open(path, encoding="utf-8", errors="replace", newline="") as fh:
        header, rows, _ = _parse(fh.read())
    return [{k: _num(v) for k, v in zip(header, r)} for r in rows]


def _num(v: str):
    try:
        f = float(v)
    except ValueError:
        return v
    return int(f) if f.is_integer() and "." not in v and "e" not in v.lower() else f


def _csv(v) -> str:
    if v is None:
        return ""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    if isinstance(v, str):
        return " ".join(v.splitlines())   # one row, one line
    return str(v)


def _line(cells: Iterable) -> bytes:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_csv(c) for c in cells])
    return buf.getvalue().encode("utf-8")


class _Table:
    """``runs.csv`` opened for appending whole rows (the folder's lock is held).

    ``header`` is the table's (None: no table yet, written with the first row). The
    metric columns come with the first run that has them: a row with columns the
    header lacks (a run that completed after only failed ones) rewrites the table
    with them, atomically.
    """

    def __init__(self, path: str, header: list[str] | None, base: list[str]):
        self.path, self.header, self.base = path, header, base
        self.fd = self._open()

    def _open(self) -> int:
        return os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def _append(self, data: bytes) -> None:
        start = os.fstat(self.fd).st_size
        try:
            write_all(self.fd, data)     # one write unless the disk fills up mid-row
            os.fsync(self.fd)
        except OSError:
            # Take a torn row back (a truncation frees space, so it succeeds on a full
            # disk); if it cannot be, the next resume drops it.
            with contextlib.suppress(OSError):
                os.ftruncate(self.fd, start)
            raise

    def append(self, row: dict) -> None:
        if self.header is None:
            self.header = _merge(self.base, row)
            self._append(_line(self.header))
        elif any(k not in self.header for k in row):
            self._widen(_merge(self.header, row))
        self._append(_line(row.get(k, "") for k in self.header))

    def _widen(self, header: list[str]) -> None:
        with open(self.path, "rb") as fh:
            old, rows, _ = _parse(fh.read().decode("utf-8", errors="replace"))
        rows = [[dict(zip(old, r)).get(k, "") for k in header] for r in rows]
        write_atomic(self.path, _line(header) + b"".join(_line(r) for r in rows))
        os.close(self.fd)                 # the old file's: append to the new one
        self.fd = self._open()
        self.header = header

    def close(self) -> None:
        os.close(self.fd)


def _repair(path: str, base: list[str], say: Callable[[str], None]
            ) -> tuple[list[str] | None, list[list[str]]]:
    """``(header, rows as cells)`` of the runs done in ``path``, the table made clean.

    Drops damaged rows and ``failed`` ones (they are run again), gives a table of an
    older version this version's columns, and rewrites the table atomically if it
    changed. ``header`` is None when there is no table yet.
    """
    if not os.path.exists(path):
        return None, []
    with open(path, "rb") as fh:
        raw = fh.read()
    old, rows, damaged = _parse(raw.decode("utf-8", errors="replace"))
    if old is None:
        header = None
    else:
        mine = base[:base.index("status")]          # run, seed, the drawn values
        theirs = old[:old.index("status")] if "status" in old else old
        if theirs != mine:
            raise ConfigError(path, f"was written by another batch (columns {', '.join(theirs)}"
                              f", not {', '.join(mine)}); use another --out")
        header = _merge(base, old)
        if header != old:         # an older table (e.g. no reason): the same rows, moved
            rows = [[dict(zip(old, r)).get(k, "") for k in header] for r in rows]
    changed = damaged > 0 or header != old
    failed = 0
    if header is not None:
        i_status = header.index("status")
        failed = sum(1 for r in rows if r[i_status] == "failed")
        rows = [r for r in rows if r[i_status] != "failed"]
    if damaged:
        say(f"{path}: dropped {damaged} damaged row{'s' if damaged != 1 else ''} (torn, "
            "truncated or malformed); those runs are done again")
    if failed:
        say(f"{path}: {failed} failed run{'s' if failed != 1 else ''} tried again")
    if changed or failed:
        write_atomic(path, b"" if header is None else
                      _line(header) + b"".join(_line(r) for r in rows))
    return header, rows


@contextlib.contextmanager
def _folder_lock(out_dir: str) -> Iterator[int]:
    """Hold ``out_dir/batch.lock`` (omms.io.atomic.lock) or refuse: one batch per folder."""
    try:
        with lock(os.path.join(out_dir, "batch.lock"), wait=False) as fd:
            yield fd
    except Busy as exc:
        raise ConfigError(out_dir, f"another batch (pid {exc.holder or '?'}) is writing into "
                          "this folder; wait for it to end or use another --out") from None


def _batch_record(base: Scenario, n_runs: int, vary: list[str], duration) -> dict:
    rec = {"runs": n_runs, "vary": [str(v) for v in vary],
           "scenario": tomllib.loads(dumps(base))}
    if duration is not None:
        rec["duration"] = duration
    return rec


def _to_stderr(msg: str) -> None:
    print(f"omms: {msg}", file=sys.stderr, flush=True)


# --- running ----------------------------------------------------------------------------

def run_batch(base: Scenario, n_runs: int, out_dir: str, vary: Iterable[str] = (),
              workers: int | None = None, scheduler: str | None = None,
              duration: float | None = None,
              progress: Callable[[int, int], None] | None = None,
              connect_timeout: float = 10.0,
              notify: Callable[[str], None] | None = None) -> list[dict]:
    """Run the batch into ``out_dir`` and return all its rows, sorted by run id.

    Parameters
    ----------
    base : Scenario
        The scenario every run starts from.
    n_runs : int
        Number of runs.
    vary : iterable of str
        ``KEY=SPEC`` items (module docstring).
    workers : int, optional
        Local worker processes (default: all cores); 1 runs in this process.
    scheduler : str, optional
        Address of a running Dask distributed scheduler; the runs go there instead.
    duration : float, optional
        Simulated time per run, s (default, or 0: the scenario's).
    progress : callable, optional
        Called as ``progress(done, total)`` after each run.
    connect_timeout : float
        How long to try to reach ``scheduler``, s.
    notify : callable, optional
        Called with each message (the start, runs skipped, rows dropped, workers lost);
        by default they go to stderr.

    Raises
    ------
    ConfigError
        Bad inputs, before anything is written (module docstring); another batch holds
        the folder; the folder holds a different batch.
    BatchStopped
        The table could not be written (e.g. a full disk); the rows written are kept.
    """
    say = notify or _to_stderr
    vary = list(vary)
    check_options(n_runs, workers, duration, connect_timeout)
    duration = duration or None           # 0 is the scenario's own duration, as omitted
    runs = expand(base, n_runs, vary)          # every variant built and validated
    check_runs(runs, duration)
    base_cols = _base_columns(vary)
    record = _batch_record(base, n_runs, vary, duration)
    rec_path = os.path.join(out_dir, "batch.toml")
    table_path = os.path.join(out_dir, "runs.csv")
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(_connect(scheduler, connect_timeout)) if scheduler else None
        try:
            os.makedirs(out_dir, exist_ok=True)
            lock_fd = stack.enter_context(_folder_lock(out_dir))
        except OSError as exc:
            raise ConfigError(out_dir, f"cannot be the batch's folder ({exc.strerror})") from None
        if os.path.exists(rec_path):
            try:
                with open(rec_path, "rb") as fh:
                    old = tomllib.load(fh)
            except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
                raise ConfigError(rec_path, f"cannot be read ({_one_line(exc)}); it records "
                                  "the batch in this folder: use another --out") from None
            if {k: v for k, v in old.items() if k != "runs"} != \
                    {k: v for k, v in record.items() if k != "runs"}:
                raise ConfigError(out_dir, "holds a different batch (batch.toml differs); "
                                  "use another --out")
        n_local = workers or os.cpu_count() or 1
        where = (f"Dask scheduler {scheduler}" if scheduler else "in this process"
                 if n_local == 1 else f"{min(n_local, n_runs)} local processes")
        say(f"batch of {n_runs} runs of '{base.name}' -> {out_dir} ({where})")
        try:
            header, done = _repair(table_path, base_cols, say)
            write_atomic(rec_path, tomli_w.dumps(record).encode())
            table = _Table(table_path, header, base_cols)
        except OSError as exc:
            raise BatchStopped(f"{out_dir}: cannot write ({exc.strerror}); the rows written "
                               "are kept, rerun the same command when it can be written") from None
        stack.callback(table.close)
        done_ids = {int(r[0]) for r in done}
        todo = [(i, s, d) for i, s, d in runs if i not in done_ids]
        count = n_runs - len(todo)
        if count:
            say(f"resuming: {count} of {n_runs} runs already in {table_path}, skipped")
        if progress is not None:
            progress(count, n_runs)
        jobs = [(s, i, d, duration) for i, s, d in todo]
        for row in _execute(jobs, workers, client, say, (lock_fd,)):
            try:
                table.append(row)
            except OSError as exc:
                what = ("the disk is full" if exc.errno in _DISK_FULL else "cannot write")
                raise BatchStopped(
                    f"{table_path}: {what} ({exc.strerror}); {count} of {n_runs} runs kept, "
                    "rerun the same command to resume") from None
            count += 1
            if progress is not None:
                progress(count, n_runs)
        rows = sorted(read_table(table_path), key=lambda r: r["run"])
        # The batch's summary (omms.batch.summary), written while the lock is still held.
        from .summary import write_summary
        try:
            write_summary(out_dir, rows, base_cols, base.name, n_runs,
                          [s.column for s in _specs(vary)])
        except OSError as exc:
            raise BatchStopped(
                f"{out_dir}: cannot write summary.json/summary.md ({exc.strerror}); runs.csv "
                f"has its {count} rows, rerun the same command to write them") from None
    return rows


@contextlib.contextmanager
def _connect(address: str, timeout: float):
    """A Dask client of the scheduler at ``address``, or a ConfigError in one line."""
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError("--scheduler", "needs dask.distributed "
                          "(pip install 'dask[distributed]')") from None
    try:
        client = Client(address, timeout=timeout)
    except ValueError as exc:             # not an address (a missing port, no scheme...)
        raise ConfigError("--scheduler", f"{address!r} is not a scheduler address "
                          f"({_one_line(exc)})") from None
    except Exception as exc:              # noqa: BLE001 -- OSError, TimeoutError...
        raise ConfigError("--scheduler", f"cannot connect to {address!r} within {timeout:g} s "
                          f"({_one_line(exc)})") from None
    try:
        yield client
    finally:
        client.close()


def _worker_init(parent: int, driver_fds: tuple[int, ...]) -> None:
    """Worker initializer: drop the driver's files, and leave when the driver is gone.

    A forked worker holds copies of the driver's descriptors: closed here, the folder's
    lock goes with the driver (a killed driver's lock is free even while its orphaned
    workers finish a run). An orphan would wait for work forever (it holds the pool's
    pipes itself): a thread ends it once its parent has changed.
    """
    for fd in driver_fds:
        with contextlib.suppress(OSError):
            os.close(fd)

    def watch():
        while os.getppid() == parent:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)
    threading.Thread(target=watch, daemon=True, name="omms-parent-watch").start()


def execute(jobs: list, workers: int | None = None, client=None,
            notify: Callable[[str], None] | None = None,
            fn: Callable[..., dict] | None = None) -> Iterator[dict]:
    """Run ``jobs`` in parallel as ``omms batch`` does; yield their rows as they finish.

    Parameters
    ----------
    jobs : list of tuple
        ``(scenario, run id, drawn, duration[, ...])``: the arguments of ``fn``.
    workers : int, optional
        Local worker processes (default: all cores; 1: in this process). Ignored with
        ``client``.
    client : distributed.Client, optional
        Run on this Dask cluster instead (see :func:`connect`).
    notify : callable, optional
        Called with each message (a worker process lost); by default stderr.
    fn : callable, optional
        What a worker runs, ``fn(*job) -> row`` (default :func:`run_one`). It must be
        importable by the workers (a module-level function) and should not raise; an
        exception, or a worker that dies twice on a job, gives a ``failed`` row
        (``status = "failed"``, ``reason``) for that job.
    """
    yield from _execute(list(jobs), workers, client, notify or _to_stderr, (), fn)


def connect(address: str, timeout: float = 10.0):
    """Context manager: a Dask client of the scheduler at ``address`` (s of ``timeout``),
    or a ConfigError("--scheduler", ...) in one line."""
    return _connect(address, timeout)


def _execute(jobs: list, workers: int | None, client, say,
             driver_fds: tuple[int, ...] = (), fn: Callable[..., dict] | None = None
             ) -> Iterator[dict]:
    """Rows of ``jobs`` (``(scenario, run id, drawn, duration)``) as they finish.

    ``driver_fds``: descriptors a local worker process closes when it starts; ``fn``: what
    runs a job (:func:`execute`; default :func:`run_one`).
    """
    if not jobs:
        return
    attempt = _attempt if fn is None else functools.partial(_attempt_with, fn)
    if client is not None:
        yield from _execute_dask(jobs, client, attempt)
        return
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        for job in jobs:
            yield attempt(*job)
        return
    # Even one job goes to a worker process when processes were asked for: a run that
    # kills its process (e.g. one retried after doing so) must not take the driver along.
    yield from _execute_pool(jobs, min(workers, len(jobs)), say, driver_fds, attempt)


def _warm_up(scen: Scenario) -> None:
    """Load the compiled kernels here, once, for forked workers to start with them.

    A worker's first run otherwise spends ~1 s (more on a busy machine) loading them from
    numba's cache, every worker and again in each new pool. Only where workers are forked,
    and without the plant or law that could run user code or hold a context (a
    MuJoCo twin, a Python law): a one-step run of the built-in loop.
    """
    if multiprocessing.get_start_method(allow_none=False) != "fork":
        return
    if scen.plant != Plant.ANALYTIC:
        return
    warm = dataclasses.replace(scen, controller=dataclasses.replace(scen.controller, law=""))
    with contextlib.suppress(Exception):  # a worker meets any real problem itself
        run_one(warm, -1, {}, warm.sim.dt_control)


def _execute_pool(jobs: list, workers: int, say, driver_fds, attempt=None) -> Iterator[dict]:
    """:func:`_execute` on local processes, through the deaths of worker processes.

    At most two jobs per worker are in the pool, so that the jobs a dead worker may have
    been running are known (a broken pool fails all it holds). Those become suspects,
    run again one at a time in a new pool: an innocent one completes, and a run that
    kills its worker again, alone, is recorded as ``failed`` (:data:`WORKER_DEATHS`).
    """
    attempt = attempt or _attempt
    pending = collections.deque(jobs)
    suspects: collections.deque = collections.deque()
    deaths: dict[int, int] = {}
    _warm_up(jobs[0][0])
    while pending or suspects:
        # The platform's start method (fork on Linux: the workers start with the modules
        # loaded, and a script calling run_batch needs no ``__main__`` guard).
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init,
                                   initargs=(os.getpid(), tuple(driver_fds)))
        inflight: dict = {}
        alone = False                     # a suspect is running by itself
        broken = ok = False
        try:
            while pending or suspects or inflight:
                # Two jobs a worker: one to run, one waiting in its queue, so that no worker
                # idles while the driver writes a row (a death makes both suspects).
                while not alone and (suspects and not inflight or not suspects and pending
                                     and len(inflight) < 2 * workers):
                    queue = suspects or pending
                    job = queue.popleft()
                    try:
                        inflight[pool.submit(attempt, *job)] = job
                    except BrokenProcessPool:   # a worker died since the last wait
                        queue.appendleft(job)
                        broken = True
                        break
                    alone = queue is suspects
                if broken:
                    break
                finished, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for fut in finished:
                    try:
                        row = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    except Exception as exc:  # noqa: BLE001 -- e.g. a result that cannot be pickled
                        job = inflight[fut]
                        row = _failed_row(job[1], job[0].seed, job[2], _one_line(exc))
                    inflight.pop(fut)
                    alone = False
                    yield row
                if broken:
                    break
            ok = True
        finally:
            if not ok and not broken:
                # Stopped from outside (disk full, Ctrl-C): do not wait for runs in flight;
                # the pool has no public way to stop its workers.
                for p in list((getattr(pool, "_processes", None) or {}).values()):
                    with contextlib.suppress(Exception):
                        p.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
        if not broken:
            continue
        # Shut down, the pool has resolved every future: those that finished before the
        # death are rows, the others were lost with it.
        for fut in list(inflight):
            if fut.cancelled() or not fut.done():
                continue
            exc = fut.exception()
            if not isinstance(exc, BrokenProcessPool):
                job = inflight.pop(fut)
                yield (fut.result() if exc is None else
                       _failed_row(job[1], job[0].seed, job[2], _one_line(exc)))
        lost = sorted(inflight.values(), key=lambda j: j[1])
        dead = []
        for job in lost:
            deaths[job[1]] = deaths.get(job[1], 0) + 1
            if deaths[job[1]] >= WORKER_DEATHS:
                dead.append(job)
            else:
                suspects.append(job)
        ids = ", ".join(str(j[1]) for j in lost)
        again = len(lost) - len(dead)
        msg = (f"a worker process died while run{'s' if len(lost) != 1 else ''} {ids}"
               f" {'were' if len(lost) != 1 else 'was'} running" if lost else
               "a worker process died between runs; starting new workers")
        if again:
            them = ("it" if len(lost) == 1 else "them" if not dead else f"{again} of them")
            msg += f"; running {them} again, one at a time"
        if dead:
            msg += (f"; run{'s' if len(dead) != 1 else ''} {', '.join(str(j[1]) for j in dead)}"
                    f" recorded as failed (in flight at {WORKER_DEATHS} deaths)")
        say(msg)
        for job in dead:
            yield _failed_row(job[1], job[0].seed, job[2],
                              f"its worker process died {WORKER_DEATHS} times while it ran, "
                              "the last time alone (killed, or crashed, e.g. out of memory)")


def _execute_dask(jobs: list, client, attempt=None) -> Iterator[dict]:
    from distributed import as_completed as dask_completed
    attempt = attempt or _attempt
    futures = {client.submit(attempt, *job, pure=False): job for job in jobs}
    try:
        for fut in dask_completed(list(futures)):
            job = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 -- KilledWorker, a lost scheduler...
                row = _failed_row(job[1], job[0].seed, job[2], _one_line(exc))
            yield row
    finally:
        client.cancel(list(futures))
