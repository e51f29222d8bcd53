"""The interactive (plotly) figures of runs, drawn from the one declaration of the
figures that the PNGs draw too (omms.figures.spec): Figs. 10-27 (:data:`TIME_FIGURES`)
and, for a run whose sensors or observer make them differ, measured against true
(omms.figures.sensing).

For each panel of a figure: the traces (long ones reduced per bin to their min and max,
omms.figures.draw.envelope, two curves with a band between them, so that chattering
keeps its full range on screen), each trace's claim-window average where the spec asks
for one, the guides of its claim (omms.figures.guides: a bound, an expected value, a
tolerance band, the instant a claim starts, where it averages...) and the detail axes on
the right (an excerpt of raw samples, ``|x|`` after the transient on a log scale,
measured minus true). Each guide is a plotly shape named after its role ("bound",
"expected", "tolerance", "transient", ...: the ``gid`` of the PNG's artist), each trace
carries its role in ``meta`` ("signal", "average", "detail", a guide's role, "legend"
for a legend entry), so that a reader of the page, or a test, finds what a claim is
judged against.

Several runs overlaid (:func:`overlay_figure`): one panel per trace, one colour per run,
each run's average, and the guides that are the same for every run.
"""
from __future__ import annotations

import base64
import functools
import math

import numpy as np
from markupsafe import escape

from .. import analysis
from ..figures.draw import darker, envelope, window_note, window_rows
from ..figures.guides import Band, Level, Mark, Span, Steps, step_xy
from ..figures.sensing import SENSOR_FIGURES
from ..figures.spec import (TIME_FIGURES, Context, Difference, Excerpt, Panel, Tail, TimeFigure,
                            bin_max, excerpt_rows, panel_guides, resolve_colours, tail_bin)
from .labels import css_colour, css_rgba, dash, html_label
from .page import COLOURS, plotly_typed_arrays

__all__ = ["FIGURES", "MAX_POINTS", "MIN_POINTS", "POINT_BUDGET", "figures_of", "run_figure",
           "overlay_figure", "points_per_trace", "count_signals", "typed", "figure_id"]

#: Every figure a run page may draw, in the paper's order: the spec's.
FIGURES: tuple[TimeFigure, ...] = TIME_FIGURES + SENSOR_FIGURES
#: Most points per trace of a single run (min and max curves together: 2,000 bins).
MAX_POINTS = 4000
#: Fewest points per trace, however many runs are overlaid.
MIN_POINTS = 400
#: Points (x, y pairs) of all traces of a page together: about 3.4 MB as base64
#: float32, which keeps a page under ~10 MB with plotly.js (4.8 MB).
POINT_BUDGET = 320_000
#: Share of the figure's width taken by the main axes when a panel has a detail.
_MAIN, _SIDE = (0.0, 0.70), (0.77, 1.0)


def figures_of(result) -> list[TimeFigure]:
    """The figures the spec draws for ``result`` (as omms.figures.build does)."""
    return [f for f in FIGURES if f.applies is None or f.applies(result)]


def figure_id(fig: TimeFigure) -> str:
    """The page element of a figure: ``plot-fig15``, ``plot-sensors_eo``."""
    return f"plot-{fig.key}"


@functools.lru_cache(maxsize=1)
def _typed_arrays() -> bool:
    return plotly_typed_arrays()


def typed(x):
    """A plotly.js typed array (base64 little-endian float32): 5.3 characters a value
    against ~10 as JSON text; float32 keeps 7 digits, more than a screen shows. A list
    (NaN as null: a gap) for an older plotly.js."""
    a = np.asarray(x, "<f4")
    if not _typed_arrays():
        return [float(v) if math.isfinite(v) else None for v in a.tolist()]
    return {"dtype": "f4", "bdata": base64.b64encode(a.tobytes()).decode()}


def count_signals(figures, n_runs: int) -> int:
    """The traces of ``figures`` (an average counts as one) times ``n_runs``."""
    n = sum(len(p.traces) * (2 if p.average else 1) for f in figures for p in f.panels)
    return max(1, n * n_runs)


def points_per_trace(n_signals: int) -> int:
    """Points per trace that keep the page within :data:`POINT_BUDGET` (even: min/max)."""
    p = min(MAX_POINTS, max(MIN_POINTS, POINT_BUDGET // n_signals))
    return p - p % 2


def _stride(x: np.ndarray, points: int) -> np.ndarray:
    """Every k-th sample and the last (omms.figures.draw.plot_line): a smooth curve."""
    step = max(1, -(-x.size // points))
    return np.append(x[::step], x[-1]) if step > 1 and x.size else x


class _Axes:
    """One subplot's plotly axes, numbered from 1."""

    def __init__(self, n: int):
        self.n = n
        sx = "" if n == 1 else str(n)
        self.x, self.y, self.xkey, self.ykey = f"x{sx}", f"y{sx}", f"xaxis{sx}", f"yaxis{sx}"

    def on(self) -> dict:
        return {"xaxis": self.x, "yaxis": self.y}


class _Figure:
    """A plotly figure being built: traces, shapes, annotations, and the legend labels
    shown already (a guide's label once per figure)."""

    def __init__(self):
        self.data, self.shapes, self.annotations = [], [], []
        self._shown: set = set()

    def first(self, key) -> bool:
        """Whether ``key`` is new to the legend (and now shown)."""
        new = key not in self._shown
        self._shown.add(key)
        return new

    def key(self, label, ax: _Axes, line: dict, role: str) -> None:
        """A legend entry for a guide: an empty trace in its style."""
        if label is None or not self.first(("guide", str(label))):
            return
        self.data.append({"type": "scatter", "mode": "lines", "x": [None], "y": [None],
                          "name": html_label(label), "line": line, "hoverinfo": "skip",
                          "legendgroup": f"guide:{label}", "meta": f"legend:{role}",
                          **ax.on()})

    def signal(self, ax: _Axes, t, y, name: str, *, colour: str, points: int, group: str,
               opacity: float = 1.0, band: float = 0.3, meta: str = "signal",
               legend: bool = True) -> None:
        """One signal: the samples themselves when few, else the per-bin min and max
        curves with a light band between them."""
        t_lo, y_lo, t_hi, y_hi = envelope(t, y, points)
        line = {"type": "scatter", "mode": "lines", "name": name, "legendgroup": group,
                "showlegend": legend and self.first(("trace", group, name)), "meta": meta,
                "line": {"color": colour, "width": 1.2}, "opacity": opacity, **ax.on()}
        if y_lo is y:
            self.data.append(dict(line, x=typed(t), y=typed(y)))
            return
        self.data.append(dict(line, x=typed(t_lo), y=typed(y_lo),
                              hovertemplate="%{y:.4g} (bin min)"))
        self.data.append(dict(line, x=typed(t_hi), y=typed(y_hi), showlegend=False,
                              fill="tonexty", fillcolor=css_rgba(colour, band),
                              hovertemplate="%{y:.4g} (bin max)"))

    def average(self, ax: _Axes, t, y, name: str, *, colour: str, points: int, group: str,
                legend: bool = True) -> None:
        """A trace's moving average (what the claim bounds), dark, over its samples."""
        self.data.append({"type": "scatter", "mode": "lines", "name": name, "meta": "average",
                          "legendgroup": group, "showlegend": legend and self.first(name),
                          "line": {"color": colour, "width": 1.6}, "x": typed(_stride(t, points)),
                          "y": typed(_stride(y, points)),
                          "hovertemplate": "%{y:.4g} (average)", **ax.on()})

    def guides(self, guides, ax: _Axes, t_end: float | None) -> None:
        """``guides`` (display units, colours resolved) on ``ax``, as omms.figures.guides
        draws them: marks, steps and bands that start after ``t_end`` left out, spans
        and steps clipped at it."""
        for g in guides:
            if isinstance(g, Level):
                line = {"color": css_colour(g.colour), "dash": dash(g.style), "width": g.width}
                for y in ((g.y, -g.y) if g.symmetric and g.y != 0 else (g.y,)):
                    self.shapes.append({"type": "line", "name": g.role, "xref": f"{ax.x} domain",
                                        "yref": ax.y, "x0": 0, "x1": 1, "y0": y, "y1": y,
                                        "line": line, "layer": "above"})
                self.key(g.label, ax, line, g.role)
            elif isinstance(g, Band):
                if g.start is None or t_end is None:
                    x0, x1, xref = 0, 1, f"{ax.x} domain"
                elif g.start < t_end:
                    x0, x1, xref = g.start, t_end, ax.x
                else:
                    continue
                self.shapes.append({"type": "rect", "name": g.role, "xref": xref, "yref": ax.y,
                                    "x0": x0, "x1": x1, "y0": g.lo, "y1": g.hi, "layer": "below",
                                    "fillcolor": css_rgba(g.colour, g.alpha), "line": {"width": 0}})
                edge = {"color": css_colour(g.colour), "width": 0.8}
                self.shapes += [{"type": "line", "name": g.role, "xref": xref, "yref": ax.y,
                                 "x0": x0, "x1": x1, "y0": y, "y1": y, "line": edge,
                                 "layer": "above"} for y in (g.lo, g.hi)]
                self.key(g.label, ax, {"color": css_rgba(g.colour, 0.45), "width": 8}, g.role)
            elif isinstance(g, Mark):
                if t_end is not None and g.t > t_end:
                    continue
                line = {"color": css_colour(g.colour), "dash": dash(g.style), "width": g.width}
                self.shapes.append({"type": "line", "name": g.role, "xref": ax.x,
                                    "yref": f"{ax.y} domain", "x0": g.t, "x1": g.t, "y0": 0,
                                    "y1": 1, "line": line, "layer": "above"})
                self.key(g.label, ax, line, g.role)
            elif isinstance(g, Span):
                drawn = False
                for a, b in g.spans:
                    b = b if t_end is None else min(b, t_end)
                    if b > a:
                        self.shapes.append({"type": "rect", "name": g.role, "xref": ax.x,
                                            "yref": f"{ax.y} domain", "x0": a, "x1": b, "y0": 0,
                                            "y1": 1, "layer": "below", "line": {"width": 0},
                                            "fillcolor": css_rgba(g.colour, g.alpha)})
                        drawn = True
                if drawn:
                    self.key(g.label, ax, {"color": css_rgba(g.colour, 0.3), "width": 8}, g.role)
            elif isinstance(g, Steps):
                x, y = (list(map(float, v)) for v in step_xy(g.edges, g.values, t_end))
                if x:
                    line = {"color": css_colour(g.colour), "dash": dash(g.style), "width": g.width}
                    self.data.append({"type": "scatter", "mode": "lines", "x": x, "y": y,
                                      "name": html_label(g.label), "line": line, "meta": g.role,
                                      "legendgroup": f"guide:{g.label}",
                                      "showlegend": self.first(("guide", str(g.label))),
                                      "hovertemplate": "%{y:.4g}", **ax.on()})
            else:
                raise TypeError(f"not a guide: {g!r}")

    def note(self, ax: _Axes, text: str, y: float = 1.0) -> None:
        """A small title above (or, ``y`` 0.5, in the middle of) a subplot."""
        self.annotations.append({"text": text, "xref": f"{ax.x} domain",
                                 "yref": f"{ax.y} domain", "x": 0.5, "y": y,
                                 "yanchor": "bottom" if y >= 1 else "middle",
                                 "showarrow": False, "font": {"size": 11, "color": "#444"}})


def _colours(panel: Panel) -> list:
    """The matplotlib colour of each trace of ``panel`` (channel i: "C{i-1}")."""
    return [tr.colour or f"C{k % 10}" for k, tr in enumerate(panel.traces)]


def _drawable(ctx: Context, tr, rows) -> bool:
    """Whether the run logged ``tr`` (a column that exists, with a finite sample)."""
    return tr.column in ctx.result.columns and bool(np.isfinite(ctx.values(tr)[rows]).any())


def _detail(b: _Figure, panel: Panel, ctx: Context, rows, colours, guides, ax: _Axes,
            dax: _Axes, points: int) -> dict:
    """The detail of ``panel`` on ``dax`` (``ax``: its main axes); returns the layout
    additions of ``dax``'s axes, by key."""
    det, t_all = panel.detail, ctx.result.t
    drawn = [(tr, c) for tr, c in zip(panel.traces, colours) if _drawable(ctx, tr, slice(None))]
    if isinstance(det, Excerpt):
        ex = excerpt_rows(t_all, det)
        t = t_all[ex]
        for tr, c in drawn:
            name = html_label(tr.label)
            b.signal(dax, t, ctx.values(tr)[ex], name, colour=css_colour(c), points=points,
                     group=tr.column, opacity=0.6 if panel.average else 1.0, meta="detail",
                     legend=False)
            if panel.average:
                b.average(dax, t, ctx.average(tr)[ex], f"{name}, average",
                          colour=css_colour(darker(c)), points=points, group=tr.column,
                          legend=False)
        b.guides([g for g in guides if isinstance(g, (Level, Band))], dax, None)
        if t.size > 1:
            b.shapes.append({"type": "rect", "name": "excerpt", "xref": ax.x,
                             "yref": f"{ax.y} domain", "x0": float(t[0]), "x1": float(t[-1]),
                             "y0": 0, "y1": 1, "layer": "below", "line": {"width": 0},
                             "fillcolor": "rgba(128,128,128,0.15)"})
        b.note(dax, f"excerpt {t[0]:.4g}-{t[-1]:.4g} s")
        return {}
    if isinstance(det, Tail):
        late = t_all >= det.start
        if not late.any():
            # an empty trace makes the subplot (a placeholder, as the PNG's)
            b.data.append({"type": "scatter", "mode": "lines", "x": [], "y": [],
                           "showlegend": False, "hoverinfo": "skip", "meta": "placeholder",
                           **dax.on()})
            b.note(dax, f"the run ends before {det.start:g} s", 0.5)
            bare = {"showticklabels": False, "showgrid": False, "zeroline": False,
                    "range": [0, 1]}
            return {dax.ykey: bare, dax.xkey: dict(bare, title={"text": ""})}
        t = t_all[late]
        size = tail_bin(t, det)
        for tr, c in drawn:
            tb, yb = bin_max(t, np.abs(ctx.values(tr)[late]), size)
            b.data.append({"type": "scatter", "mode": "lines", "name": html_label(tr.label),
                           "showlegend": False, "legendgroup": tr.column, "meta": "detail",
                           "line": {"color": css_colour(c), "width": 1.0}, "x": typed(tb),
                           "y": typed(yb), "hovertemplate": "%{y:.3g}", **dax.on()})
        b.guides([Level(abs(g.y), None, colour=g.colour, style=g.style) for g in guides
                  if isinstance(g, Level) and g.role == "bound"], dax, None)
        dt = float(t[min(size, t.size - 1)] - t[0]) if t.size > 1 else 0.0
        b.note(dax, f"max |x| per {dt:.2g} s, log" if size > 1 else "|x|, log")
        return {dax.ykey: {"type": "log"}}
    if isinstance(det, Difference):
        a, c = panel.traces[:2]
        t = t_all[rows]
        b.signal(dax, t, ctx.values(c)[rows] - ctx.values(a)[rows], html_label(det.label),
                 colour="#404040", points=points, group="difference", meta="detail", legend=False)
        b.note(dax, html_label(det.label))
        return {}
    raise TypeError(f"not a detail: {det!r}")       # pragma: no cover


def _layout(title: str, ylabels: list, details: list[int], height_per: int,
            legend_names: list) -> dict:
    """Panels stacked on one shared time axis; the detail axes (of the panels whose
    indices ``details`` lists) in a narrow column on the right, numbered after them."""
    n = len(ylabels)
    gap = 0.05 if n > 1 else 0.0
    h = (1.0 - gap * (n - 1)) / n
    # Rows of the horizontal legend above the panels, at ~7 px a character on ~1,100 px.
    rows = max(1, -(-sum(40 + 7 * len(str(s)) for s in legend_names) // 1100))
    top = 40 + 22 * rows
    lay = {"title": {"text": title, "x": 0.01, "y": 1.0, "yref": "container", "yanchor": "top",
                     "pad": {"t": 10}, "font": {"size": 15}},
           "height": 70 + top + height_per * n, "hovermode": "x", "plot_bgcolor": "#fafafa",
           "margin": {"l": 70, "r": 20, "t": top, "b": 45},
           "legend": {"orientation": "h", "x": 0.0, "xanchor": "left", "y": 1.0,
                      "yanchor": "bottom"}}
    main = _MAIN if details else (0.0, 1.0)
    for k in range(1, n + 1):
        ax, top_k = _Axes(k), 1.0 - (k - 1) * (h + gap)
        dom = [max(0.0, top_k - h), top_k]
        lay[ax.ykey] = {"domain": dom, "title": {"text": ylabels[k - 1]}, "anchor": ax.x,
                        "zeroline": True, "gridcolor": "#ddd"}
        lay[ax.xkey] = {"domain": list(main), "anchor": ax.y, "showticklabels": k == n,
                        "gridcolor": "#ddd", **({} if k == 1 else {"matches": "x"}),
                        **({"title": {"text": "t [s]"}} if k == n else {})}
    for j, k in enumerate(details):
        d = _Axes(n + 1 + j)
        lay[d.ykey] = {"domain": lay[_Axes(k + 1).ykey]["domain"], "anchor": d.x,
                       "gridcolor": "#ddd"}
        lay[d.xkey] = {"domain": list(_SIDE), "anchor": d.y, "gridcolor": "#ddd",
                       **({} if j == 0 else {"matches": _Axes(n + 1).x}),
                       **({"title": {"text": "t [s]"}} if j == len(details) - 1 else {})}
    return lay


def _finish(fig: TimeFigure, b: _Figure, title: str, ylabels: list, details: list,
            height_per: int, extra_y: dict | None = None) -> dict:
    names = [t["name"] for t in b.data if t.get("showlegend", True) and t.get("name")]
    lay = _layout(title, ylabels, details, height_per, names)
    for key, more in (extra_y or {}).items():
        lay[key].update(more)
    lay["shapes"], lay["annotations"] = b.shapes, b.annotations
    return {"id": figure_id(fig), "data": b.data, "layout": lay}


def run_figure(fig: TimeFigure, ctx: Context, points: int) -> dict | None:
    """One figure of one run as ``{id, data, layout}``; None if the run logged none of
    its signals."""
    res = ctx.result
    rows = window_rows(res.t, fig.window)
    t = res.t[rows]
    t_end = float(t[-1]) if t.size else None
    panels = [p for p in fig.panels if any(_drawable(ctx, tr, rows) for tr in p.traces)]
    if not panels:
        return None
    n = len(panels)
    details = [k for k, p in enumerate(panels) if p.detail is not None]
    b, ylabels, extra = _Figure(), [], {}
    for k, panel in enumerate(panels):
        ax = _Axes(k + 1)
        colours = _colours(panel)
        for tr, c in zip(panel.traces, colours):
            if not _drawable(ctx, tr, rows):
                continue
            name, hexc = html_label(tr.label), css_colour(c)
            if panel.average:
                # the raw samples light, their average (what the claim bounds) dark on top
                b.signal(ax, t, ctx.values(tr)[rows], name + " raw", colour=hexc, points=points,
                         group=tr.column, opacity=0.45, band=0.6)
                b.average(ax, t, ctx.average(tr)[rows],
                          f"{name}, {analysis.AVERAGE_WINDOW:g} s average",
                          colour=css_colour(darker(c)), points=points, group=tr.column)
            else:
                b.signal(ax, t, ctx.values(tr)[rows], name, colour=hexc, points=points,
                         group=tr.column)
        guides = panel_guides(ctx, panel, colours)
        b.guides(guides, ax, t_end)
        if panel.ylim is not None:
            lim = panel.ylim(ctx, panel)
            if lim is not None:
                extra[ax.ykey] = {"range": [float(lim[0]), float(lim[1])]}
        if panel.detail is not None:
            dax = _Axes(n + 1 + details.index(k))
            for key, more in _detail(b, panel, ctx, rows, colours, guides, ax, dax,
                                     points).items():
                extra.setdefault(key, {}).update(more)
        ylabels.append(html_label(panel.ylabel))
    title = html_label(fig.title) + window_note(t, fig.window)
    return _finish(fig, b, title, ylabels, details, 230, extra)


def _common_guides(ctxs, panel: Panel, i: int) -> list:
    """The guides of trace ``i`` of ``panel`` that every run has alike (a guide of
    another trace, one given that trace's index as its colour, left out), black where
    they took a trace's colour: in an overlay the colours are the runs'."""
    per_run = [panel_guides(c, panel) for c in ctxs]
    mine = [g for g in per_run[0] if not isinstance(getattr(g, "colour", None), int)
            or isinstance(g.colour, bool) or g.colour == i]
    same = [g for g in mine if all(g in other for other in per_run[1:])]
    return resolve_colours(same, ["k"])


def overlay_figure(fig: TimeFigure, ctxs: list, labels: list, points: int) -> dict | None:
    """A figure of several runs: one panel per trace, one colour per run (each run's
    average too where the spec draws one), the guides alike for every run."""
    b, ylabels = _Figure(), []
    for panel in fig.panels:
        for i, tr in enumerate(panel.traces):
            ax = _Axes(len(ylabels) + 1)
            ends = []
            for j, (ctx, label) in enumerate(zip(ctxs, labels)):
                res = ctx.result
                rows = window_rows(res.t, fig.window)
                if not _drawable(ctx, tr, rows):
                    continue
                colour, t = COLOURS[j % len(COLOURS)], res.t[rows]
                name = str(escape(label))
                b.signal(ax, t, ctx.values(tr)[rows], name, colour=colour, points=points,
                         group=f"run{j}", opacity=0.45 if panel.average else 1.0,
                         band=0.6 if panel.average else 0.3)
                if panel.average:
                    b.average(ax, t, ctx.average(tr)[rows], f"{name}, average",
                              colour=css_colour(darker(colour)), points=points, group=f"run{j}",
                              legend=False)
                ends.append(float(t[-1]))
            if not ends:
                continue
            b.guides(_common_guides(ctxs, panel, i), ax, max(ends))
            ylabels.append(f"{html_label(tr.label)} [{html_label(panel.unit)}]")
    if not ylabels:
        return None
    return _finish(fig, b, html_label(fig.title), ylabels, [], 170)
