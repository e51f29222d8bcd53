"""The time-series figures of a run (Figs. 10-27) drawn with matplotlib, from their one
declaration in omms.figures.spec (which this module re-exports: ``series.TIME_FIGURES``,
``series.Panel``, ...; the HTML report draws the same declaration, omms.html.plots).

:func:`render` draws one :class:`~omms.figures.spec.TimeFigure`: its panels stacked on a
shared time axis, each trace reduced to at most ``MAX_POINTS`` points by a per-bin
min/max envelope (omms.figures.draw.envelope, drawn as lower and upper curves with a
light band between them, so chattering signals keep their full range on screen), the
average over it where the panel asks for one, the guides of its claim
(omms.figures.guides.draw_guides) and the detail axes on its right.
"""
from __future__ import annotations

import numpy as np

from .. import analysis
from .draw import (
    darker,
    legend_above,
    new_figure,
    placeholder,
    plot_line,
    plot_trace,
    run_tag,
    window_note,
    window_rows,
)
from .guides import Band, Level, draw_guides
from .spec import (
    THETA_FROM_S,
    THETA_TOLERANCE_DEG,
    TIME_FIGURES,
    VE_FROM_S,
    VE_TOLERANCE,
    Context,
    Difference,
    Excerpt,
    Panel,
    Tail,
    TimeFigure,
    Trace,
    bin_max,
    excerpt_rows,
    panel_guides,
    tail_bin,
)

__all__ = ["Trace", "Panel", "TimeFigure", "Excerpt", "Tail", "Difference", "Context",
           "TIME_FIGURES", "render", "THETA_TOLERANCE_DEG", "THETA_FROM_S", "VE_TOLERANCE",
           "VE_FROM_S"]


def _draw_traces(ax, panel: Panel, ctx: Context, rows) -> list:
    """The panel's traces over ``rows``; returns their colours."""
    t = ctx.result.t[rows]
    colours = []
    for tr in panel.traces:
        y = ctx.values(tr)[rows]
        if panel.average:
            # the raw samples light, their average (what the claim bounds) dark on top
            c = plot_trace(ax, t, y, f"{tr.label} raw", colour=tr.colour, alpha=0.45,
                           band_alpha=0.6, lw=0.6)
            plot_line(ax, t, ctx.average(tr)[rows], color=darker(c), lw=1.4, zorder=3,
                      gid="average", label=f"{tr.label}, {analysis.AVERAGE_WINDOW:g} s average")
        else:
            c = plot_trace(ax, t, y, tr.label, colour=tr.colour)
        colours.append(c)
    return colours








def _draw_detail(dax, ax, panel: Panel, ctx: Context, rows, colours, guides) -> None:
    """The detail axes ``dax`` of ``panel`` (``ax``: its main axes)."""
    det = panel.detail
    t_all = ctx.result.t
    if isinstance(det, Excerpt):
        ex = excerpt_rows(t_all, det)
        t = t_all[ex]
        for tr, c in zip(panel.traces, colours):
            dax.plot(t, ctx.values(tr)[ex], color=c, lw=0.8, alpha=0.6 if panel.average else 1)
            if panel.average:
                dax.plot(t, ctx.average(tr)[ex], color=darker(c), lw=1.4, gid="average")
        draw_guides(dax, [g for g in guides if isinstance(g, (Level, Band))])
        if t.size > 1:
            dax.set_xlim(t[0], t[-1])
            # where the excerpt is, on the full-time axes
            ax.axvspan(t[0], t[-1], color="0.5", alpha=0.15, lw=0, gid="excerpt", zorder=0.4)
        dax.set_title(f"excerpt {t[0]:.4g}-{t[-1]:.4g} s", fontsize="small")
    elif isinstance(det, Tail):
        late = t_all >= det.start
        if not late.any():
            placeholder(dax, f"the run ends before {det.start:g} s")
            dax.set_title(f"|x| after {det.start:g} s", fontsize="small")
            return
        t = t_all[late]
        size = tail_bin(t, det)
        for tr, c in zip(panel.traces, colours):
            tb, yb = bin_max(t, np.abs(ctx.values(tr)[late]), size)
            dax.plot(tb, yb, color=c, lw=0.9)
        bounds = [g for g in guides if isinstance(g, Level) and g.role == "bound"]
        draw_guides(dax, [Level(abs(g.y), None, colour=g.colour, style=g.style)
                          for g in bounds])
        dax.set_yscale("log", nonpositive="mask")
        if t.size > 1:
            dax.set_xlim(t[0], t[-1])
        dt = float(t[min(size, t.size - 1)] - t[0]) if t.size > 1 else 0.0
        dax.set_title(f"max |x| per {dt:.2g} s, log" if size > 1 else "|x|, log",
                      fontsize="small")
    elif isinstance(det, Difference):
        a, b = panel.traces[:2]
        t = t_all[rows]
        plot_trace(dax, t, ctx.values(b)[rows] - ctx.values(a)[rows], det.label,
                   colour="0.25")
        if t.size > 1:
            dax.set_xlim(t[0], t[-1])
        dax.set_title(det.label, fontsize="small")
    dax.grid(True, alpha=0.4)
    dax.tick_params(labelsize="small")


def render(spec: TimeFigure, ctx: Context):
    """Draw one :class:`TimeFigure` of ``ctx``'s run; returns the matplotlib Figure."""
    result = ctx.result
    rows = window_rows(result.t, spec.window)
    t = result.t[rows]
    n = len(spec.panels)
    detail = any(p.detail is not None for p in spec.panels)
    fig, axes, details = new_figure(n, detail, legends_above=True)
    t_end = float(t[-1]) if t.size else None
    for k, (ax, dax, panel) in enumerate(zip(axes, details, spec.panels)):
        # named, for a reader of the SVG and for the tests: "panel0", "detail0:excerpt"
        ax.set_gid(f"panel{k}")
        if dax is not None and panel.detail is not None:
            dax.set_gid(f"detail{k}:{type(panel.detail).__name__.lower()}")
        colours = _draw_traces(ax, panel, ctx, rows)
        guides = panel_guides(ctx, panel, colours)
        draw_guides(ax, guides, t_end)
        if panel.ylim is not None:
            lim = panel.ylim(ctx, panel)
            if lim is not None:
                ax.set_ylim(*lim)
        if dax is not None:
            if panel.detail is None:
                dax.set_visible(False)
            else:
                _draw_detail(dax, ax, panel, ctx, rows, colours, guides)
        ax.set_ylabel(panel.ylabel)
        ax.grid(True, alpha=0.4)
        legend_above(ax)
    if t.size > 1:
        axes[-1].set_xlim(t[0], t[-1])
    axes[-1].set_xlabel("t [s]")
    if detail:
        for dax, panel in zip(details[::-1], spec.panels[::-1]):
            if panel.detail is not None:
                dax.set_xlabel("t [s]", fontsize="small")
                break
    fig.suptitle(f"{spec.title}{window_note(t, spec.window)}  {run_tag(result)}")
    return fig
