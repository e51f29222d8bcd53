"""``runs.csv``: the batch's crash-safe table of rows -- its header, its rows, its repair.

A header, then one row per run as it finishes, in finishing order: ``run``, ``seed``, the
drawn values, ``status``, ``reason``, ``wall_time_s``, ``claims_holding``
(:func:`base_columns`) and the per-run metrics of :func:`omms.analysis.metrics` flattened
as ``NAME_STAT`` (these come with the first completed run: if only failed runs came
before it, the table is rewritten with them, atomically, and the failed rows' metric
cells are empty). Each row is one complete ``\\n``-terminated line (a value's own line
breaks become spaces) written with one ``write``, then ``fsync``-ed, so that a kill
leaves whole rows (a row that meets a full disk is truncated away again):
:class:`Table`. :func:`read_table` reads the rows back.

Damage (:func:`parse_table`): any line without its newline (torn, by a kill or a full
disk), of another width than the header, whose ``run`` or ``seed`` is not an integer, or
repeating a run (rows interleaved by two writers of an older version). :func:`repair`
drops such rows, with a message saying how many, and the ``failed`` ones (they are run
again), gives a table of the version before ``reason`` existed the column, and rewrites
the table atomically (omms.io.atomic.write_atomic) if it changed.
"""
from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import re
from typing import Callable, Iterable, NamedTuple

import numpy as np

from ..config import ConfigError
from ..io.atomic import write_all, write_atomic
from ..model.kinds import RunStatus

__all__ = ["ParsedTable", "Table", "base_columns", "parse_table", "cell_value", "read_table",
           "repair"]

_INT = re.compile(r"^-?\d+$")


class ParsedTable(NamedTuple):
    """A ``runs.csv``'s text read: its header (None: none that reads), its whole rows as
    cells, and how many lines were damaged."""

    header: list[str] | None
    rows: list[list[str]]
    damaged: int


def base_columns(vary_columns: Iterable[str] = ()) -> list[str]:
    """The columns every row has, failed ones included; a run's metrics follow them.
    ``vary_columns``: the drawn values' (omms.batch.vary.VarySpec.column)."""
    return ["run", "seed", *vary_columns, "status", "reason", "wall_time_s", "claims_holding"]


def _merge(header: list[str], keys: Iterable[str]) -> list[str]:
    return list(header) + [k for k in keys if k not in header]


def _cells(line: str) -> list[str] | None:
    try:
        return next(csv.reader([line], strict=True))
    except (csv.Error, StopIteration):
        return None


def parse_table(text: str) -> ParsedTable:
    """The header, whole rows and damaged lines of a ``runs.csv``'s text (module
    docstring)."""
    lines = text.split("\n")
    torn = lines.pop()                    # "" when the text ends with a whole line
    damaged = 1 if torn.strip() else 0
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    header = _cells(lines[0]) if lines else None
    if header is None or "run" not in header or "seed" not in header:
        return ParsedTable(None, [], damaged + sum(1 for ln in lines if ln.strip()))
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
    return ParsedTable(header, rows, damaged)


def cell_value(v: str):
    """A cell as read back: an int where it is written as one, a float where it parses,
    else the text."""
    try:
        f = float(v)
    except ValueError:
        return v
    return int(f) if f.is_integer() and "." not in v and "e" not in v.lower() else f


def read_table(path: str) -> list[dict]:
    """Rows of a ``runs.csv`` (numbers as floats where they parse; damaged rows left out)."""
    if not os.path.exists(path):
        return []
    with open(path, encoding="utf-8", errors="replace", newline="") as fh:
        header, rows, _ = parse_table(fh.read())
    return [{k: cell_value(v) for k, v in zip(header, r)} for r in rows]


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


def _text(header: list[str], rows: Iterable[list]) -> bytes:
    return _line(header) + b"".join(_line(r) for r in rows)


class Table:
    """``runs.csv`` opened for appending whole rows (the folder's lock is held).

    ``header`` is the table's (None: no table yet, written with the first row); ``base``
    the columns every row has (:func:`base_columns`). The metric columns come with the
    first run that has them: a row with columns the header lacks (a run that completed
    after only failed ones) rewrites the table with them, atomically.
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
        """Write ``row`` as one whole line (OSError if it cannot be; the table is then as
        it was, or has a torn last line that the next resume drops)."""
        if self.header is None:
            self.header = _merge(self.base, row)
            self._append(_line(self.header))
        elif any(k not in self.header for k in row):
            self._widen(_merge(self.header, row))
        self._append(_line(row.get(k, "") for k in self.header))

    def _widen(self, header: list[str]) -> None:
        with open(self.path, "rb") as fh:
            old, rows, _ = parse_table(fh.read().decode("utf-8", errors="replace"))
        rows = [[dict(zip(old, r)).get(k, "") for k in header] for r in rows]
        write_atomic(self.path, _text(header, rows))
        os.close(self.fd)                 # the old file's: append to the new one
        self.fd = self._open()
        self.header = header

    def close(self) -> None:
        os.close(self.fd)


def repair(path: str, base: list[str], say: Callable[[str], None]
           ) -> tuple[list[str] | None, list[list[str]]]:
    """``(header, rows as cells)`` of the runs done in ``path``, the table made clean.

    Drops damaged rows and ``failed`` ones (they are run again), gives a table of an
    older version this version's columns, and rewrites the table atomically if it
    changed; ``say`` is told what was dropped. ``header`` is None when there is no table
    yet. A table of other drawn values' columns is refused (ConfigError).
    """
    if not os.path.exists(path):
        return None, []
    with open(path, "rb") as fh:
        raw = fh.read()
    old, rows, damaged = parse_table(raw.decode("utf-8", errors="replace"))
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
        failed = sum(1 for r in rows if r[i_status] == RunStatus.FAILED)
        rows = [r for r in rows if r[i_status] != RunStatus.FAILED]
    if damaged:
        say(f"{path}: dropped {damaged} damaged row{'s' if damaged != 1 else ''} (torn, "
            "truncated or malformed); those runs are done again")
    if failed:
        say(f"{path}: {failed} failed run{'s' if failed != 1 else ''} tried again")
    if changed or failed:
        write_atomic(path, b"" if header is None else _text(header, rows))
    return header, rows
