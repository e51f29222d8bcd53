"""One self-contained HTML report of a run, a batch, a comparison, a tuning study or
several runs.

``omms report RUN_DIR [RUN_DIR...] [--out FILE]`` (and ``--html`` on ``run``,
``compare``, ``batch`` and ``tune``) calls :func:`write_report`. The file works offline: the
plotting library (plotly.js, from the ``plotly`` Python package) is embedded in the
page, nothing is fetched from a network, and no LaTeX (MathJax) is used.

What a page holds, by the kind of folder:

run (``omms run``)
    the scenario (name, seed, status, the resolved TOML), the claims table, the
    metrics, the Section 5.2 table of a twin run, and interactive (zoomable) plots of
    the signals of every Section 5.1 figure (Figs. 10-27), the top view (Figs. 28-29),
    and, where the run has them, measured against true errors and the controller's
    disturbance estimates against the true ones.
several runs
    the runs side by side (status, claims) and the same signals overlaid, one panel
    per channel, one colour per run.
batch (``omms batch``: ``runs.csv``)
    the counts per status, the distribution of each metric over the completed runs
    (median, p10, p90, worst and a histogram) and the runs worst first, with their drawn
    parameters; each metric's worst run links to its row.
comparison (``omms compare``: ``comparison.json``)
    the comparison table and bar charts of its metrics (log scale, so that a small
    error shows beside a large one). ``omms compare`` keeps no time series; the page
    says so, and overlays the runs' signals only if run folders sit inside it.
tuning study (``omms tune``: ``tune.toml`` and ``trials.csv``)
    the study (scenario, search space, sampler, seeds, objective, trial counts, runs/s),
    the optimisation history (objective per trial, best so far, the line at 1 below
    which every bound held; failed trials apart), the objective against each searched
    parameter, the parameters' importance, the held-out validation (tuned and untuned)
    and the trials best first. A missing ``validation.json`` or ``summary.json``, or a
    skipped importance, is said on the page.

Units: SI, except the position errors (mm) and the angle errors and joint angles (deg),
as omms.figures.plotting's figures. Long signals are reduced per bin to their min and max
(:func:`omms.figures.plotting.envelope`), drawn as two curves with a band between them, so
that chattering keeps its full range on screen; a full-length paper run (23,138 steps x
80 columns) gives a file of about 7 MB, most of it plotly.js (4.8 MB).
"""
from __future__ import annotations

import base64
import csv
import dataclasses
import datetime
import functools
import html
import json
import math
import os
import tomllib
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..io.atomic import write_atomic
from ..config import ConfigError

__all__ = ["write_report", "folder_kind", "read_run", "RunData", "PLOTS", "MAX_POINTS",
           "POINT_BUDGET", "FIELD"]

#: The field a bad folder is reported under: ``omms: error: RUN_DIR: reason``.
FIELD = "RUN_DIR"
#: Most points per trace of a single run (min and max curves together: 2,000 bins).
MAX_POINTS = 4000
#: Fewest points per trace, however many runs are overlaid.
MIN_POINTS = 400
#: Points (x, y pairs) of all traces of a page together: about 3.4 MB as base64
#: float32, which keeps a page under ~10 MB with plotly.js (4.8 MB).
POINT_BUDGET = 320_000

_MM = 1e3
_DEG = 180.0 / math.pi
#: Trace colours (matplotlib's tab10, as omms's PNG figures).
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")


# ----------------------------------------------------------------------------- reading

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


def _read_text(path: str) -> str | None:
    if not os.path.exists(path):
        return None
    with open(path, encoding="utf-8", errors="replace") as fh:
        return fh.read()


def _read_json(path: str):
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError) as exc:
        raise ConfigError(FIELD, f"{path} does not read as JSON ({exc})") from None


def read_run(folder: str) -> RunData:
    """Read a run folder (the only place the report reads one): omms.load_run for the
    time series and scenario, ``summary.json`` for the claims and metrics. Raises
    ConfigError(RUN_DIR) for a folder that is not a finished run's."""
    from ..io.runio import load_run
    result = load_run(folder)
    return RunData(folder, result.scenario.name, result,
                   _read_json(os.path.join(folder, "summary.json")),
                   _read_text(os.path.join(folder, "scenario.toml")) or "",
                   _read_text(os.path.join(folder, "experiment.md")))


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
            man = _read_json(os.path.join(folder, "manifest.json"))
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


# ----------------------------------------------------------------------------- plots

@dataclass(frozen=True)
class Signal:
    """One column of the time series as plotted: ``column`` (SI) times ``scale``, in its
    panel's unit (``scale`` 1e3 for m -> mm, 180/pi for rad -> deg)."""

    column: str
    label: str
    scale: float = 1.0


@dataclass(frozen=True)
class Panel:
    """One y axis: its signals and unit; ``refs(scenario)`` gives ``[(value in display
    units, label)]`` dashed reference lines."""

    signals: tuple[Signal, ...]
    unit: str
    refs: Callable | None = None


@dataclass(frozen=True)
class Plot:
    """One interactive figure: stacked panels sharing the time axis; ``window`` (s)
    keeps the first ``window`` s of the run (all of it for None)."""

    key: str
    title: str
    panels: tuple[Panel, ...]
    window: float | None = None
    when: Callable | None = None       # ``when(result)``: whether the run has these signals
    colours_per_panel: bool = False    # each panel's colours from the first (true/estimate)


def _sub(sym: str, i) -> str:
    return f"{sym}<sub>{i}</sub>"


def _three(col: str, sym: str, unit: str, scale: float = 1.0, refs=None) -> Panel:
    return Panel(tuple(Signal(f"{col}{i}", _sub(sym, i), scale) for i in (1, 2, 3)), unit, refs)


def _errors(i: int, j: int, k: int) -> tuple[Panel, Panel]:
    return (Panel((Signal(f"e{i}", _sub("e", i), _MM), Signal(f"e{j}", _sub("e", j), _MM)), "mm"),
            Panel((Signal(f"e{k}", _sub("e", k), _DEG),), "deg"))


def _theta_d(scen) -> list[tuple[float, str]]:
    return [(float(v), f"θ<sub>{i + 1}d</sub> = {v:g}°")
            for i, v in enumerate(scen.controller.gains.theta_d_deg)]


def _path_speed(scen) -> list[tuple[float, str]]:
    return [(scen.path.speed, f"v<sub>R</sub> = {scen.path.speed:g} m/s")]


def _differs(a: str, b: str):
    """``when``: column ``a`` differs from ``b`` somewhere (sensors that are not ideal)."""
    def when(result) -> bool:
        x, y = result[a], result[b]
        ok = np.isfinite(x) & np.isfinite(y)
        return bool(ok.any() and np.any(x[ok] != y[ok]))
    return when


def _estimates(result) -> bool:
    """``when``: the controller used disturbance estimates that are not the true values
    (an observer, or none at all)."""
    for i in (1, 2, 3):
        x, y = result[f"fd_hat{i}"], result[f"fd{i}"]
        ok = np.isfinite(x) & np.isfinite(y)
        if ok.any() and np.any(x[ok] != y[ok]):
            return True
    return False


def _theta_error(result, i: int) -> np.ndarray:
    return result[f"theta{i}"] - math.radians(result.scenario.controller.gains.theta_d_deg[i - 1])


def _against(true: str, other: str, label: str, unit: str, scale: float = 1.0,
             what: str = "estimate") -> Panel:
    """One panel: a true signal and the controller's view of it."""
    return Panel((Signal(true, f"{label} true", scale), Signal(other, f"{label} {what}", scale)),
                 unit)


def _measured(i: int) -> Panel:
    """e_i as the robot's sensors report it against the true e_i (mm or deg)."""
    scale, unit = (_DEG, "deg") if i in (3, 6) else (_MM, "mm")
    return _against(f"e{i}", f"e{i}_meas", _sub("e", i), unit, scale, "measured")


def _sensed(*idx: int):
    """``when``: some of the errors ``e_i`` differ from what the sensors report."""
    return lambda result: any(_differs(f"e{i}", f"e{i}_meas")(result) for i in idx)


_EO, _EP = _errors(1, 2, 3), _errors(4, 5, 6)
_EV = (Panel(tuple(Signal(f"ev{i}", f"e<sub>v{i}</sub>") for i in (1, 2, 3)), "rad/s"),)
_SV = (Panel(tuple(Signal(f"Sv{i}", f"S<sub>v{i}</sub>") for i in (1, 2, 3)), "rad/s"),)
#: Columns computed from others: theta_i - theta_id (rad).
DERIVED = {f"dtheta_err{i}": (lambda r, i=i: _theta_error(r, i)) for i in (1, 2, 3)}

#: The interactive figures of a run, in the paper's order (Figs. 10-27), then the ones a
#: run with sensors or an observer adds. The top view (Figs. 28-29) is drawn apart.
PLOTS: tuple[Plot, ...] = (
    Plot("fig10-12", "Figs. 10-12: friction disturbance f<sub>d</sub>", (
        Panel((Signal("fd1", _sub("f", "d1")), Signal("fd2", _sub("f", "d2"))), "N"),
        Panel((Signal("fd3", _sub("f", "d3")),), "N m"))),
    Plot("fig13", "Fig. 13: joint torques τ", (_three("tau", "τ", "N m"),)),
    Plot("fig14", "Fig. 14: arm control input μ", (_three("mu", "μ", "rad/s²"),)),
    Plot("fig15", "Fig. 15: wheel voltages u", (_three("u", "u", "V"),)),
    Plot("fig16", "Fig. 16: platform control input η", (
        Panel((Signal("eta1", _sub("η", 1)), Signal("eta2", _sub("η", 2))), "m/s²"),
        Panel((Signal("eta3", _sub("η", 3)),), "rad/s²"))),
    Plot("fig17", "Fig. 17: tracking error e<sub>o</sub> (first 10 s)", _EO, 10.0),
    Plot("fig18", "Fig. 18: tracking error e<sub>o</sub>", _EO),
    Plot("fig19", "Fig. 19: integral sliding surface S<sub>v</sub> (first 10 s)", _SV, 10.0),
    Plot("fig20", "Fig. 20: angular-velocity error e<sub>v</sub> (first 10 s)", _EV, 10.0),
    Plot("fig21", "Fig. 21: angular-velocity error e<sub>v</sub>", _EV),
    Plot("fig22", "Fig. 22: sliding surface S (first 2 s)", (
        Panel((Signal("S4", _sub("S", 4)), Signal("S5", _sub("S", 5))), "m/s"),
        Panel((Signal("S6", _sub("S", 6)),), "rad/s")), 2.0),
    Plot("fig23", "Fig. 23: posture error e (first 20 s)", _EP, 20.0),
    Plot("fig24", "Fig. 24: posture error e", _EP),
    Plot("fig25", "Fig. 25: joint angles θ, and θ − θ<sub>d</sub>", (
        _three("theta", "θ", "deg", _DEG, _theta_d),
        Panel(tuple(Signal(f"dtheta_err{i}", f"θ<sub>{i}</sub> − θ<sub>{i}d</sub>", _DEG)
                    for i in (1, 2, 3)), "deg"))),
    Plot("fig26", "Fig. 26: wheel angular speeds ω", (_three("w", "ω", "rad/s"),)),
    Plot("fig27", "Fig. 27: end-effector speed v<sub>E</sub>",
         (Panel((Signal("vE", _sub("v", "E")),), "m/s", _path_speed),)),
    Plot("meas_eo", "Sensors: tracking error e<sub>o</sub>, measured against true",
         tuple(_measured(i) for i in (1, 2, 3)), when=_sensed(1, 2, 3), colours_per_panel=True),
    Plot("meas_e", "Sensors: posture error e, measured against true",
         tuple(_measured(i) for i in (4, 5, 6)), when=_sensed(4, 5, 6), colours_per_panel=True),
    Plot("observer", "Disturbance: the controller's estimate against the true value",
         (_against("fd1", "fd_hat1", "f<sub>d1</sub>", "N"),
          _against("fd2", "fd_hat2", "f<sub>d2</sub>", "N"),
          _against("fd3", "fd_hat3", "f<sub>d3</sub>", "N m"))
         + tuple(_against(f"taud{i}", f"taud_hat{i}", f"τ<sub>{i}d</sub>", "N m")
                 for i in (1, 2, 3)), when=_estimates, colours_per_panel=True),
)


@functools.lru_cache(maxsize=1)
def _typed_arrays() -> bool:
    """Whether the embedded plotly.js reads base64 typed arrays (``{dtype, bdata}``:
    plotly.js 2.28, shipped from plotly 5.19 on)."""
    from plotly.offline import get_plotlyjs_version
    try:
        return tuple(int(p) for p in get_plotlyjs_version().split(".")[:2]) >= (2, 28)
    except ValueError:                 # pragma: no cover - an unusual version string
        return False


def _typed(x):
    """A plotly.js typed array (base64 little-endian float32): 5.3 characters a value
    against ~10 as JSON text; float32 keeps 7 digits, more than a screen shows. A list
    (NaN as null: a gap) for an older plotly.js."""
    a = np.asarray(x, "<f4")
    if not _typed_arrays():
        return [float(v) if math.isfinite(v) else None for v in a.tolist()]
    return {"dtype": "f4", "bdata": base64.b64encode(a.tobytes()).decode()}


def _column(result, name: str) -> np.ndarray | None:
    if name in DERIVED:
        return DERIVED[name](result)
    return result[name] if name in result.columns else None


def _rows(t: np.ndarray, window: float | None) -> slice:
    if window is None or t.size == 0:
        return slice(None)
    return slice(0, max(1, int(np.searchsorted(t, t[0] + window, side="right"))))


def _envelope_traces(t, y, name: str, colour: str, points: int, group: str,
                     axis: int, legend: bool) -> list[dict]:
    """One signal as plotly traces: the samples themselves when few, else the per-bin
    min and max curves with a light band between them (omms.figures.plotting.envelope)."""
    from ..figures.plotting import envelope
    t_lo, y_lo, t_hi, y_hi = envelope(t, y, points)
    ax = {"xaxis": "x" if axis == 1 else f"x{axis}", "yaxis": "y" if axis == 1 else f"y{axis}"}
    line = {"type": "scatter", "mode": "lines", "name": name, "legendgroup": group,
            "showlegend": legend, "line": {"color": colour, "width": 1.2}, **ax}
    if y_lo is y:
        return [dict(line, x=_typed(t), y=_typed(y))]
    lo = dict(line, x=_typed(t_lo), y=_typed(y_lo), hovertemplate="%{y:.4g} (bin min)")
    hi = dict(line, x=_typed(t_hi), y=_typed(y_hi), showlegend=False, fill="tonexty",
              fillcolor=colour + "4d", hovertemplate="%{y:.4g} (bin max)")
    return [lo, hi]


def _stack_layout(title: str, units: list[str], xtitle: str = "t [s]") -> dict:
    """Layout of ``len(units)`` panels stacked on one shared x axis."""
    n = len(units)
    gap = 0.05 if n > 1 else 0.0
    h = (1.0 - gap * (n - 1)) / n
    lay = {"title": {"text": title, "x": 0.01, "font": {"size": 15}}, "height": 110 + 230 * n,
           "margin": {"l": 70, "r": 20, "t": 50, "b": 45}, "hovermode": "x",
           "legend": {"orientation": "h", "x": 1.0, "xanchor": "right", "y": 1.0,
                      "yanchor": "bottom"},
           "plot_bgcolor": "#fafafa"}
    for k, unit in enumerate(units, start=1):
        top = 1.0 - (k - 1) * (h + gap)
        sx = "" if k == 1 else str(k)
        lay[f"yaxis{sx}"] = {"domain": [max(0.0, top - h), top], "title": {"text": unit},
                             "anchor": f"x{sx}", "zeroline": True, "gridcolor": "#ddd"}
        lay[f"xaxis{sx}"] = {"anchor": f"y{sx}", "showticklabels": k == n, "gridcolor": "#ddd",
                             **({} if k == 1 else {"matches": "x"}),
                             **({"title": {"text": xtitle}} if k == n else {})}
    return lay


def _ref_shapes(panel: Panel, scen, axis: int, colours) -> tuple[list, list]:
    """Dashed horizontal reference lines (and invisible traces naming them)."""
    if panel.refs is None:
        return [], []
    refs = panel.refs(scen)
    sx = "" if axis == 1 else str(axis)
    shapes, names = [], []
    for k, (value, label) in enumerate(refs):
        c = "#000000" if len(refs) == 1 else colours[k % len(colours)]
        shapes.append({"type": "line", "xref": f"x{sx} domain", "yref": f"y{sx}", "x0": 0,
                       "x1": 1, "y0": value, "y1": value,
                       "line": {"color": c, "dash": "dash", "width": 1}})
        names.append({"type": "scatter", "mode": "lines", "x": [None], "y": [None],
                      "name": label, "line": {"color": c, "dash": "dash", "width": 1},
                      "xaxis": f"x{sx}", "yaxis": f"y{sx}", "hoverinfo": "skip"})
    return shapes, names


def _segment_shapes(scen, t_end: float, axes: int) -> list[dict]:
    """Dotted vertical lines where R passes from one path segment to the next."""
    try:
        times = scen.path_model.junctions[1:-1] / scen.path.speed
    except (AttributeError, ZeroDivisionError):
        return []
    out = []
    for k in range(1, axes + 1):
        sx = "" if k == 1 else str(k)
        out += [{"type": "line", "xref": f"x{sx}", "yref": f"y{sx} domain", "x0": float(tj),
                 "x1": float(tj), "y0": 0, "y1": 1,
                 "line": {"color": "#888", "dash": "dot", "width": 1}} for tj in times
                if tj <= t_end]
    return out


def _run_plot(plot: Plot, result, points: int) -> dict | None:
    """A :class:`Plot` of one run as ``{id, data, layout}``, None if it has no signal."""
    rows = _rows(result.t, plot.window)
    t = result.t[rows]
    data, shapes, units = [], [], []
    k = 0                                  # one colour per signal across the panels
    for panel in plot.panels:
        axis = len(units) + 1
        traces = []
        k = 0 if plot.colours_per_panel else k
        for sig in panel.signals:
            y = _column(result, sig.column)
            if y is None or not np.isfinite(y[rows]).any():
                continue                   # not logged by this law, or an older folder
            traces += _envelope_traces(t, y[rows] * sig.scale, sig.label,
                                       COLOURS[k % len(COLOURS)], points, sig.column, axis,
                                       True)
            k += 1
        if not traces:
            continue
        units.append(panel.unit)
        s, names = _ref_shapes(panel, result.scenario, axis, COLOURS)
        data += traces + names
        shapes += s
    if not data:
        return None
    lay = _stack_layout(plot.title + _window_note(t, plot.window), units)
    if plot.key == "fig26":
        shapes += _segment_shapes(result.scenario, float(t[-1]), len(units))
    lay["shapes"] = shapes
    return {"id": f"plot-{plot.key}", "data": data, "layout": lay}


def _window_note(t: np.ndarray, window: float | None) -> str:
    if window is None or t.size == 0:
        return ""
    span = float(t[-1] - t[0])
    return f" (the run is {span:g} s long)" if span + 1e-9 < window else ""


def _overlay_plot(plot: Plot, runs: list[RunData], points: int) -> dict | None:
    """A :class:`Plot` of several runs: one panel per signal, one colour per run."""
    data, units = [], []
    legend_done = set()
    for panel in plot.panels:
        for sig in panel.signals:
            axis = len(units) + 1
            traces = []
            for j, run in enumerate(runs):
                res = run.result
                rows = _rows(res.t, plot.window)
                y = _column(res, sig.column)
                if y is None or not np.isfinite(y[rows]).any():
                    continue
                traces += _envelope_traces(res.t[rows], y[rows] * sig.scale, run.label,
                                           COLOURS[j % len(COLOURS)], points, f"run{j}", axis,
                                           j not in legend_done)
                legend_done.add(j)
            if traces:
                data += traces
                units.append(f"{sig.label} [{panel.unit}]")
    if not data:
        return None
    lay = _stack_layout(plot.title, units)
    lay["height"] = 110 + 170 * len(units)     # shorter panels: one per channel
    return {"id": f"plot-{plot.key}", "data": data, "layout": lay}


def _decimated(x: np.ndarray, points: int) -> np.ndarray:
    """Every k-th sample and the last: a smooth position trace needs no envelope."""
    step = max(1, -(-x.size // points))
    return np.append(x[::step], x[-1]) if x.size else x


def _robots(run: RunData, n: int, colour: str, tag: str, group: str) -> list[dict]:
    """The platform (triangle of wheel centres) and the arm (C, joints, E) at ``n``
    instants evenly spread over the run, as two traces (omms.figures.plotting.robot_outline)."""
    from ..figures.plotting import robot_outline
    r = run.result
    pl, am = r.scenario.robot.platform, r.scenario.robot.arm
    px, py, ax, ay = [], [], [], []
    for k in np.unique(np.linspace(0, r.t.size - 1, n).round().astype(int)):
        tri, _wheels, arm = robot_outline(r["X_C"][k], r["Y_C"][k], r["Phi_C"][k],
                                          [r[f"theta{i}"][k] for i in (1, 2, 3)],
                                          pl.L, pl.r, (am.L1, am.L2, am.L3))
        px += [*tri[:, 0], tri[0, 0], None]
        py += [*tri[:, 1], tri[0, 1], None]
        ax += [*arm[:, 0], None]
        ay += [*arm[:, 1], None]
    common = {"type": "scatter", "legendgroup": group, "hoverinfo": "skip"}
    return [dict(common, mode="lines", name=tag + "platform", x=px, y=py, fill="toself",
                 fillcolor="rgba(150,150,150,0.25)", line={"color": "#777", "width": 1}),
            dict(common, mode="lines+markers", name=tag + "arm", x=ax, y=ay,
                 line={"color": colour, "width": 1.5}, marker={"size": 4})]


def _top_view(runs: list[RunData], points: int) -> dict:
    """Figs. 28-29: the reference point R, the end-effector E and the platform centre C
    in the world frame (m), equal scales on both axes, and the robot at a few instants."""
    data, refs = [], []
    many = len(runs) > 1
    for j, run in enumerate(runs):
        r = run.result
        tag = f"{run.label}: " if many else ""
        group = f"run{j}" if many else None
        c_e, c_c = (COLOURS[j % len(COLOURS)],) * 2 if many else ("#d62728", "#1f77b4")
        t = _decimated(r.t, points)
        for name, label, colour, dash, width in (
                ("C", "platform centre C", c_c, "dot" if many else "solid", 1.6),
                ("E", "end-effector E", c_e, "solid", 2.5),
                ("R", "reference R", "#000000", "dash", 1.0)):
            if name == "R" and j > 0 and runs[0].result.scenario.path == r.scenario.path:
                continue                   # the same path once
            trace = {"type": "scatter", "mode": "lines", "name": tag + label,
                     "x": _typed(_decimated(r[f"X_{name}"], points)),
                     "y": _typed(_decimated(r[f"Y_{name}"], points)),
                     "customdata": _typed(t), "legendgroup": group or name,
                     "hovertemplate": f"{label}<br>t = %{{customdata:.2f}} s<br>"
                                      "X = %{x:.4f} m<br>Y = %{y:.4f} m<extra></extra>",
                     "line": {"color": colour, "dash": dash, "width": width}}
            (refs if name == "R" else data).append(trace)
        if not many:
            data += _robots(run, 8, "#9467bd", tag, "robot")
    data += refs                           # on top: E follows R closely
    lay = {"title": {"text": "Figs. 28-29: motion, top view (world frame)", "x": 0.01,
                     "font": {"size": 15}},
           "height": 640, "margin": {"l": 70, "r": 20, "t": 50, "b": 45},
           "xaxis": {"title": {"text": "X [m]"}, "gridcolor": "#ddd"},
           "yaxis": {"title": {"text": "Y [m]"}, "scaleanchor": "x", "scaleratio": 1,
                     "gridcolor": "#ddd"},
           "hovermode": "closest", "plot_bgcolor": "#fafafa"}
    return {"id": "plot-top-view", "data": data, "layout": lay}


def _count_signals(plots, n_runs: int) -> int:
    return max(1, sum(len(p.signals) for pl in plots for p in pl.panels) * n_runs)


def _points_per_trace(n_signals: int) -> int:
    """Points per trace that keep the page within :data:`POINT_BUDGET` (even: min/max)."""
    p = min(MAX_POINTS, max(MIN_POINTS, POINT_BUDGET // n_signals))
    return p - p % 2


# ----------------------------------------------------------------------------- html

def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _fmt(v, digits: int = 4) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "—" if not math.isfinite(v) else f"{v:.{digits}g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x, digits) for x in v)
    return str(v)


def _holds(v) -> str:
    if v is None:
        return '<td class="na">not assessed</td>'
    return '<td class="yes">yes</td>' if v else '<td class="no">no</td>'


def _table(head: list[str], rows: list[list[str]], cls: str = "") -> str:
    """An HTML table; cells are HTML already (escape text with :func:`_e`)."""
    out = [f'<table class="{cls}"><thead><tr>' + "".join(f"<th>{h}</th>" for h in head)
           + "</tr></thead><tbody>"]
    for r in rows:
        out.append("<tr>" + "".join(c if c.startswith("<td") else f"<td>{c}</td>" for c in r)
                   + "</tr>")
    return "\n".join(out) + "</tbody></table>"


def _claims_table(claims: list[dict]) -> str:
    expected = any("expected" in c for c in claims)
    head = ["id", "claim", "paper"] + (["expected"] if expected else []) + \
        ["measured", "unit", "holds", "how it is measured"]
    rows = []
    for c in claims:
        r = [f"<code>{_e(c.get('id', ''))}</code>", _e(c.get("text", "")), _e(_fmt(c.get("paper")))]
        if expected:
            r.append(_e(_fmt(c.get("expected"))))
        r += [_e(_fmt(c.get("measured"))), _e(c.get("unit", "")), _holds(c.get("holds")),
              _e(c.get("note", ""))]
        rows.append(r)
    assessed = [c for c in claims if c.get("holds") is not None]
    held = sum(1 for c in assessed if c["holds"])
    skipped = len(claims) - len(assessed)
    line = (f"<p>Claims holding: <b>{held}/{len(assessed)}</b> assessed"
            + (f" ({skipped} not assessed: the run cannot test them)" if skipped else "") + ".</p>")
    return line + _table(head, rows, "claims")


def _metric_unit(signal: str) -> tuple[float, str]:
    """Display scale and unit of a signal's metrics: mm for positions, deg for angles,
    else the column's SI unit."""
    if signal in ("e1", "e2", "e4", "e5"):
        return _MM, "mm"
    if signal in ("e3", "e6"):
        return _DEG, "deg"
    try:
        from ..kernels.records import COLUMN_UNITS
        return 1.0, COLUMN_UNITS.get(signal, "")
    except ImportError:                # pragma: no cover
        return 1.0, ""


def _metrics_table(metrics: dict) -> str:
    head = ["signal", "unit", "max after the transient", "RMS after the transient", "max",
            "settling time [s]"]
    rows, other = [], []
    for name, m in metrics.items():
        if not isinstance(m, dict):
            other.append(f"{_e(name)} = {_e(_fmt(m))}")
            continue
        s, unit = _metric_unit(name)
        scaled = [None if m.get(k) is None else m[k] * s
                  for k in ("max_after_transient", "rms_after_transient", "max")]
        rows.append([f"<code>{_e(name)}</code>", _e(unit)] + [_e(_fmt(v)) for v in scaled]
                    + [_e(_fmt(m.get("settling_time_s")))])
    return _table(head, rows, "metrics") + (f"<p>{'; '.join(other)}</p>" if other else "")


def _records_table(rows: list[dict]) -> str:
    """A list of flat records (the Section 5.2 table) as a table, keys as columns."""
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    body = []
    for r in rows:
        body.append([_holds(r.get(k)) if k.startswith("holds") else _e(_fmt(r.get(k)))
                     for k in keys])
    return _table([_e(k) for k in keys], body, "records")


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:0;color:#222;
background:#fff;line-height:1.4}
header{background:#23395d;color:#fff;padding:14px 24px}header h1{margin:0;font-size:1.4em}
header p{margin:4px 0 0;opacity:.85;font-size:.9em}
nav{padding:8px 24px;background:#eef1f6;font-size:.9em;position:sticky;top:0;z-index:10}
nav a{margin-right:14px;color:#23395d}
main{padding:8px 24px 40px;max-width:1400px}
h2{border-bottom:2px solid #23395d;padding-bottom:3px;margin-top:32px}
table{border-collapse:collapse;font-size:.85em;margin:8px 0}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#eef1f6}td.yes{background:#dff3df}td.no{background:#f8d7d7}
td.na{background:#eee;color:#666}
.plot{margin:14px 0;border:1px solid #ddd;min-height:200px;scroll-margin-top:50px}
section{scroll-margin-top:40px}
pre{background:#f6f6f6;padding:10px;overflow:auto;font-size:.8em;max-height:500px}
.note{background:#fff6d6;border-left:4px solid #e0b000;padding:6px 10px}
dl.kv{display:grid;grid-template-columns:max-content auto;gap:2px 14px}dl.kv dt{font-weight:600}
dl.kv dd{margin:0}code{font-size:.95em}
"""

# Renders every figure of the page's data block; a failure goes to the console (which
# the browser test reads) and into the figure's box. data-rendered counts the plots done.
_JS = """
(function(){
  var figs = JSON.parse(document.getElementById('omms-figures').textContent);
  var config = {responsive: true, displaylogo: false, scrollZoom: false};
  var done = 0;
  document.body.setAttribute('data-plots', String(figs.length));
  figs.forEach(function(f){
    var el = document.getElementById(f.id);
    Plotly.newPlot(el, f.data, f.layout, config).then(function(){
      done += 1;
      document.body.setAttribute('data-rendered', String(done));
    }, function(err){
      console.error('omms report: plot ' + f.id + ' failed: ' + err);
      el.textContent = 'this plot failed to render: ' + err;
    });
  });
})();
"""


def _plotly_js() -> str:
    try:
        from plotly.offline import get_plotlyjs
    except ImportError:                           # pragma: no cover - a main dependency
        raise ConfigError("report", "the HTML report needs plotly: pip install 'plotly>=5'") \
            from None
    return get_plotlyjs()


def _page(title: str, subtitle: str, sections: list[tuple[str, str, str]],
          figures: list[dict]) -> str:
    """The whole page: ``sections`` are ``(anchor, heading, html)``; ``figures`` the
    plotly figures their ``<div id=...>`` placeholders name."""
    nav = "".join(f'<a href="#{a}">{_e(h)}</a>' for a, h, _ in sections)
    body = "\n".join(f'<section id="{a}"><h2>{_e(h)}</h2>\n{s}\n</section>'
                     for a, h, s in sections)
    # "</" inside the JSON would end the script element: written as "<\\/".
    blob = json.dumps(figures, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    from .._version import __version__
    when = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">\n'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>{_e(title)}</title>\n<style>{_CSS}</style>\n"
            f'<script type="text/javascript">{_plotly_js()}</script>\n</head>\n<body>\n'
            f"<header><h1>{_e(title)}</h1><p>{_e(subtitle)} · omms {_e(__version__)} · "
            f"written {_e(when)}</p></header>\n<nav>{nav}</nav>\n<main>\n{body}\n</main>\n"
            f'<script type="application/json" id="omms-figures">{blob}</script>\n'
            f"<script>{_JS}</script>\n</body></html>\n")


def _divs(figs: list[dict]) -> str:
    return "\n".join(f'<div class="plot" id="{f["id"]}"></div>' for f in figs)


def _scenario_section(run: RunData) -> str:
    s, scen = run.summary, run.result.scenario
    items = [("name", scen.name), ("description", scen.description), ("seed", scen.seed),
             ("plant", scen.plant), ("status", s.get("status")),
             ("stopped at", None if s.get("stop_time_s") is None
              else f"{s['stop_time_s']:g} s: {s.get('stop_reason') or ''}"),
             ("simulated", f"{_fmt(s.get('duration_s'))} s in {s.get('steps')} steps of "
                           f"{_fmt(s.get('dt_control_s'))} s"),
             ("wall time", f"{_fmt(s.get('wall_time_s'))} s"),
             ("claims measured on", s.get("claims_of")),
             ("folder", os.path.abspath(run.folder))]
    kv = "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in items if v is not None)
    return (f'<dl class="kv">{kv}</dl><details><summary>the resolved scenario '
            f"(scenario.toml)</summary><pre>{_e(run.toml)}</pre></details>")


def _records(rows) -> bool:
    return isinstance(rows, list) and bool(rows) and all(isinstance(r, dict) for r in rows)


def _experiment_section(run: RunData) -> str | None:
    """Section 5.2: the twin against the analytic model (``experiment``, a twin run) and
    the paper's bounds on the errors as the sensors measure them and as they are
    (``section_5_2``, a run with sensors); None when the run has neither."""
    parts = []
    rows = run.summary.get("experiment")
    if _records(rows):
        parts.append("<p>The twin's errors and joint angles against the analytic model's "
                     "(max |twin − simulation|), beside the paper's experimental bounds.</p>"
                     + _records_table(rows))
    elif run.experiment_md:
        parts.append(f"<pre>{_e(run.experiment_md)}</pre>")
    rows = run.summary.get("section_5_2")
    if _records(rows):
        parts.append("<p>The paper's bounds against max |e| after the transient, as the "
                     "robot's own sensors report the errors (<code>e*_meas</code>: what the "
                     "paper's instruments could see) and as they truly are.</p>"
                     + _records_table(rows))
    return "\n".join(parts) or None


def _run_page(run: RunData) -> tuple[str, str, list, list]:
    res = run.result
    plots = [p for p in PLOTS if p.when is None or p.when(res)]
    points = _points_per_trace(_count_signals(plots, 1))
    figs = [f for f in (_run_plot(p, res, points) for p in plots) if f is not None]
    figs.append(_top_view([run], MAX_POINTS))
    sections = [("scenario", "Scenario", _scenario_section(run)),
                ("claims", "Claims", _claims_table(run.summary.get("claims", [])))]
    exp = _experiment_section(run)
    if exp is not None:
        sections.append(("section-5-2", "Section 5.2", exp))
    sections.append(("plots", "Signals", _plot_note(res, points) + _divs(figs)))
    sections.append(("metrics", "Metrics", _metrics_table(run.summary.get("metrics", {}))))
    sub = f"{run.summary.get('status')}; {os.path.abspath(run.folder)}"
    return f"omms run '{res.scenario.name}' (seed {res.scenario.seed})", sub, sections, figs


def _plot_note(res, points: int) -> str:
    n = res.t.size
    how = (f"each trace reduced to the min and max of {points // 2} bins (the band between "
           "them), so that a chattering signal keeps its range" if n > points else
           "every sample drawn")
    return (f"<p>{n} samples per signal; {how}. Drag to zoom, double-click to reset; click a "
            "legend entry to hide it. Errors in mm and deg, the rest in SI units. "
            "Dotted lines in Fig. 26: the path's segment junctions.</p>")


def _labels(runs: list[RunData]) -> list[RunData]:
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


def _runs_page(runs: list[RunData], extra: list | None = None) -> tuple[str, str, list, list]:
    runs = _labels(runs)
    plots = [p for p in PLOTS if p.when is None or all(p.when(r.result) for r in runs)]
    points = _points_per_trace(_count_signals(plots, len(runs)))
    figs = [f for f in (_overlay_plot(p, runs, points) for p in plots) if f is not None]
    figs.append(_top_view(runs, max(MIN_POINTS, MAX_POINTS // len(runs))))
    head = ["", "run", "folder", "seed", "status", "simulated [s]", "claims holding"]
    rows = []
    for j, r in enumerate(runs):
        cl = r.summary.get("claims", [])
        ass = [c for c in cl if c.get("holds") is not None]
        rows.append([f'<td style="background:{COLOURS[j % len(COLOURS)]}"></td>', _e(r.label),
                     _e(os.path.abspath(r.folder)), _e(r.result.scenario.seed),
                     _e(r.summary.get("status")), _e(_fmt(r.summary.get("duration_s"))),
                     _e(f"{sum(1 for c in ass if c['holds'])}/{len(ass)}")])
    sections = list(extra or []) + [("runs", "Runs", _table(head, rows))]
    ids = []
    for r in runs:
        ids += [c.get("id") for c in r.summary.get("claims", []) if c.get("id") not in ids]
    crow = []
    for cid in ids:
        cells = [f"<code>{_e(cid)}</code>"]
        text = ""
        for r in runs:
            c = next((c for c in r.summary.get("claims", []) if c.get("id") == cid), None)
            text = text or (c or {}).get("text", "")
            if c is None:
                cells.append('<td class="na">—</td>')
            else:
                cls = {None: "na", True: "yes", False: "no"}[c.get("holds")]
                cells.append(f'<td class="{cls}">{_e(_fmt(c.get("measured")))} '
                             f'{_e(c.get("unit", ""))}</td>')
        crow.append([cells[0], _e(text)] + cells[1:])
    sections.append(("claims", "Claims, measured (green: holds, red: not, grey: not assessed)",
                     _table(["id", "claim"] + [_e(r.label) for r in runs], crow)))
    sections.append(("plots", "Signals, overlaid",
                     _plot_note(runs[0].result, points) + _divs(figs)))
    for r in runs:
        exp = _experiment_section(r)
        if exp is not None:
            sections.append((f"s52-{runs.index(r)}", f"Section 5.2: {r.label}", exp))
    return (f"omms: {len(runs)} runs: " + ", ".join(r.label for r in runs),
            ", ".join(os.path.abspath(r.folder) for r in runs), sections, figs)


# ----------------------------------------------------------------------------- batch

def _batch_data(folder: str):
    """``(summary, rows, vary columns, batch.toml text)`` of a batch folder."""
    from ..batch import read_table
    from ..batch.summary import summarize_rows
    rows = read_table(os.path.join(folder, "runs.csv"))
    header = list(rows[0]) if rows else []
    toml = _read_text(os.path.join(folder, "batch.toml")) or ""
    try:
        rec = tomllib.loads(toml) if toml else {}
    except tomllib.TOMLDecodeError:
        rec = {}
    # The drawn values' columns sit between "seed" and "status" (omms.batch._base_columns).
    vary = header[header.index("seed") + 1:header.index("status")] \
        if "seed" in header and "status" in header else []
    summary = None
    if os.path.exists(os.path.join(folder, "summary.json")):
        summary = _read_json(os.path.join(folder, "summary.json"))
    if not isinstance(summary, dict) or "metrics" not in summary:
        base = header[:header.index("claims_holding") + 1] if "claims_holding" in header else header
        summary = summarize_rows(rows, base, rec.get("scenario", {}).get("name", "?"),
                                 int(rec.get("runs", len(rows))), vary)
    return summary, rows, vary, toml


def _metric_signal(col: str) -> tuple[str, str]:
    """``e1_max_after_transient`` -> ("e1", "max_after_transient"); ``e1_meas_max`` ->
    ("e1_meas", "max"): the longest column name the metric starts with."""
    from ..kernels.records import COLUMN_UNITS
    for name in sorted(COLUMN_UNITS, key=len, reverse=True):
        if col.startswith(name + "_"):
            return name, col[len(name) + 1:]
    return col, ""


def _metric_scale(col: str) -> tuple[float, str]:
    sig, stat = _metric_signal(col)
    if stat == "settling_time_s":
        return 1.0, "s"
    if col == "min_abs_detJ_m2":
        return 1.0, "m²"
    return _metric_unit(sig) if stat else (1.0, "")


def _histograms(summary: dict, rows: list[dict]) -> list[dict]:
    """One figure per signal: a histogram of each of its metrics over the completed runs,
    with the median (dashed) and the worst (red) marked."""
    done = [r for r in rows if r.get("status") == "completed"]
    groups: dict[str, list[str]] = {}
    for col in summary.get("metrics", {}):
        groups.setdefault(_metric_signal(col)[0], []).append(col)
    figs = []
    for sig, cols in groups.items():
        n = len(cols)
        data, shapes, lay = [], [], {}
        gap = 0.06
        w = (1.0 - gap * (n - 1)) / n
        for k, col in enumerate(cols, start=1):
            scale, unit = _metric_scale(col)
            vals = [float(r[col]) * scale for r in done
                    if isinstance(r.get(col), (int, float)) and math.isfinite(r[col])]
            sx = "" if k == 1 else str(k)
            stat = _metric_signal(col)[1] or col
            data.append({"type": "histogram", "x": vals, "name": stat, "showlegend": False,
                         "marker": {"color": COLOURS[0]}, "xaxis": f"x{sx}", "yaxis": f"y{sx}",
                         "hovertemplate": "%{x}: %{y} runs<extra></extra>"})
            st = summary["metrics"][col]
            for key, colour, dash in (("median", "#000", "dash"), ("worst", "#d62728", "solid")):
                if st.get(key) is not None:
                    v = st[key] * scale
                    shapes.append({"type": "line", "xref": f"x{sx}", "yref": f"y{sx} domain",
                                   "x0": v, "x1": v, "y0": 0, "y1": 1,
                                   "line": {"color": colour, "dash": dash, "width": 1.5}})
            lay[f"xaxis{sx}"] = {"domain": [(k - 1) * (w + gap), (k - 1) * (w + gap) + w],
                                 "anchor": f"y{sx}", "title": {"text": f"{stat} [{unit}]"
                                                               if unit else stat}}
            lay[f"yaxis{sx}"] = {"anchor": f"x{sx}", "title": {"text": "runs" if k == 1 else ""}}
        lay.update({"title": {"text": f"{sig}: over {len(done)} completed runs (dashed: "
                              "median, red: worst)", "x": 0.01, "font": {"size": 14}},
                    "height": 260, "margin": {"l": 60, "r": 20, "t": 40, "b": 50},
                    "shapes": shapes, "bargap": 0.05, "plot_bgcolor": "#fafafa"})
        figs.append({"id": f"hist-{_slug(sig)}", "data": data, "layout": lay})
    return figs


def _slug(s: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in s)


def _batch_page(folder: str) -> tuple[str, str, list, list]:
    summary, rows, vary, toml = _batch_data(folder)
    c = summary.get("counts", {})
    info = [("scenario", summary.get("scenario")),
            ("runs", f"{c.get('completed', 0)} completed, {c.get('stopped_early', 0)} stopped "
                     f"early, {c.get('failed', 0)} failed, {c.get('missing', 0)} without a row "
                     f"(of {c.get('runs', len(rows))})"),
            ("drawn values", ", ".join(vary) or "the seed only"),
            ("claims holding", ", ".join(f"{k} in {n} run{'s' if n != 1 else ''}" for k, n in
                                        summary.get("claims_holding", {}).get("distribution",
                                                                              {}).items()) or None),
            ("total wall time", f"{_fmt((summary.get('wall_time_s') or {}).get('total'))} s"),
            ("folder", os.path.abspath(folder))]
    kv = "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in info if v is not None)
    head = f'<dl class="kv">{kv}</dl>'
    if summary.get("note"):
        head += f'<p class="note">{_e(summary["note"])}.</p>'
    stat_rows = [[_e(s), _e(n)] for s, n in summary.get("statuses", {}).items()]
    head += _table(["status", "runs"], stat_rows)
    head += (f"<details><summary>the batch (batch.toml)</summary><pre>{_e(toml)}</pre>"
             "</details>")
    # Metrics: the numbers, then their histograms.
    lo, hi = "p10", "p90"
    mrows = []
    for col, st in summary.get("metrics", {}).items():
        scale, unit = _metric_scale(col)
        sc = lambda v: None if v is None else v * scale    # noqa: E731 - display units
        wr = st.get("worst_run")
        link = "—" if wr is None else f'<a href="#run-{_e(wr)}">run {_e(wr)}</a>'
        mrows.append([f"<code>{_e(col)}</code>", _e(unit), _e(st.get("n")),
                      _e(_fmt(sc(st.get("median")))), _e(_fmt(sc(st.get(lo)))),
                      _e(_fmt(sc(st.get(hi)))), _e(_fmt(sc(st.get("worst")))), link])
    figs = _histograms(summary, rows)
    metrics = (f"<p>Over the completed runs; n: the runs where the metric is defined. "
               f"{_e(summary.get('worst_rule', ''))}.</p>"
               + _table(["metric", "unit", "n", "median", lo, hi, "worst", "worst run"], mrows,
                        "metrics")) if mrows else "<p>No completed run: no metrics.</p>"
    # The runs, worst first: stopped or failed, then fewest claims holding, then the runs
    # that are the worst in the most metrics.
    worst_of: dict = {}
    for col, st in summary.get("metrics", {}).items():
        if st.get("worst_run") is not None:
            worst_of.setdefault(int(st["worst_run"]), []).append(col)

    def rank(r):
        ch = r.get("claims_holding")
        return (r.get("status") == "completed", ch if isinstance(ch, (int, float)) else -1,
                -len(worst_of.get(r.get("run"), [])), r.get("run"))
    rrows = []
    for r in sorted(rows, key=rank):
        w = worst_of.get(r.get("run"), [])
        rrows.append([f'<span id="run-{_e(r.get("run"))}">{_e(r.get("run"))}</span>',
                      _e(r.get("seed"))] + [_e(_fmt(r.get(v), 6)) for v in vary] +
                     [_e(r.get("status")), _e(r.get("reason") or ""),
                      _e(_fmt(r.get("claims_holding"))),
                      _e(f"{len(w)}: " + ", ".join(w[:6]) + (" ..." if len(w) > 6 else "")
                         if w else "")])
    runs = _table(["run", "seed"] + [_e(v) for v in vary] +
                  ["status", "reason", "claims holding", "worst in"], rrows, "runs")
    sections = [("batch", "Batch", head), ("metrics", "Metrics over the runs", metrics),
                ("histograms", "Distributions", _divs(figs)),
                ("runs", "Runs, worst first (with the values drawn for them)", runs)]
    return (f"omms batch of '{summary.get('scenario')}'", os.path.abspath(folder), sections,
            figs)


# ----------------------------------------------------------------------------- compare

#: The errors of comparison.json (SI) as shown: name, display scale, unit.
_ERR = tuple((f"e{i}", _DEG, "deg") if i in (3, 6) else (f"e{i}", _MM, "mm")
             for i in range(1, 7))
#: Comparison metrics drawn as bars: (title, [(key, label)], display scale, unit).
_COMPARE_BARS = (
    ("max |e| after the transient, positions", [(f"e{i}_max", f"e{i}") for i in (1, 2, 4, 5)],
     _MM, "mm"),
    ("max |e| after the transient, angles", [(f"e{i}_max", f"e{i}") for i in (3, 6)], _DEG, "deg"),
    ("RMS e after the transient, positions", [(f"e{i}_rms", f"e{i}") for i in (1, 2, 4, 5)],
     _MM, "mm"),
    ("RMS e after the transient, angles", [(f"e{i}_rms", f"e{i}") for i in (3, 6)], _DEG, "deg"),
    ("chattering: total variation per second", [("chattering_u", "u [V/s]"),
                                                 ("chattering_tau", "τ [N m/s]")], 1.0, ""),
    ("settling times", [("settling_eo_s", "e<sub>o</sub>"), ("settling_e_s", "e")], 1.0, "s"),
)


def _in_memory(folder: str, result) -> RunData:
    """A run that was not written to a folder of its own (``omms compare --html``)."""
    from ..report import summarize
    from ..scenario import dumps
    return RunData(folder, result.scenario.name, result, summarize(result),
                   dumps(result.scenario), None)


def _compare_page(folder: str, results=None) -> tuple[str, str, list, list]:
    rows = _read_json(os.path.join(folder, "comparison.json"))
    if not isinstance(rows, list):
        raise ConfigError(FIELD, f"{folder}/comparison.json is not a comparison (a list of rows)")
    md = _read_text(os.path.join(folder, "comparison.md")) or ""
    head = ["scenario"] + [f"max {n} [{u}]" for n, _, u in _ERR] + \
        [f"RMS {n} [{u}]" for n, _, u in _ERR] + \
        ["max |u| [V]", "max |τ| [N m]", "saturated [s]", "TV u [V/s]", "TV τ [N m/s]",
         "settle e<sub>o</sub> [s]", "settle e [s]", "min |det J| [m²]", "status"]
    body = []
    for r in rows:
        sc = lambda k, s=1.0: _e(_fmt(None if r.get(k) is None else r[k] * s))  # noqa: E731
        body.append([_e(r.get("scenario"))] + [sc(f"{n}_max", s) for n, s, _ in _ERR]
                    + [sc(f"{n}_rms", s) for n, s, _ in _ERR]
                    + [sc("u_max"), sc("tau_max"), sc("saturation_time_s"), sc("chattering_u"),
                       sc("chattering_tau"), sc("settling_eo_s"), sc("settling_e_s"),
                       sc("min_abs_detJ_m2"), _e(r.get("status"))])
    first = md.splitlines()[0].lstrip("# ") if md else "Comparison"
    figs = []
    for k, (title, keys, scale, unit) in enumerate(_COMPARE_BARS):
        data = []
        for j, r in enumerate(rows):
            ys = [None if r.get(key) is None else r[key] * scale for key, _ in keys]
            data.append({"type": "bar", "name": str(r.get("scenario")),
                         "x": [lab for _, lab in keys], "y": ys,
                         "marker": {"color": COLOURS[j % len(COLOURS)]}})
        figs.append({"id": f"bars-{k}", "data": data, "layout": {
            "title": {"text": title, "x": 0.01, "font": {"size": 14}}, "barmode": "group",
            "height": 320, "margin": {"l": 70, "r": 20, "t": 40, "b": 40},
            "yaxis": {"type": "log", "title": {"text": unit}}, "plot_bgcolor": "#fafafa"}})
    sections = [("comparison", first, _table(head, body)),
                ("bars", "Metrics, side by side (log scale)", _divs(figs))]
    # Run folders inside the comparison (if omms compare ever keeps them): overlay them.
    inner = [_in_memory(folder, r) for r in results or ()]
    for entry in sorted(os.listdir(folder)) if not inner else ():
        sub = os.path.join(folder, entry)
        if os.path.isdir(sub) and os.path.exists(os.path.join(sub, "timeseries.csv")):
            inner.append(read_run(sub))
    if inner:
        title, _sub, more, more_figs = _runs_page(inner)
        sections += more
        figs += more_figs
    else:
        sections.append(("signals", "Signals",
                         '<p class="note">This comparison folder keeps no time series (omms '
                         "compare writes only its table and PNG overlays), so there are no "
                         "interactive signals here: <code>omms compare ... --html</code> "
                         "writes them while the runs are in memory, or <code>omms run "
                         "A --out a; omms run B --out b; omms report a b</code>.</p>"))
    return f"omms comparison: {', '.join(str(r.get('scenario')) for r in rows)}", \
        os.path.abspath(folder), sections, figs


# ----------------------------------------------------------------------------- tune

#: Most trials in a tune page's table (best first); the rest are in trials.csv.
TOP_TRIALS = 50
#: The columns of trials.csv that are not searched parameters (omms.tune._write_trials).
_TRIAL_COLUMNS = ("number", "state", "objective", *(f"e{i}_ratio" for i in range(1, 7)),
                  "saturation", "chattering", "failed_runs", "duration_s")
#: Marker of the best trial, on every tune plot.
_BEST_MARKER = {"color": "#ff7f0e", "size": 16, "symbol": "star",
                "line": {"color": "#000", "width": 1}}


@dataclass(frozen=True)
class _Study:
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


def _optional_json(path: str) -> dict | None:
    """A JSON object a study may not have written: None when the file is missing (or
    holds no object); ConfigError when it does not read."""
    if not os.path.exists(path):
        return None
    d = _read_json(path)
    return d if isinstance(d, dict) else None


def _tune_data(folder: str) -> _Study:
    toml = _read_text(os.path.join(folder, "tune.toml")) or ""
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
    params = [h for h in header if h not in _TRIAL_COLUMNS]
    return _Study(folder, rec, toml, _optional_json(os.path.join(folder, "summary.json")),
                  trials, params, _optional_json(os.path.join(folder, "validation.json")))


def _number(v) -> float | None:
    """``v`` as a finite float, None for anything else (a gap in a plot, "—" in a table)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def _objective(t: dict) -> float | None:
    """A trial's objective, None when it has none (state FAIL, RUNNING or PRUNED)."""
    return _number(t.get("objective"))


def _spans_decade(values) -> bool:
    """Whether the finite ``values`` are all positive and span more than a factor of 10
    (then a log axis shows them all)."""
    xs = [x for x in map(_number, values) if x is not None]
    return bool(xs) and min(xs) > 0 and max(xs) > 10 * min(xs)


def _best_trial(trials: list[dict]) -> dict | None:
    """The trial of the smallest objective (the first of equals, as omms.tune._best)."""
    done = [t for t in trials if _objective(t) is not None]
    return min(done, key=lambda t: (_objective(t), t["number"])) if done else None


def _ranked(trials: list[dict]) -> list[dict]:
    """The trials best first; those without an objective last, by number."""
    return sorted(trials, key=lambda t: (_objective(t) is None, _objective(t) or 0.0,
                                         t.get("number") or 0))


def _trial_hover(t: dict, params: list[str]) -> str:
    v = _objective(t)
    lines = [f"trial {_e(t.get('number'))} ({_e(t.get('state'))})",
             "objective " + ("none" if v is None else f"{v:.4g}")]
    lines += [f"{_e(p)} = {_e(_fmt(t.get(p), 6))}" for p in params]
    return "<br>".join(lines)


def _markers(trials: list[dict], x_of: Callable, params: list[str], failure: float,
             name: str, marker: dict) -> dict:
    """One scatter trace of trials at ``(x_of(trial), objective)``; a trial without an
    objective is drawn at ``failure``."""
    ys = [_objective(t) for t in trials]
    xs = [x_of(t) for t in trials]
    return {"type": "scatter", "mode": "markers", "name": name, "marker": marker,
            "x": [x if isinstance(x, str) else _number(x) for x in xs],
            "y": [failure if y is None else y for y in ys],
            "text": [_trial_hover(t, params) for t in trials],
            "hovertemplate": "%{text}<extra></extra>"}


def _trial_traces(trials: list[dict], x_of: Callable, params: list[str],
                  failure: float) -> list[dict]:
    """The trials as markers: objective below ``failure`` (circles), scored ``failure``
    (a run failed or stopped early: red crosses), without an objective (an optuna FAIL:
    grey crosses at ``failure``), and the best trial (a star)."""
    groups: dict[str, list] = {"ok": [], "failed": [], "none": []}
    for t in trials:
        v = _objective(t)
        groups["none" if v is None else "failed" if v >= failure else "ok"].append(t)
    styles = {"ok": ("trial", {"color": COLOURS[0], "size": 8}),
              "failed": (f"a run failed or stopped early ({failure:g})",
                         {"color": "#d62728", "size": 11, "symbol": "x"}),
              "none": (f"no objective (trial FAIL), at {failure:g}",
                       {"color": "#7f7f7f", "size": 11, "symbol": "x-open"})}
    data = [_markers(ts, x_of, params, failure, *styles[k]) for k, ts in groups.items() if ts]
    best = _best_trial(trials)
    if best is not None:
        data.append(_markers([best], x_of, params, failure, f"best: trial {best['number']}",
                             _BEST_MARKER))
    return data


def _bound_line() -> tuple[dict, dict]:
    """The dashed line at objective 1 (a shape across the plot) and a legend entry for it:
    with every weight zero, below 1 means every bound held on every seed; the penalties
    only add, so below 1 it held in any case."""
    line = {"color": "#2ca02c", "dash": "dash", "width": 1.5}
    shape = {"type": "line", "xref": "x domain", "yref": "y", "x0": 0, "x1": 1, "y0": 1.0,
             "y1": 1.0, "line": line}
    name = {"type": "scatter", "mode": "lines", "x": [None], "y": [None], "line": line,
            "name": "1: every bound held (below it)", "hoverinfo": "skip"}
    return shape, name


def _tune_layout(title: str, xtitle: str, ytitle: str, ylog: bool, xlog: bool = False,
                 height: int = 400) -> dict:
    axis = {"gridcolor": "#ddd", "zeroline": False}
    return {"title": {"text": title, "x": 0.01, "font": {"size": 15}}, "height": height,
            "margin": {"l": 70, "r": 20, "t": 60, "b": 50}, "hovermode": "closest",
            "xaxis": dict(axis, title={"text": xtitle}, **({"type": "log"} if xlog else {})),
            "yaxis": dict(axis, title={"text": ytitle}, **({"type": "log"} if ylog else {})),
            "legend": {"orientation": "h", "x": 1.0, "xanchor": "right", "y": 1.0,
                       "yanchor": "bottom"},
            "plot_bgcolor": "#fafafa"}


def _history_figure(study: _Study, failure: float, ytitle: str) -> dict:
    """The optimisation history: each trial's objective, the best so far (a step line
    over the trials with an objective), the line at 1; log y when the values span more
    than a decade."""
    trials = sorted(study.trials, key=lambda t: t.get("number") or 0)
    data = _trial_traces(trials, lambda t: t.get("number"), study.params, failure)
    done = [(t["number"], _objective(t)) for t in trials if _objective(t) is not None]
    if done:
        best = np.minimum.accumulate([v for _, v in done])
        data.insert(0, {"type": "scatter", "mode": "lines", "name": "best so far",
                        "x": [n for n, _ in done], "y": [float(b) for b in best],
                        "line": {"color": "#000", "width": 1.5, "shape": "hv"},
                        "hovertemplate": "best so far %{y:.4g} (after trial %{x})"
                                         "<extra></extra>"})
    shape, name = _bound_line()
    ylog = _spans_decade(_objective(t) for t in trials)
    lay = _tune_layout("Optimisation history" + (" (log scale)" if ylog else ""), "trial",
                       ytitle, ylog)
    if len(trials) <= 20:
        lay["xaxis"]["dtick"] = 1          # no tick between two trials
    lay["shapes"] = [shape]
    return {"id": "tune-history", "data": data + [name], "layout": lay}


def _param_figure(study: _Study, p: str, failure: float, ytitle: str) -> dict:
    """The objective against one searched parameter; log x when its values span more
    than a decade (a loguniform gain), log y as the history."""
    data = _trial_traces(study.trials, lambda t: t.get(p), study.params, failure)
    shape, name = _bound_line()
    xlog = _spans_decade(t.get(p) for t in study.trials)
    ylog = _spans_decade(_objective(t) for t in study.trials)
    lay = _tune_layout(f"objective against {_e(p)}", _e(p), ytitle, ylog, xlog, 340)
    lay["shapes"] = [shape]
    return {"id": f"tune-param-{_slug(p)}", "data": data + [name], "layout": lay}


def _importance_figure(values: dict, method: str) -> dict:
    """The importance of each parameter as horizontal bars, the largest on top."""
    names = sorted(values, key=lambda n: _number(values[n]) or 0.0)
    data = [{"type": "bar", "orientation": "h", "y": [_e(n) for n in names],
             "x": [_number(values[n]) for n in names], "marker": {"color": COLOURS[0]},
             "hovertemplate": "%{y}: %{x:.3f}<extra></extra>", "name": "importance"}]
    lay = _tune_layout(f"parameter importance, {_e(method)}", "importance (-)", "", False,
                       height=140 + 40 * len(names))
    lay["yaxis"]["automargin"] = True
    lay["showlegend"] = False
    return {"id": "tune-importance", "data": data, "layout": lay}


def _seeds(seeds) -> str:
    """``[3, 4, 5]`` -> "seeds 3..5", ``[1]`` -> "seed 1"."""
    s = list(seeds or [])
    if not s:
        return "no seeds"
    return f"seed {s[0]}" if len(s) == 1 else f"seeds {s[0]}..{s[-1]}"


def _ratio_cell(x) -> str:
    """A worst error over its bound: green when the bound held (at most 1), red if not."""
    v = _number(x)
    if v is None:
        return '<td class="na">—</td>'
    return f'<td class="{"yes" if v <= 1.0 else "no"}">{_e(_fmt(v))}</td>'


def _study_section(study: _Study, failure: float) -> str:
    rec, s = study.record, study.summary or {}
    scen = rec.get("scenario", {}) if isinstance(rec.get("scenario"), dict) else {}
    obj = rec.get("objective", {}) if isinstance(rec.get("objective"), dict) else {}
    k = rec.get("seeds")
    seed0 = scen.get("seed", 0)
    tuning = s.get("seeds") or (list(range(seed0, seed0 + k)) if isinstance(k, int) else [])
    states: dict[str, int] = {}
    for t in study.trials:
        states[str(t.get("state"))] = states.get(str(t.get("state")), 0) + 1
    counts = s.get("trials") or {}
    best = _best_trial(study.trials)
    weights = (f"saturation weight {_fmt(obj.get('saturation_weight'))}, chattering weight "
               f"{_fmt(obj.get('chattering_weight'))} s, errors judged from "
               f"{_fmt(obj.get('transient'))} s on, bounds "
               f"{', '.join(obj.get('bounds') or ('e1', 'e2', 'e3', 'e4', 'e5', 'e6'))}")
    rate = s.get("runs_per_s")
    info = [("scenario", " — ".join(str(x) for x in (scen.get("name"), scen.get("description"))
                                    if x)),
            ("search space", "; ".join(rec.get("vary") or s.get("search_space") or [])),
            ("sampler", " ".join(str(x) for x in (rec.get("sampler"), s.get("sampler") and
                                                  f"({s['sampler']})") if x) or None),
            ("tuning seeds", f"{k} per trial: {_seeds(tuning)}" if k else None),
            ("held-out seeds", _seeds((study.validation or {}).get("holdout_seeds"))
             if study.validation else "none (no validation.json)"),
            ("objective", f"{obj.get('name', '?')} (minimised; {weights}); a trial with a "
                          f"run that fails or stops early scores {failure:g}"),
            ("simulated per run", f"{_fmt(rec['duration'])} s" if rec.get("duration")
             else "the scenario's duration"),
            ("trials", f"{len(study.trials)} in trials.csv ("
                       + ", ".join(f"{n} {st}" for st, n in sorted(states.items())) + ")"
                       + (f" of --trials {counts['total']}" if "total" in counts else "")
                       + (f"; {counts['run_now']} run by the last omms tune"
                          if "run_now" in counts else "")),
            ("best", None if best is None else
             f"trial {best['number']}, objective {_fmt(_objective(best))}: "
             + ", ".join(f"{p} = {_fmt(best.get(p), 6)}" for p in study.params)),
            ("runs", None if not s else
             f"{s.get('runs_now')} by the last omms tune in {_fmt(s.get('wall_time_s'))} s"
             + (f": {rate:.3g} runs/s" if _number(rate) else "")
             + (f" on {s['workers']} worker{'s' if s['workers'] != 1 else ''}"
                if isinstance(s.get("workers"), int) else "")),
            ("folder", os.path.abspath(study.folder))]
    kv = "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in info if v is not None)
    out = f'<dl class="kv">{kv}</dl>'
    if best is not None:
        out += f'<p><a href="#trial-{_e(best["number"])}">The best trial in the table</a>; ' \
               "<code>best.toml</code> holds its gains, for <code>omms run</code>.</p>"
    if study.summary is None:
        out += ('<p class="note">No summary.json in this folder (omms tune writes it when the '
                "study ends): the counts are trials.csv's, and the runs per second unknown.</p>")
    return out + (f"<details><summary>the study (tune.toml)</summary><pre>{_e(study.toml)}"
                  "</pre></details>")


def _validation_section(study: _Study) -> str:
    """The best trial on held-out seeds against the untuned scenario on the same seeds:
    each bound's worst ratio, and whether it holds."""
    from ..tune import BOUNDS, JOINT_BOUNDS
    v = study.validation
    if v is None:
        why = ("the study ran with --holdout 0" if study.summary is not None
               and study.summary.get("validation", "") is None
               else "the study ran with --holdout 0, or did not finish")
        return f'<p class="note">No validation.json in this folder ({why}): no held-out check.</p>'
    tu, ho = v.get("tuning") or {}, v.get("holdout") or {}
    un = v.get("untuned_holdout")
    held = v.get("bounds_held") or {}
    cols = (tu, un or {}, ho)
    head = ["", f"tuned, tuning {_seeds(tu.get('seeds'))}",
            f"untuned, held-out {_seeds((un or ho).get('seeds'))}",
            f"tuned, held-out {_seeds(ho.get('seeds'))}", "bound", "tuned holds, held out"]
    rows = [[_e(v.get("objective", "objective"))]
            + [_e(_fmt(_number(c.get("objective")))) for c in cols] + ["", ""]]
    for name, bound, _scale, unit in BOUNDS + JOINT_BOUNDS:
        if name.startswith("theta") and name not in held:
            continue                   # judged on the twin only (against the analytic plant)
        rows.append([f"worst {_e(name)} / bound"]
                    + [_ratio_cell((c.get("ratios") or {}).get(name)) for c in cols]
                    + [_e(f"{bound:g} {unit}"), _holds(held.get(name))])
    for key, label in (("saturation", "saturation (fraction of steps)"),
                       ("chattering", "chattering (1/s)")):
        rows.append([_e(label)] + [_e(_fmt(_number(c.get(key)))) for c in cols] + ["", ""])
    rows.append(["failed runs"] + [_e(_fmt(c.get("failed_runs"))) for c in cols] + ["", ""])
    gains = ", ".join(f"{k} = {_fmt(x, 6)}" for k, x in (v.get("params") or {}).items())
    out = (f"<p>Trial {_e(v.get('trial'))} ({_e(gains)}) rerun on seeds the study never "
           "saw, beside the scenario's own gains on the same seeds. A ratio is max |e<sub>i"
           "</sub>| after the transient (true errors) over Section 5.2's bound, the worst over "
           "the seeds: at most 1 (green) the bound held on every seed.</p>"
           + _table(head, rows, "validation"))
    if un is None:
        out += ('<p class="note">This validation.json has no untuned runs (written before '
                "omms tune ran the scenario's own gains beside the tuned ones).</p>")
    if ho.get("failures"):
        out += f'<p class="note">Held-out failures: {_e("; ".join(ho["failures"]))}.</p>'
    return out


def _trials_section(study: _Study, failure: float) -> str:
    ranked = _ranked(study.trials)
    shown = ranked[:TOP_TRIALS]
    names = [f"e{i}" for i in range(1, 7)] + [
        f"theta{i}" for i in range(1, 4) if any(t.get(f"theta{i}_ratio") not in (None, "")
                                                for t in study.trials)]
    ratios = [f"{n}_ratio" for n in names]
    head = (["trial", "state", "objective"] + [_e(p) for p in study.params]
            + [f"{n[:-1]}<sub>{n[-1]}</sub> / bound" for n in names]
            + ["saturation", "chattering [1/s]", "failed runs", "wall time [s]"])
    rows = []
    for t in shown:
        v = _objective(t)
        cls = "na" if v is None else "yes" if v < 1.0 else "no" if v >= failure else ""
        rows.append([f'<span id="trial-{_e(t.get("number"))}">{_e(t.get("number"))}</span>',
                     _e(t.get("state")), f'<td class="{cls}">{_e(_fmt(v))}</td>']
                    + [_e(_fmt(t.get(p), 6)) for p in study.params]
                    + [_ratio_cell(t.get(r)) for r in ratios]
                    + [_e(_fmt(_number(t.get(k)))) for k in ("saturation", "chattering")]
                    + [_e(_fmt(t.get("failed_runs"))), _e(_fmt(_number(t.get("duration_s")), 3))])
    more = (f" The best {TOP_TRIALS} of {len(ranked)}; the rest are in trials.csv."
            if len(ranked) > TOP_TRIALS else "")
    return (f"<p>Green objective: below 1, every bound held on every tuning seed; red: a run "
            f"failed or stopped early ({failure:g}).{more}</p>"
            + _table(head, rows, "trials"))


def _tune_page(folder: str) -> tuple[str, str, list, list]:
    from ..tune import FAILURE
    study = _tune_data(folder)
    obj = study.record.get("objective") if isinstance(study.record.get("objective"),
                                                      dict) else {}
    ytitle = f"{obj.get('name', 'objective')} (-)"
    scen = (study.record.get("scenario") or {}).get("name") \
        or (study.summary or {}).get("scenario") or "?"
    sections = [("study", "Study", _study_section(study, FAILURE))]
    figs: list[dict] = []
    if not study.trials:
        sections.append(("history", "Optimisation history",
                         "<p class=\"note\">trials.csv holds no trial yet.</p>"))
    else:
        figs.append(_history_figure(study, FAILURE, ytitle))
        pf = [_param_figure(study, p, FAILURE, ytitle) for p in study.params]
        figs += pf
        sections.append(("history", "Optimisation history",
                         "<p>Each trial's objective over its tuning seeds (minimised), the "
                         "best so far, and the line at 1. Drag to zoom, double-click to "
                         "reset; hover a point for its trial and parameters.</p>"
                         + _divs(figs[:1])))
        sections.append(("parameters", "Objective against each searched parameter",
                         _divs(pf) if pf else "<p>No searched parameter in trials.csv.</p>"))
    imp = (study.summary or {}).get("importance")
    if isinstance(imp, dict) and isinstance(imp.get("values"), dict) and imp["values"]:
        figs.append(_importance_figure(imp["values"], str(imp.get("method", ""))))
        sections.append(("importance", "Parameter importance", _divs(figs[-1:])))
    else:
        note = (imp or {}).get("note") if isinstance(imp, dict) else None
        note = note or ("no summary.json in this folder" if study.summary is None
                        else "summary.json records no importance")
        sections.append(("importance", "Parameter importance",
                         f'<p class="note">Importance: {_e(note)}.</p>'))
    sections.append(("validation", "Validation on held-out seeds", _validation_section(study)))
    sections.append(("trials", "Trials, best first", _trials_section(study, FAILURE)))
    return f"omms tune of '{scen}'", os.path.abspath(folder), sections, figs


# ----------------------------------------------------------------------------- entry

def write_report(run_dirs: list[str], out: str | None = None, results=None) -> str:
    """Write one self-contained, offline HTML report of ``run_dirs``; returns its path.

    Parameters
    ----------
    run_dirs : list of str
        One run, batch, compare or tune folder, or several run folders (overlaid).
    out : str, optional
        The HTML file to write; default ``report.html`` in the first folder.
    results : list of SimulationResult, optional
        For a compare folder: its runs, still in memory (``omms compare --html``), whose
        signals are then overlaid (the folder keeps no time series).

    Returns
    -------
    str
        The path written.

    Raises
    ------
    ConfigError
        ``RUN_DIR: reason`` for a folder that is not omms's output (or a batch, a
        comparison or a study given with other folders); ``--out: reason`` for a file that cannot
        be written.
    """
    if not run_dirs:
        raise ConfigError(FIELD, "give at least one folder")
    kinds = [folder_kind(d) for d in run_dirs]
    if len(run_dirs) > 1 and any(k != "run" for k in kinds):
        bad = next(d for d, k in zip(run_dirs, kinds) if k != "run")
        raise ConfigError(FIELD, f"{bad} is a {kinds[run_dirs.index(bad)]} folder: it can only "
                          "be reported alone (several folders must all be runs)")
    if kinds[0] == "batch":
        page = _batch_page(run_dirs[0])
    elif kinds[0] == "tune":
        page = _tune_page(run_dirs[0])
    elif kinds[0] == "compare":
        page = _compare_page(run_dirs[0], results)
    elif len(run_dirs) == 1:
        page = _run_page(read_run(run_dirs[0]))
    else:
        page = _runs_page([read_run(d) for d in run_dirs])
    text = _page(*page)
    path = out if out is not None else os.path.join(run_dirs[0], "report.html")
    if os.path.isdir(path):
        raise ConfigError("--out", f"{path} is a folder (give the HTML file to write)")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise ConfigError("--out", f"{parent} is not a folder")
    try:
        write_atomic(path, text)           # no half-written report left under the name
    except OSError as exc:
        raise ConfigError("--out", f"cannot write {path}: {exc.strerror or exc}") from None
    return path
