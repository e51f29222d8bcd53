"""Figures of a run: the paper's Section 5.1 plots (Figs. 10-29) as PNG files.

(Over 400 lines: the table of the eighteen time figures and the helpers they share with
the top views and the comparison overlays; the redrawing of the figures, issue 12, splits it.)

:func:`make_figures` writes one PNG per paper figure into a folder.  Time-series
figures are driven by the table :data:`TIME_FIGURES`; the two top views
(Figs. 28-29) are drawn by :func:`_motion_figure`.

Display units: mm for the position errors e1, e2, e4, e5; deg for the angle
errors e3, e6 and the joint angles; SI otherwise.  Long runs are reduced to at
most ``MAX_POINTS`` points per trace by a per-bin min/max envelope
(:func:`envelope`), drawn as lower and upper curves with a light band between
them, so chattering signals keep their full range on screen.

Only the object-oriented matplotlib API with the Agg canvas is used: no pyplot,
no global figure state, nothing left open.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Callable

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch


__all__ = ["make_figures", "envelope", "robot_outline", "TIME_FIGURES", "MAX_POINTS"]

#: Most points drawn per trace (per-bin min and max, so half as many bins).
MAX_POINTS = 4000
#: Resolution of the PNG files, dots per inch.
DPI = 100

_MM = 1e3                 # m -> mm
_DEG = 180.0 / math.pi    # rad -> deg
_WHEEL_ANGLES = np.radians([0.0, 120.0, 240.0])  # wheel i in the platform frame
_MARGINS_IN = (0.95, 0.25, 0.6, 0.5)   # left, right, bottom, top figure margins, inches
_PANEL_IN = 2.4                          # height of one stacked panel incl. gap, inches
_GAP_IN = 0.45                           # gap between stacked panels, inches


# ---------------------------------------------------------------------------
# Downsampling
# ---------------------------------------------------------------------------

def envelope(t, y, max_points: int = MAX_POINTS):
    """Reduce a trace to a per-bin min/max envelope of at most ``max_points`` points.

    The samples are split into ``max_points // 2`` consecutive bins; each bin
    contributes its minimum sample to the lower curve and its maximum sample
    to the upper curve.  The global minimum and maximum of ``y`` are therefore
    always kept, and a chattering signal still shows its full range.

    Parameters
    ----------
    t : (n,) array_like
        Sample times (s), increasing.
    y : (n,) array_like
        Signal samples (any unit).  NaN samples are ignored when picking a
        bin's extremes; a bin with only NaN yields NaN (a gap in the curves).
    max_points : int, optional
        Upper bound on the number of returned points, both curves together.

    Returns
    -------
    t_lo, y_lo, t_hi, y_hi : ndarray
        Times (s) and values of the lower and of the upper curve.  When ``y``
        has at most ``max_points`` samples both curves are the input itself.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = y.size
    if n <= max_points:
        return t, y, t, y
    nbins = max(1, max_points // 2)
    size = -(-n // nbins)                      # ceil(n / nbins) samples per bin
    nbins = -(-n // size)                      # bins actually needed
    yp = np.concatenate([y, np.full(nbins * size - n, np.nan)]).reshape(nbins, size)
    nan = np.isnan(yp)
    base = np.arange(nbins) * size
    i_lo = np.minimum(base + np.argmin(np.where(nan, np.inf, yp), axis=1), n - 1)
    i_hi = np.minimum(base + np.argmax(np.where(nan, -np.inf, yp), axis=1), n - 1)
    return t[i_lo], y[i_lo], t[i_hi], y[i_hi]


# ---------------------------------------------------------------------------
# The table of time-series figures
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Trace:
    """One line: column ``column`` of the result times ``scale``, legend ``label``."""

    column: str
    label: str
    scale: float = 1.0


@dataclass(frozen=True)
class Panel:
    """One axes of a figure.

    ``refs(scenario)`` optionally returns dashed reference lines as
    ``[(value in display units, label), ...]``, drawn in the colours of the
    panel's traces in order (a single reference line in black).
    """

    traces: tuple[Trace, ...]
    ylabel: str
    refs: Callable | None = None


@dataclass(frozen=True)
class TimeFigure:
    """One PNG of stacked time-series panels.

    ``window`` (s) restricts the plot to the first ``window`` seconds of the
    run (clipped to the run's length); ``None`` plots the whole run.
    """

    filename: str
    title: str
    panels: tuple[Panel, ...]
    window: float | None = None


def _three(prefix: str, symbol: str, ylabel: str, scale: float = 1.0, refs=None,
           sub: str = "") -> Panel:
    """Panel of the traces ``prefix1..3``, labelled with ``symbol`` subscripted ``sub`` 1..3."""
    return Panel(tuple(Trace(f"{prefix}{i}", f"${symbol}_{{{sub}{i}}}$", scale) for i in (1, 2, 3)),
                 ylabel, refs)


def _error_panels(i: int, j: int, k: int) -> tuple[Panel, Panel]:
    """Position errors ``e_i, e_j`` (mm) and angle error ``e_k`` (deg) as two panels."""
    pos = Panel((Trace(f"e{i}", f"$e_{i}$", _MM), Trace(f"e{j}", f"$e_{j}$", _MM)),
                f"$e_{i}$, $e_{j}$ [mm]")
    ang = Panel((Trace(f"e{k}", f"$e_{k}$", _DEG),), f"$e_{k}$ [deg]")
    return pos, ang


def _desired_angles(scenario):
    """Desired joint angles theta_d (deg) as reference lines."""
    th = scenario.controller.gains.theta_d_deg
    return [(v, rf"$\theta_{{{i + 1}d}}$ = {v:g}°") for i, v in enumerate(th)]


def _path_speed(scenario):
    """Path speed v_R (m/s) as a reference line."""
    v = scenario.path.speed
    return [(v, f"$v_R$ = {v:g} m/s")]


_EO = _error_panels(1, 2, 3)
_EP = _error_panels(4, 5, 6)
_EV = (_three("ev", "e", "$e_v$ [rad/s]", sub="v"),)

#: Every time-series figure: file name, title, panels, window.
TIME_FIGURES: tuple[TimeFigure, ...] = (
    TimeFigure("fig10-12_friction_disturbance.png", "Figs. 10-12: friction disturbance", (
        Panel((Trace("fd1", "$f_{d1}$"),), "$f_{d1}$ [N]"),
        Panel((Trace("fd2", "$f_{d2}$"),), "$f_{d2}$ [N]"),
        Panel((Trace("fd3", "$f_{d3}$"),), "$f_{d3}$ [N m]"))),
    TimeFigure("fig13_tau.png", r"Fig. 13: joint torques $\tau$",
               (_three("tau", r"\tau", r"$\tau$ [N m]"),)),
    TimeFigure("fig14_mu.png", r"Fig. 14: arm control input $\mu$",
               (_three("mu", r"\mu", r"$\mu$ [rad/s$^2$]"),)),
    TimeFigure("fig15_u.png", "Fig. 15: wheel voltages $u$",
               (_three("u", "u", "$u$ [V]"),)),
    TimeFigure("fig16_eta.png", r"Fig. 16: platform control input $\eta$",
               (_three("eta", r"\eta", r"$\eta_1, \eta_2$ [m/s$^2$];  $\eta_3$ [rad/s$^2$]"),)),
    TimeFigure("fig17_eo_begin.png", "Fig. 17: tracking error $e_o$ (beginning)", _EO, 10.0),
    TimeFigure("fig18_eo_full.png", "Fig. 18: tracking error $e_o$", _EO),
    TimeFigure("fig19_Sv_begin.png", "Fig. 19: integral sliding surface $S_v$ (beginning)",
               (_three("Sv", "S", "$S_v$ [rad/s]", sub="v"),), 10.0),
    TimeFigure("fig20_ev_begin.png", "Fig. 20: angular-velocity error $e_v$ (beginning)",
               _EV, 10.0),
    TimeFigure("fig21_ev_full.png", "Fig. 21: angular-velocity error $e_v$", _EV),
    TimeFigure("fig22_S_begin.png", "Fig. 22: sliding surface $S$ (beginning)",
               (Panel(tuple(Trace(f"S{i}", f"$S_{i}$") for i in (4, 5, 6)),
                      "$S_4, S_5$ [m/s];  $S_6$ [rad/s]"),), 2.0),
    TimeFigure("fig23_e_begin.png", "Fig. 23: posture error $e$ (beginning)", _EP, 20.0),
    TimeFigure("fig24_e_full.png", "Fig. 24: posture error $e$", _EP),
    TimeFigure("fig25_theta.png", r"Fig. 25: joint angles $\theta$",
               (_three("theta", r"\theta", r"$\theta$ [deg]", _DEG, _desired_angles),)),
    TimeFigure("fig26_wheel_speeds.png", r"Fig. 26: wheel angular speeds $\omega$",
               (_three("w", r"\omega", r"$\omega$ [rad/s]"),)),
    TimeFigure("fig27_vE.png", "Fig. 27: end-effector speed $v_E$",
               (Panel((Trace("vE", "$v_E$"),), "$v_E$ [m/s]", _path_speed),)),
)


# ---------------------------------------------------------------------------
# Drawing helpers
# ---------------------------------------------------------------------------

def _new_figure(width: float, height: float, nrows: int = 1):
    """A pyplot-free Agg figure of ``width`` x ``height`` inches and its axes list.

    The margins are fixed in inches (no layout engine: that would cost an
    extra text-layout pass per figure); the axes share their time axis.
    """
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    left, right, bottom, top = _MARGINS_IN
    fig.subplots_adjust(left=left / width, right=1.0 - right / width,
                        bottom=bottom / height, top=1.0 - top / height,
                        hspace=_GAP_IN / (_PANEL_IN - _GAP_IN))
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, list(axes)


def _save(fig: Figure, folder: str, filename: str) -> str:
    """Write ``fig`` as PNG into ``folder``; returns ``filename``."""
    fig.savefig(os.path.join(folder, filename), dpi=DPI)
    return filename


def _window_rows(t: np.ndarray, window: float | None) -> slice:
    """Rows with ``t <= t[0] + window`` (all rows for ``window=None``); never empty."""
    if window is None or t.size == 0:
        return slice(None)
    return slice(0, max(1, int(np.searchsorted(t, t[0] + window, side="right"))))


def _window_note(t: np.ndarray, window: float | None) -> str:
    """Title suffix describing the plotted time span (s)."""
    if window is None:
        return ""
    span = float(t[-1] - t[0]) if t.size else 0.0
    if span + 1e-9 < window:
        return f" — first {span:g} s (run shorter than {window:g} s)"
    return f" — first {window:g} s"


def _run_tag(result) -> str:
    """``[scenario name]``, flagged when the run stopped early."""
    if result.status == "completed":
        return f"[{result.scenario.name}]"
    return f"[{result.scenario.name}; run stopped early at t = {result.t[-1]:g} s]"


def _plot_trace(ax, t: np.ndarray, y: np.ndarray, label: str) -> str:
    """Draw one trace on ``ax``; returns its colour.

    A short trace is drawn as it is.  A long one is drawn as its
    :func:`envelope`: lower and upper curves plus a light band between them,
    which shows a chattering signal's range and is cheap to render.
    """
    t_lo, y_lo, t_hi, y_hi = envelope(t, y)
    (line,) = ax.plot(t_lo, y_lo, lw=0.9, label=label)
    if y_lo is not y:
        c = line.get_color()
        ax.plot(t_hi, y_hi, lw=0.9, color=c)
        band = np.column_stack([np.concatenate([t_lo, t_hi[::-1]]),
                                np.concatenate([y_lo, y_hi[::-1]])])
        ax.add_collection(PolyCollection([band], facecolors=c, alpha=0.3, linewidths=0))
    return line.get_color()


def _draw_panel(ax, panel: Panel, t: np.ndarray, result, rows: slice) -> None:
    """Draw ``panel``'s traces (enveloped) and reference lines on ``ax``."""
    colours = [_plot_trace(ax, t, result[tr.column][rows] * tr.scale, tr.label)
               for tr in panel.traces]
    if panel.refs is not None:
        refs = panel.refs(result.scenario)
        if len(refs) == 1:
            colours = ["k"]          # a lone reference line: black, to stand out
        for (value, label), c in zip(refs, colours):
            ax.axhline(value, color=c, ls="--", lw=1.0, alpha=0.8, label=label)
    ax.set_ylabel(panel.ylabel)
    ax.grid(True, alpha=0.4)
    ax.legend(loc="best", fontsize="small", ncol=2 if panel.refs else 1)


def _time_figure(spec: TimeFigure, result, folder: str) -> str:
    """Render one :class:`TimeFigure` of ``result`` into ``folder``; returns the file name."""
    rows = _window_rows(result.t, spec.window)
    t = result.t[rows]
    n = len(spec.panels)
    fig, axes = _new_figure(8.0, 1.1 + _PANEL_IN * n if n > 1 else 4.5, n)
    for ax, panel in zip(axes, spec.panels):
        _draw_panel(ax, panel, t, result, rows)
    if t.size > 1:
        axes[-1].set_xlim(t[0], t[-1])
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{spec.title}{_window_note(t, spec.window)}  {_run_tag(result)}")
    return _save(fig, folder, spec.filename)


# ---------------------------------------------------------------------------
# Top view (Figs. 28-29)
# ---------------------------------------------------------------------------

def robot_outline(xc: float, yc: float, phi: float, theta, L: float, r: float,
                  links) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geometry of the robot drawn in the top view, world frame, m.

    Parameters
    ----------
    xc, yc : float
        Platform centre C (m).
    phi : float
        Platform heading Phi_C (rad).
    theta : (3,) array_like
        Joint angles theta1..3 (rad).
    L, r : float
        Wheel distance from C and wheel radius (m).
    links : (3,) array_like
        Link lengths L1..L3 (m).

    Returns
    -------
    platform : (3, 2) ndarray
        Triangle vertices = wheel centres, at angles 0, 120, 240 deg.
    wheels : (3, 2, 2) ndarray
        Each wheel as a segment of length 2 r along its rolling direction.
    arm : (4, 2) ndarray
        C, joints p1, p2 and the end-effector E.
    """
    a = _WHEEL_ANGLES + phi
    centre = np.array([xc, yc])
    platform = centre + L * np.column_stack([np.cos(a), np.sin(a)])
    roll = np.column_stack([-np.sin(a), np.cos(a)])
    wheels = np.stack([platform - r * roll, platform + r * roll], axis=1)
    ang = phi + np.cumsum(theta)
    steps = np.asarray(links, dtype=float)[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    arm = np.vstack([centre, centre + np.cumsum(steps, axis=0)])
    return platform, wheels, arm


def _draw_robots(ax, result, indices) -> None:
    """Draw platform, wheels and arm at the rows ``indices`` of ``result``."""
    pl, am = result.scenario.robot.platform, result.scenario.robot.arm
    links = (am.L1, am.L2, am.L3)
    th = np.column_stack([result[f"theta{i}"] for i in (1, 2, 3)])
    xc, yc, phi, t = result["X_C"], result["Y_C"], result["Phi_C"], result.t
    shapes = [robot_outline(xc[k], yc[k], phi[k], th[k], pl.L, pl.r, links) for k in indices]
    ax.add_collection(PolyCollection([s[0] for s in shapes], facecolor="0.85",
                                     edgecolor="0.35", alpha=0.5, lw=0.8, zorder=2))
    ax.add_collection(LineCollection([w for s in shapes for w in s[1]], colors="k",
                                     lw=3.0, zorder=3))
    ax.add_collection(LineCollection([s[2] for s in shapes], colors="tab:purple",
                                     lw=1.5, zorder=4))
    joints = np.vstack([s[2][1:3] for s in shapes])
    ax.plot(joints[:, 0], joints[:, 1], "o", color="tab:purple", ms=2.5, zorder=5)
    for k in indices:
        ax.annotate(f"{t[k]:.0f} s", (xc[k], yc[k]), xytext=(0, -4), textcoords="offset points",
                    fontsize=6, color="0.3", ha="center", va="top", zorder=6)


def _motion_figure(result, folder: str, filename: str, title: str,
                   window: float | None, n_robots: int) -> str:
    """Top view of the first ``window`` s (whole run for ``None``), in m.

    Draws the part of the reference path that R covers in the window, the
    traces of E and C, and the robot at ``n_robots`` evenly spaced instants.
    """
    rows = _window_rows(result.t, window)
    t = result.t[rows]
    path = result.scenario.path_model
    s_end = min(path.length, result.scenario.path.speed * max(float(t[-1]), 0.0))
    px, py, _, _ = path.at_arclength(np.linspace(0.0, s_end, 2000))  # the part R covered
    fig, (ax,) = _new_figure(7.5, 7.5)
    for name, label, colour in (("E", "end-effector E", "tab:red"),
                                ("C", "platform centre C", "tab:blue")):
        x, y = result[f"X_{name}"][rows], result[f"Y_{name}"][rows]
        step = max(1, x.size // MAX_POINTS)   # a smooth position trace: plain decimation
        ax.plot(np.append(x[::step], x[-1]), np.append(y[::step], y[-1]), color=colour,
                lw=2.0, alpha=0.7, zorder=3.5, label=label)
    # on top of the E trace, which follows it closely
    ax.plot(px, py, "k--", lw=0.8, zorder=3.6, label="reference path")
    ax.plot(result["X_R"][rows][-1:], result["Y_R"][rows][-1:], "kx", ms=6, zorder=6,
            label="R at the last instant")
    _draw_robots(ax, result, np.unique(np.linspace(0, t.size - 1, n_robots).round().astype(int)))
    handles, labels = ax.get_legend_handles_labels()
    handles += [Patch(facecolor="0.85", edgecolor="0.35", alpha=0.5),
                Line2D([], [], color="k", lw=3.0), Line2D([], [], color="tab:purple", lw=1.5)]
    labels += ["platform", "wheels", "arm"]
    ax.legend(handles, labels, loc="best", fontsize="small")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.grid(True, alpha=0.4)
    ax.set_title(f"{title}{_window_note(t, window)}  {_run_tag(result)}")
    return _save(fig, folder, filename)


# ---------------------------------------------------------------------------
# Entry point
# ---------------------------------------------------------------------------

def make_figures(result, folder) -> list[str]:
    """Write the Section 5.1 figures (Figs. 10-29) of a run as PNG files.

    Parameters
    ----------
    result : omms.simulation.SimulationResult
        The run; SI columns (angles in rad), see :data:`omms.simulation.COLUMNS`.
    folder : str or os.PathLike
        Output folder, created if missing.

    Returns
    -------
    list of str
        The file names written, relative to ``folder``.
    """
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    written = [_time_figure(spec, result, folder) for spec in TIME_FIGURES]
    written.append(_motion_figure(result, folder, "fig28_motion_begin.png",
                                  "Fig. 28: motion (beginning)", 20.0, 5))
    written.append(_motion_figure(result, folder, "fig29_motion_full.png",
                                  "Fig. 29: motion", None, 12))
    return written


# ---------------------------------------------------------------------------
# Overlays of several runs (omms compare)
# ---------------------------------------------------------------------------

#: Overlay figures: file name, title, and the (column, scale, y label) of each panel.
OVERLAYS = (
    ("compare_eo.png", "tracking error e_o",
     (("e1", _MM, "$e_1$ [mm]"), ("e2", _MM, "$e_2$ [mm]"), ("e3", _DEG, "$e_3$ [deg]"))),
    ("compare_e.png", "posture error e",
     (("e4", _MM, "$e_4$ [mm]"), ("e5", _MM, "$e_5$ [mm]"), ("e6", _DEG, "$e_6$ [deg]"))),
    ("compare_u.png", "wheel voltages",
     (("u1", 1.0, "$u_1$ [V]"), ("u2", 1.0, "$u_2$ [V]"), ("u3", 1.0, "$u_3$ [V]"))),
    ("compare_tau.png", "joint torques",
     (("tau1", 1.0, r"$\tau_1$ [N m]"), ("tau2", 1.0, r"$\tau_2$ [N m]"),
      ("tau3", 1.0, r"$\tau_3$ [N m]"))),
)


def overlay_figures(results, folder) -> list[str]:
    """Overlay the same signals of several runs (one colour per run); returns the file names."""
    os.makedirs(folder, exist_ok=True)
    names = []
    for filename, title, panels in OVERLAYS:
        fig, axes = _new_figure(8.0, 1.1 + _PANEL_IN * len(panels), len(panels))
        for ax, (col, scale, ylabel) in zip(axes, panels):
            for res in results:
                _plot_trace(ax, res.t, res[col] * scale, res.scenario.name)
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.4)
        axes[0].legend(loc="best", fontsize="small")
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(f"{title}: " + ", ".join(r.scenario.name for r in results))
        names.append(_save(fig, folder, filename))
    return names
