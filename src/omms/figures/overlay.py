"""Figures of several runs side by side (omms compare).

So that a small error is not hidden under a large one, errors are overlaid as ``|x|`` on
a log scale (per-bin maxima of ``|x|``, one line per run), and inputs (voltages, torques),
whose sign and chattering matter, get one column of panels per run, each with its own y
axis (a shared one would shrink a 2 V input beside a 50 V one to a line).
"""
from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .draw import (
    DEG,
    DPI,
    GAP_IN,
    MARGINS_IN,
    MM,
    PANEL_IN,
    check_formats,
    envelope,
    plot_trace,
    save,
)

__all__ = ["OverlaySignal", "Overlay", "OVERLAYS", "overlay_figures", "overlay_figure"]


class OverlaySignal(NamedTuple):
    """One row: column ``column`` times ``scale``, y label ``label``; ``log``: |x| of every
    run on one log axes (True) or one panel per run (False)."""

    column: str
    scale: float
    label: str
    log: bool = True


class Overlay(NamedTuple):
    """One figure: file name (PNG), title, rows."""

    filename: str
    title: str
    signals: tuple


#: Overlay figures: file name, title, and the signals of their rows.
OVERLAYS: tuple[Overlay, ...] = (
    Overlay("compare_eo.png", "tracking error e_o", (
        OverlaySignal("e1", MM, "$|e_1|$ [mm]"), OverlaySignal("e2", MM, "$|e_2|$ [mm]"),
        OverlaySignal("e3", DEG, "$|e_3|$ [deg]"))),
    Overlay("compare_e.png", "posture error e", (
        OverlaySignal("e4", MM, "$|e_4|$ [mm]"), OverlaySignal("e5", MM, "$|e_5|$ [mm]"),
        OverlaySignal("e6", DEG, "$|e_6|$ [deg]"))),
    Overlay("compare_u.png", "wheel voltages", tuple(
        OverlaySignal(f"u{i}", 1.0, f"$u_{i}$ [V]", log=False) for i in (1, 2, 3))),
    Overlay("compare_tau.png", "joint torques", tuple(
        OverlaySignal(f"tau{i}", 1.0, rf"$\tau_{i}$ [N m]", log=False) for i in (1, 2, 3))),
)

_COLUMN_IN = 3.2    # width of one run's column of panels, inches
_COLUMN_GAP_IN = 0.6  # between two columns: the right one's y tick labels, inches
_LOG_IN = 6.8       # width of a log overlay, inches


def overlay_figure(spec: Overlay, results) -> Figure:
    """Draw one :class:`Overlay` of ``results`` (SimulationResult s); returns the Figure."""
    left, right, bottom, top = MARGINS_IN
    rows = len(spec.signals)
    log = all(s.log for s in spec.signals)
    cols = 1 if log else max(1, len(results))
    width = left + right + (_LOG_IN if log else _COLUMN_IN * cols + _COLUMN_GAP_IN * (cols - 1))
    height = 1.1 + PANEL_IN * rows
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=left / width, right=1.0 - right / width, bottom=bottom / height,
                        top=1.0 - top / height, hspace=GAP_IN / (PANEL_IN - GAP_IN),
                        wspace=_COLUMN_GAP_IN / _COLUMN_IN)
    # each run's column its own time axis: runs of different lengths are compared too
    axes = fig.subplots(rows, cols, sharex="col", squeeze=False)
    colours = [f"C{k % 10}" for k in range(len(results))]
    for r, sig in enumerate(spec.signals):
        if log:
            ax = axes[r, 0]
            for res, c in zip(results, colours):
                y = np.abs(res[sig.column] * sig.scale)
                _, _, th, yh = envelope(res.t, y)
                ax.plot(th, yh, color=c, lw=0.9, label=res.scenario.name)
            ax.set_yscale("log", nonpositive="mask")
            ax.set_ylabel(sig.label)
            ax.grid(True, which="both", alpha=0.3)
        else:
            for k, (res, c) in enumerate(zip(results, colours)):
                ax = axes[r, k]
                plot_trace(ax, res.t, res[sig.column] * sig.scale, res.scenario.name, colour=c)
                ax.grid(True, alpha=0.4)
                if r == 0:
                    ax.set_title(res.scenario.name, fontsize="small", color=c)
                if k == 0:
                    ax.set_ylabel(sig.label)
    if log:
        axes[0, 0].legend(loc="best", fontsize="small")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    how = " (|x|, per-bin maxima, log scale)" if log else ""
    fig.suptitle(f"{spec.title}{how}: " + ", ".join(r.scenario.name for r in results))
    return fig


def overlay_figures(results, folder=None, formats=("png",), dpi: float = DPI):
    """The overlays of :data:`OVERLAYS` for several runs (one colour per run).

    Parameters
    ----------
    results : sequence of SimulationResult
    folder : str or os.PathLike, optional
        Output folder, created if missing; None returns the figures without writing.
    formats : sequence of str or str
        File formats ("png", "svg", "pdf"; omms.figures.draw.check_formats).
    dpi : float
        PNG resolution, dots per inch.

    Returns
    -------
    list of str or dict
        The file names written (relative to ``folder``), or ``{stem: Figure}``.
    """
    formats = check_formats(formats)
    if folder is None:
        return {os.path.splitext(s.filename)[0]: overlay_figure(s, results) for s in OVERLAYS}
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    names = []
    for spec in OVERLAYS:
        names += save(overlay_figure(spec, results), folder, os.path.splitext(spec.filename)[0],
                      formats, dpi=dpi)
    return names
