"""The figures of omms runs, one module per concept.

* :mod:`~omms.figures.draw`: what they share (envelope decimation, the figure grid, files);
* :mod:`~omms.figures.guides`: the bounds, expected values and instants a claim checks;
* :mod:`~omms.figures.spec`: the one declaration of the time-series figures (Figs. 10-27) and
  the guides of their claims, which the PNGs and the HTML pages (omms.html.plots) both draw;
* :mod:`~omms.figures.series`: that spec drawn with matplotlib;
* :mod:`~omms.figures.motion`: the top views (Figs. 28-29);
* :mod:`~omms.figures.sensing`: measured against true, the observer against the truth;
* :mod:`~omms.figures.overlay`: several runs side by side (omms compare);
* :mod:`~omms.figures.build`: :func:`make_figures`, every figure of a run.

omms.figures.plotting is the public facade of this package.
"""
from .build import FIGURE_STEMS, MOTION_FIGURES, make_figures
from .draw import DPI, FORMATS, MAX_POINTS, check_formats, envelope
from .motion import robot_outline, snapshot_rows
from .overlay import OVERLAYS, overlay_figures
from .sensing import SENSOR_FIGURES
from .series import TIME_FIGURES, Context, Panel, TimeFigure, Trace

__all__ = ["make_figures", "overlay_figures", "envelope", "robot_outline", "snapshot_rows",
           "check_formats", "TIME_FIGURES", "SENSOR_FIGURES", "MOTION_FIGURES", "OVERLAYS",
           "FIGURE_STEMS", "MAX_POINTS", "DPI", "FORMATS", "Trace", "Panel", "TimeFigure",
           "Context"]
