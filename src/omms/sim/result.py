"""The result of a closed-loop run: its time series, read by column, and what it offers a
notebook (units, a data frame, Parquet, a plot, its metrics and claims).

:func:`omms.simulate` returns a :class:`SimulationResult`; :func:`omms.load_run` reads a run
folder back into one. Library code here never shows a figure.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..model.kinds import RunStatus
from ..config import ConfigError, install_hint
from ..kernels.records import COLUMN_UNITS, COLUMNS
from ..scenario import Scenario

__all__ = ["SimulationResult", "CSV_CHUNK_ROWS"]

_COL = {n: i for i, n in enumerate(COLUMNS)}
#: Rows of timeseries.csv formatted at a time by SimulationResult.to_csv (about 1.6 MB, 0.3 s).
CSV_CHUNK_ROWS = 2000


@dataclass
class SimulationResult:
    """Time series of one closed-loop run.

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario that produced it.
    data : (n, len(COLUMNS)) float array
        One row per control step; see :data:`COLUMNS`. Stored column by column
        (Fortran order), so that ``result["e1"]`` is contiguous.
    status : str
        ``"completed"`` or the reason the run stopped early.
    wall_time : float
        Seconds of wall-clock time the loop took.
    stop_time : float or None
        Simulated time (s) at which the run stopped early, None if it completed.
    stop_reason : str
        Why it stopped (the part of ``status`` after the time), "" if it completed.

    Notes
    -----
    In the manner of python-control's ``TimeResponseData``: ``result["e1"]`` is a column
    (a KeyError for an unknown name lists the columns), :attr:`units` their SI units,
    :meth:`to_pandas` a data frame indexed by ``t``, :meth:`plot` a figure,
    :meth:`metrics` and :meth:`claims` the run's analysis (omms.analysis);
    :func:`omms.load_run` reads a run folder back into this object.
    """

    scenario: Scenario
    data: np.ndarray
    status: str = RunStatus.COMPLETED.value
    wall_time: float = 0.0
    columns: tuple = field(default=COLUMNS)
    stop_time: float | None = None
    stop_reason: str = ""

    @property
    def completed(self) -> bool:
        return RunStatus.of(self.status) is RunStatus.COMPLETED

    @property
    def t(self) -> np.ndarray:
        """Sample times, s."""
        return self.data[:, 0]

    @property
    def units(self) -> dict[str, str]:
        """The SI unit of each column (omms.kernels.records.COLUMN_UNITS; "" for a count)."""
        return {c: COLUMN_UNITS[c] for c in self.columns}

    def __getitem__(self, name: str) -> np.ndarray:
        """Column ``name`` of the time series (SI units, :attr:`units`).

        Raises
        ------
        KeyError
            For a name that is not a column; the message says which columns exist.
        """
        try:
            return self.data[:, _COL[name]]
        except (KeyError, TypeError):
            raise KeyError(_no_column(name, self.columns)) from None

    def __repr__(self) -> str:
        # Short, as python-control's TimeResponseData: never the data (80 x 23,000 values).
        # (Defined here, so @dataclass keeps it instead of generating a repr of every field.)
        n = self.data.shape[0]
        dur = float(self.t[-1]) if n else 0.0
        state = self.status if self.stop_time is None else f"stopped at {self.stop_time:.3f} s"
        name = self.scenario.name
        name = name if len(name) <= 40 else name[:37] + "..."
        return (f"<SimulationResult {name!r}: {state[:60]}, {n} steps, {dur:g} s, "
                f"dt {self.scenario.sim.dt_control:g} s, plant {self.scenario.plant}>")

    def metrics(self) -> dict:
        """The run's metrics (omms.analysis.metrics): max and RMS of the errors after the
        transient, settling times, min det J... SI units."""
        from ..analysis import metrics
        return metrics(self)

    def claims(self) -> list[dict]:
        """The paper's claims measured on this run (omms.analysis.claims), one dict each."""
        from ..analysis import claims
        return claims(self)

    def to_pandas(self):
        """The time series as a ``pandas.DataFrame`` indexed by time.

        Returns
        -------
        pandas.DataFrame
            Index ``t`` (s), one float column per other signal (SI units), a copy of
            :attr:`data`. ``df.attrs["units"]`` maps every column (and ``t``) to its unit;
            ``df.attrs`` also holds ``scenario`` (its name), ``seed``, ``status``,
            ``stop_time`` (s or None) and ``dt_control`` (s).

        Raises
        ------
        ImportError
            Without pandas (omms's ``data`` extra: omms.config.install_hint).
        """
        pd = _optional("pandas", "SimulationResult.to_pandas")
        cols = list(self.columns)
        it = cols.index("t")
        index = pd.Index(self.data[:, it].copy(), name="t")
        keep = [i for i in range(len(cols)) if i != it]
        df = pd.DataFrame(self.data[:, keep], index=index, columns=[cols[i] for i in keep],
                          copy=True)
        df.attrs.update(self._identity())
        df.attrs["units"] = self.units
        return df

    def _identity(self) -> dict:
        return {"scenario": self.scenario.name, "seed": self.scenario.seed,
                "status": self.status, "stop_time": self.stop_time,
                "dt_control": self.scenario.sim.dt_control}

    def to_parquet(self, path) -> None:
        """Write the time series as a Parquet file (pyarrow), columns as in timeseries.csv.

        Each field's metadata holds its unit (``{"unit": "m"}``); the file's metadata key
        ``omms`` holds JSON with the scenario's name, seed, status, stop time (s) and
        reason, control period (s), omms's version and ``scenario_id`` (the hash of the
        resolved scenario, omms.scenario.scenario_id: omms.load_run knows a stale file by
        it). Float64 throughout: the values are the in-memory ones bit for bit.

        Raises
        ------
        ImportError
            Without pyarrow (omms's ``data`` extra).
        """
        import json
        from .._version import __version__
        from ..scenario import scenario_id
        pa = _optional("pyarrow", "SimulationResult.to_parquet")
        pq = _optional("pyarrow.parquet", "SimulationResult.to_parquet")
        units = self.units
        schema = pa.schema([pa.field(c, pa.float64(), metadata={"unit": units[c]})
                            for c in self.columns],
                           metadata={"omms": json.dumps({**self._identity(),
                                                         "stop_reason": self.stop_reason,
                                                         "scenario_id": scenario_id(
                                                             self.scenario),
                                                         "omms_version": __version__})})
        arrays = [pa.array(np.ascontiguousarray(self.data[:, i]), type=pa.float64())
                  for i in range(len(self.columns))]
        pq.write_table(pa.Table.from_arrays(arrays, schema=schema), path)

    def plot(self, signals, window: tuple[float, float] | None = None, ax=None):
        """Plot columns against time: one panel per unit.

        Parameters
        ----------
        signals : str or sequence of str
            Column names (:attr:`columns`).
        window : (t0, t1), optional
            The time span shown, s (default: the whole run).
        ax : matplotlib Axes or sequence of Axes, optional
            Where to draw, one Axes per unit in order of first appearance; by default a
            new Figure (Agg canvas; no pyplot).

        Returns
        -------
        matplotlib.figure.Figure

        Notes
        -----
        Display units follow omms's figures (omms.figures.plotting): a panel of position errors
        (``e1, e2, e4, e5`` and their ``_meas``) is in mm, one of angle errors or joint
        angles (``e3, e6``, ``theta1..3``) in deg; any other panel in SI units.
        """
        names = (signals,) if isinstance(signals, str) else tuple(signals)
        if not names:
            raise ConfigError("signals", "name at least one column")
        idx = []
        for name in names:
            self[name]                                   # the KeyError of an unknown name
            idx.append(_COL[name])
        groups: dict[str, list[str]] = {}
        for name in names:
            groups.setdefault(COLUMN_UNITS[name], []).append(name)
        t = self.t
        sel = slice(None)
        if window is not None:
            try:
                t0, t1 = (float(w) for w in window)
            except (TypeError, ValueError):
                raise ConfigError("window", f"expected (t0, t1) in s, got {window!r}") from None
            if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
                raise ConfigError("window", f"expected finite t0 < t1 in s, got {window!r}")
            # One sample either side, so that the lines reach the window's edges.
            k0 = max(0, int(np.searchsorted(t, t0, "left")) - 1)
            k1 = int(np.searchsorted(t, t1, "right")) + 1
            sel = slice(k0, k1)
        if ax is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
            fig = Figure(figsize=(8.0, 1.0 + 2.2 * len(groups)), layout="constrained")
            FigureCanvasAgg(fig)
            axes = list(fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0])
            fig.suptitle(f"scenario '{self.scenario.name}'")
        else:
            axes = [ax] if not isinstance(ax, (list, tuple, np.ndarray)) else list(np.ravel(ax))
            if len(axes) != len(groups):
                raise ConfigError("ax", f"needs {len(groups)} Axes, one per unit "
                                  f"({', '.join(u or '1' for u in groups)}), got {len(axes)}")
            fig = axes[0].figure
        for a, (unit, cols) in zip(axes, groups.items()):
            scale, shown = _display_unit(unit, cols)
            for c in cols:
                a.plot(t[sel], self[c][sel] * scale, lw=0.8, label=c)
            a.set_ylabel(f"[{shown}]" if shown else "[1]")
            a.grid(True, alpha=0.3)
            a.legend(loc="upper right", fontsize="small")
            if window is not None:
                a.set_xlim(t0, t1)
        axes[-1].set_xlabel("t [s]")
        return fig

    def to_csv(self, path, progress: Callable[[float], None] | None = None) -> None:
        """Write the time series as CSV with a header row (full float precision), in pieces
        of :data:`CSV_CHUNK_ROWS` rows, calling ``progress(fraction)`` before the first and
        after each (a full-length run's CSV takes minutes)."""
        n = self.data.shape[0]
        if progress is not None:
            progress(0.0)
        with open(path, "w") as fh:
            fh.write(",".join(self.columns) + "\n")
            for k in range(0, n, CSV_CHUNK_ROWS):
                np.savetxt(fh, self.data[k:k + CSV_CHUNK_ROWS], delimiter=",", fmt="%.17g")
                if progress is not None:
                    progress(min(1.0, (k + CSV_CHUNK_ROWS) / n))
        if progress is not None and n == 0:
            progress(1.0)


#: Columns omms's figures show in mm and in deg (omms.figures.plotting's header).
_MM_COLUMNS = frozenset(f"e{i}{m}" for i in (1, 2, 4, 5) for m in ("", "_meas"))
_DEG_COLUMNS = frozenset({f"e{i}{m}" for i in (3, 6) for m in ("", "_meas")}
                         | {f"theta{i}" for i in (1, 2, 3)})


def _display_unit(unit: str, cols) -> tuple[float, str]:
    """(scale, unit shown) of a plot panel of ``cols`` in SI ``unit``: mm or deg when every
    column is one omms shows so, else SI."""
    if unit == "m" and all(c in _MM_COLUMNS for c in cols):
        return 1e3, "mm"
    if unit == "rad" and all(c in _DEG_COLUMNS for c in cols):
        return 180.0 / math.pi, "deg"
    return 1.0, unit


def _no_column(name, columns) -> str:
    """The KeyError message of an unknown column: close names, and the columns in brief."""
    import difflib
    close = []
    if isinstance(name, str):
        close = [c for c in columns if c.lower() == name.lower()]     # "E1" for "e1"
        close += [c for c in difflib.get_close_matches(name, columns, n=3) if c not in close]
        close = close[:3]
    hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
    head = ", ".join(columns[:10])
    return (f"no column {name!r}{hint}. Columns: {head}, ..., {columns[-1]} "
            f"({len(columns)} columns; see result.columns)")


def _optional(module: str, what: str):
    """Import an optional dependency of the ``data`` extra, or say how to install it."""
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError:
        top = module.split(".")[0]
        raise ImportError(f"{what} needs {top}: {install_hint('data')}") from None
