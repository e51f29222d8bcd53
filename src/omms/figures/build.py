"""make_figures: every figure of a run, returned as matplotlib Figures or written as files."""
from __future__ import annotations

import os
from typing import Callable, Iterator

from ..config import ConfigError
from .draw import DPI, check_formats, save
from .motion import motion_figure
from .sensing import SENSOR_FIGURES
from .series import TIME_FIGURES, Context, render

__all__ = ["make_figures", "MOTION_FIGURES", "FIGURE_STEMS"]

#: The top views: file stem, title, window (s; None = the whole run), snapshot choice.
MOTION_FIGURES = (
    ("fig28_motion_begin", "Fig. 28: motion (beginning)", 20.0, "ends"),
    ("fig29_motion_full", "Fig. 29: motion", None, "spread"),
)
#: The stem of every figure make_figures can write (the sensing ones only for some runs).
FIGURE_STEMS = (tuple(f.name for f in TIME_FIGURES) + tuple(m[0] for m in MOTION_FIGURES)
                + tuple(f.name for f in SENSOR_FIGURES))


def _builders(ctx: Context) -> Iterator[tuple[str, Callable]]:
    """``(stem, build)`` for each figure of the run, in the paper's order, then the ones
    that apply to it only (omms.figures.sensing); ``build()`` draws it."""
    for spec in TIME_FIGURES:
        yield spec.name, (lambda spec=spec: render(spec, ctx))
    for stem, title, window, snaps in MOTION_FIGURES:
        yield stem, (lambda t=title, w=window, s=snaps: motion_figure(ctx.result, t, w, s))
    for spec in SENSOR_FIGURES:
        if spec.applies is None or spec.applies(ctx.result):
            yield spec.name, (lambda spec=spec: render(spec, ctx))


def make_figures(result, folder=None, formats=("png",), dpi: float = DPI, *, claims=None,
                 names=None):
    """The Section 5.1 figures of a run (Figs. 10-29), each drawing what its claim checks,
    and, for runs with sensors or a disturbance observer, measured against true.

    Parameters
    ----------
    result : omms.sim.result.SimulationResult
        The run; SI columns (angles in rad), see omms.kernels.records.COLUMNS.
    folder : str or os.PathLike, optional
        Output folder, created if missing. None: nothing is written and the figures are
        returned.
    formats : sequence of str or str, optional
        File formats to write each figure in: any of "png", "svg", "pdf" (or one string
        "png,svg"). Ignored when ``folder`` is None.
    dpi : float, optional
        PNG resolution, dots per inch (default :data:`omms.figures.draw.DPI`, a print
        resolution); SVG and PDF are vector files.
    claims : list of dict, optional
        The run's claims (omms.analysis.claims), whose bounds and expected values the
        figures draw; computed when not given.
    names : iterable of str, optional
        Only these figures (stems, :data:`FIGURE_STEMS`: ``["fig15_u", "fig26_wheel_speeds"]``);
        None: all that apply to the run.

    Returns
    -------
    dict of str to matplotlib.figure.Figure, or list of str
        With ``folder`` None, ``{stem: Figure}`` ("fig15_u": ...), pyplot-free Figures
        with an Agg canvas; otherwise the file names written, relative to ``folder``
        ("fig15_u.png", "fig15_u.svg", ...).

    Raises
    ------
    omms.config.ConfigError
        ``formats``: an unknown or empty format list; ``names``: a name that is no figure.
    """
    formats = check_formats(formats)
    if names is not None:
        names = set(names)
        unknown = sorted(names - set(FIGURE_STEMS))
        if unknown:
            raise ConfigError("names", f"no figure named {', '.join(unknown)}; the figures: "
                              + ", ".join(FIGURE_STEMS))
    ctx = Context.of(result, claims)
    chosen = [(stem, build) for stem, build in _builders(ctx)
              if names is None or stem in names]
    if folder is None:
        return {stem: build() for stem, build in chosen}
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    written = []
    for stem, build in chosen:
        # one figure at a time: drawn, written, dropped
        written += save(build(), folder, stem, formats, dpi=dpi)
    return written
