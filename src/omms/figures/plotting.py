"""Figures of a run: the paper's Section 5.1 plots (Figs. 10-29), each drawing what its
claim checks, and the overlays of omms compare.

The public facade of the omms.figures package, which holds the code:
:func:`make_figures` returns the figures (``folder=None``) or writes them as PNG (at
:data:`DPI`, a print resolution), SVG or PDF; :func:`overlay_figures` draws several runs
side by side; :func:`envelope` is the per-bin min/max decimation every long trace is drawn
with; :func:`robot_outline` the robot's top-view geometry. Library code never shows a
figure: no pyplot, an Agg canvas only.
"""
from __future__ import annotations

from . import (
           DPI,
           FIGURE_STEMS,
           FORMATS,
           MAX_POINTS,
           OVERLAYS,
           SENSOR_FIGURES,
           TIME_FIGURES,
           Panel,
           TimeFigure,
           Trace,
           check_formats,
           envelope,
           make_figures,
           overlay_figures,
           robot_outline,
           snapshot_rows,
)

__all__ = ["make_figures", "overlay_figures", "envelope", "robot_outline", "snapshot_rows",
           "check_formats", "TIME_FIGURES", "SENSOR_FIGURES", "OVERLAYS", "FIGURE_STEMS",
           "MAX_POINTS", "DPI", "FORMATS", "Trace", "Panel", "TimeFigure"]
