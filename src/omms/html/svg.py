"""Small charts as inline SVG, for the pages that need a table and a few charts (a batch,
a comparison, a tuning study) and not 4.8 MB of plotly.js: markers, lines, grouped
bars, horizontal bars and histograms, on linear, log or category axes, with reference
lines, a legend, a tooltip per point (its ``<title>``) and, where given, a link per point.

A chart is declared as a :class:`Chart` of :class:`Axes` (side by side) of
:class:`Series` and :class:`Ref` lines; :func:`layout` places everything in pixels, and
``templates/chart.svg.j2`` writes the elements. The values stay on the elements
(``data-x``, ``data-y``; an axes' ``data-*`` its ranges and pixel box; a series'
``data-name``), so that a reader of the page, or a test, can check what is drawn where.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .labels import sub_parts
from .page import COLOURS

__all__ = ["Series", "Ref", "Axes", "Chart", "layout", "WIDTH"]

#: Width of every chart's drawing (px; scaled to the page's width by CSS).
WIDTH = 960
_CHAR = 6.6                            # px per character of 12 px text (an estimate)
_ROW = 18                              # px per legend row


@dataclass
class Series:
    """One data series. ``kind``: "markers", "line" (``step``: held until the next x),
    "bars" (``x`` categories, grouped with the axes' other bars), "hbars" (``y``
    categories, ``x`` values) or "hist" (``x`` the bin edges, ``y`` the counts).
    ``tips`` and ``links``: a tooltip and a link target per point (or None)."""

    name: str
    x: list
    y: list
    kind: str = "markers"
    colour: str = COLOURS[0]
    symbol: str = "circle"             # circle, x, x-open, star
    size: float = 8.0
    width: float = 1.5
    dash: str = ""                     # "", "dash", "dot"
    step: bool = False
    tips: list | None = None
    links: list | None = None
    legend: bool = True


@dataclass
class Ref:
    """A reference line across the axes at ``value``: horizontal for ``axis`` "y",
    vertical for "x"; ``name`` its legend entry ("": none)."""

    value: float
    axis: str = "y"
    colour: str = "#000"
    dash: str = "dash"
    width: float = 1.5
    name: str = ""


@dataclass
class Axes:
    """One plot area: its series and reference lines, axis titles, log scales; ``xint``:
    ticks on integers only (trial numbers)."""

    series: list
    refs: list = field(default_factory=list)
    xlabel: str = ""
    ylabel: str = ""
    xlog: bool = False
    ylog: bool = False
    xint: bool = False


@dataclass
class Chart:
    """A chart: ``axes`` side by side under one title and one legend; ``height`` px."""

    id: str
    title: str
    axes: list
    height: int = 380


_DASHES = {"": None, "solid": None, "dash": "6,4", "dot": "2,3", "dashdot": "6,3,2,3"}


def _num(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def _nice(span: float) -> float:
    """A round step (1, 2, 2.5 or 5 times a power of 10) near ``span``."""
    if span <= 0 or not math.isfinite(span):
        return 1.0
    e = math.floor(math.log10(span))
    f = span / 10 ** e
    return (1 if f < 1.5 else 2 if f < 2.25 else 2.5 if f < 3.5 else 5 if f < 7.5 else 10) * 10 ** e


def _tick_text(v: float, step: float) -> str:
    """A tick's label with the digits its step needs (0.1 mm steps on 1.053 mm: 1.0531)."""
    if abs(v) < step * 1e-9:
        return "0"
    e = math.floor(math.log10(step) + 1e-12)
    if 1e-4 <= abs(v) < 1e6:
        # 2.5 x 10^e needs one decimal more than 1, 2 or 5 x 10^e
        dec = max(0, -e + (1 if round(step / 10 ** e, 6) == 2.5 else 0))
        return f"{v:.{dec}f}"
    digits = max(1, math.floor(math.log10(abs(v))) - e + 1)
    return f"{v:.{min(digits, 12)}g}"


class _Scale:
    """Values to pixels along one axis: linear, log10 or categories (a band each)."""

    def __init__(self, values, log: bool, p0: float, p1: float, *, categories=None,
                 zero: bool = False, integer: bool = False):
        self.log, self.p0, self.p1, self.categories = log, p0, p1, categories
        self.integer = integer
        if categories is not None:
            self.lo, self.hi = 0.0, float(len(categories))
            return
        vs = [v for v in (_num(x) for x in values) if v is not None and (v > 0 or not log)]
        if zero and not log:
            vs.append(0.0)
        if not vs:
            lo, hi = (1.0, 10.0) if log else (0.0, 1.0)
        else:
            lo, hi = min(vs), max(vs)
        if log:
            lo, hi = math.log10(lo), math.log10(hi)
        if hi - lo <= abs(hi) * 1e-12 or hi == lo:
            pad = 0.5 if log else (abs(lo) * 0.1 or 0.5)
            lo, hi = lo - pad, hi + pad
        else:
            pad = 0.05 * (hi - lo)
            lo_pad = 0.0 if (zero and not log and lo == 0.0) else pad
            lo, hi = lo - lo_pad, hi + pad
        self.lo, self.hi = lo, hi      # log10 of the values on a log axis

    def f(self, v) -> float | None:
        """``v`` in the axis' own units (log10 on a log axis; None: not drawable)."""
        if self.categories is not None:
            return self.categories.index(v) + 0.5 if v in self.categories else None
        v = _num(v)
        if v is None or (self.log and v <= 0):
            return None
        return math.log10(v) if self.log else v

    def __call__(self, v) -> float | None:
        u = self.f(v)
        if u is None:
            return None
        return self.p0 + (u - self.lo) / (self.hi - self.lo) * (self.p1 - self.p0)

    def band(self) -> float:
        """A category's width in pixels."""
        return abs(self.p1 - self.p0) / max(1, len(self.categories or ()))

    def ticks(self, across: bool) -> list[tuple[float, str]]:
        """``[(pixel, label)]``: as many as fit along the axis (``across``: the labels
        side by side, an x axis; else stacked, a y axis)."""
        if self.categories is not None:
            return [(self(c), str(c)) for c in self.categories]
        room = abs(self.p1 - self.p0)
        for n in (6, 5, 4, 3, 2, 1):
            out = self._ticks(n)
            need = (max((len(s) for _, s in out), default=0) * _CHAR + 10 if across else 20)
            if need * len(out) <= room or n == 1:
                return [(self(v), s) for v, s in out]
        return []                      # pragma: no cover - n == 1 returns

    def _ticks(self, n: int) -> list[tuple[float, str]]:
        """About ``n`` round values in the axis' range and their labels."""
        if self.log:
            out = []
            for e in range(math.floor(self.lo), math.ceil(self.hi) + 1):
                for m in (1, 2, 5):
                    u = e + math.log10(m)
                    if self.lo <= u <= self.hi and (m == 1 or self.hi - self.lo < n / 2.4):
                        out.append((10 ** u, f"{10 ** u:g}"))
            if len(out) > n + 1:
                every = -(-len(out) // n)
                out = out[::every]
            if len(out) >= 2:
                return out
            lo, hi = 10 ** self.lo, 10 ** self.hi
        else:
            lo, hi = self.lo, self.hi
        step = _nice((hi - lo) / n)
        if self.integer:
            step = max(1.0, round(step))
        vals = [k * step for k in range(math.ceil(lo / step), math.floor(hi / step) + 1)]
        return [(v, _tick_text(v, step)) for v in vals if v > 0 or not self.log]

    def data(self) -> dict:
        return {"lo": self.lo, "hi": self.hi, "p0": self.p0, "p1": self.p1}


def _symbol(symbol: str, cx: float, cy: float, size: float) -> str:
    """The path of a marker of diameter ``size`` at (cx, cy)."""
    r = size / 2
    if symbol in ("x", "x-open"):
        return (f"M{cx - r:.1f},{cy - r:.1f}L{cx + r:.1f},{cy + r:.1f}"
                f"M{cx - r:.1f},{cy + r:.1f}L{cx + r:.1f},{cy - r:.1f}")
    if symbol == "star":
        pts = []
        for k in range(10):
            a = math.pi / 2 + k * math.pi / 5
            q = r if k % 2 == 0 else r * 0.45
            pts.append(f"{cx + q * math.cos(a):.1f},{cy - q * math.sin(a):.1f}")
        return "M" + "L".join(pts) + "Z"
    return (f"M{cx - r:.1f},{cy:.1f}a{r:.1f},{r:.1f} 0 1,0 {2 * r:.1f},0"
            f"a{r:.1f},{r:.1f} 0 1,0 {-2 * r:.1f},0Z")


def _line_path(xs, ys, sx: _Scale, sy: _Scale, step: bool) -> str:
    """A polyline through the drawable points; a gap where a value is missing."""
    out, pen = [], False
    prev_y = None
    for x, y in zip(xs, ys):
        px, py = sx(x), sy(y)
        if px is None or py is None:
            pen = False
            continue
        if not pen:
            out.append(f"M{px:.1f},{py:.1f}")
        elif step:
            out.append(f"H{px:.1f}V{py:.1f}" if prev_y is not None else f"L{px:.1f},{py:.1f}")
        else:
            out.append(f"L{px:.1f},{py:.1f}")
        pen, prev_y = True, py
    return "".join(out)


def _categories(values) -> list:
    seen = []
    for v in values:
        if v is not None and v not in seen:
            seen.append(v)
    return seen


def _legend(chart: Chart) -> tuple[list[dict], int]:
    """The legend's entries (each at its ``x``, ``y`` from the legend's top, with its
    sample drawn around (12, -4)) and its number of rows."""
    entries, names = [], set()
    for ax in chart.axes:
        for s in ax.series:
            if s.legend and s.name and s.name not in names:
                names.add(s.name)
                entries.append({"name": s.name, "colour": s.colour, "kind": s.kind,
                                "symbol": s.symbol, "dash": _DASHES.get(s.dash), "width": s.width})
        for r in ax.refs:
            if r.name and r.name not in names:
                names.add(r.name)
                entries.append({"name": r.name, "colour": r.colour, "kind": "line",
                                "symbol": "", "dash": _DASHES.get(r.dash), "width": r.width})
    x, y, rows = 12.0, 0.0, 1 if entries else 0
    for e in entries:
        w = 34 + _CHAR * len(e["name"]) + 14
        if x + w > WIDTH - 12 and x > 12:
            x, y, rows = 12.0, y + _ROW, rows + 1
        e.update(x=x, y=y, parts=sub_parts(e["name"]))
        e["path"] = _symbol(e["symbol"], 12, -4, 8) if e["kind"] == "markers" else ""
        x += w
    return entries, rows


def _axes_layout(ax: Axes, box: dict, clip: str) -> dict:
    """One plot area in pixels: scales, grid, ticks, series elements, reference lines."""
    left, top, w, h = box["left"], box["top"], box["width"], box["height"]
    kinds = {s.kind for s in ax.series}
    xcat = ycat = None
    if kinds & {"bars"} or any(isinstance(v, str) for s in ax.series if s.kind == "markers"
                               for v in s.x):
        xcat = _categories(v for s in ax.series for v in s.x)
    if "hbars" in kinds:
        ycat = _categories(v for s in ax.series for v in s.y)
    xs, ys = [], []
    for s in ax.series:
        if s.kind == "hist":
            xs += list(s.x)
            ys += list(s.y)
        else:
            xs += [] if xcat else list(s.x)
            ys += [] if ycat else list(s.y)
    xs += [r.value for r in ax.refs if r.axis == "x"]
    ys += [r.value for r in ax.refs if r.axis == "y"]
    sx = _Scale(xs, ax.xlog, left, left + w, categories=xcat, zero="hbars" in kinds,
                integer=ax.xint)
    sy = _Scale(ys, ax.ylog, top + h, top, categories=ycat, zero=bool(kinds & {"bars", "hist"}),
                integer="hist" in kinds)
    grid, ticks = [], []
    for px, text in sx.ticks(True):
        if xcat is None:
            grid.append((px, top, px, top + h))
        ticks.append({"x": px, "y": top + h + 15, "anchor": "middle", "parts": sub_parts(text)})
    for py, text in sy.ticks(False):
        if ycat is None:
            grid.append((left, py, left + w, py))
        ticks.append({"x": left - 6, "y": py + 4, "anchor": "end", "parts": sub_parts(text)})
    series = []
    bars = [s for s in ax.series if s.kind == "bars"]
    for s in ax.series:
        els = []
        if s.kind == "markers":
            for k, (x, y) in enumerate(zip(s.x, s.y)):
                px, py = sx(x), sy(y)
                if px is not None and py is not None:
                    els.append({"d": _symbol(s.symbol, px, py, s.size), "x": x, "y": y,
                                "tip": s.tips[k] if s.tips else None,
                                "href": s.links[k] if s.links else None})
        elif s.kind == "line":
            els.append({"d": _line_path(s.x, s.y, sx, sy, s.step), "x": list(s.x),
                        "y": list(s.y), "tip": None, "href": None})
        elif s.kind == "hist":
            base = sy(0.0) if not ax.ylog else top + h
            for k, n in enumerate(s.y):
                x0, x1, py = sx(s.x[k]), sx(s.x[k + 1]), sy(n)
                if None in (x0, x1, py) or n <= 0:
                    continue
                els.append({"rect": (x0, py, max(0.5, x1 - x0 - 1), base - py),
                            "x": (s.x[k], s.x[k + 1]), "y": n,
                            "tip": s.tips[k] if s.tips else None, "href": None})
        elif s.kind == "bars":
            j, nb = bars.index(s), len(bars)
            bw = sx.band() * 0.8 / nb
            base = top + h if ax.ylog else sy(0.0)
            for k, (x, y) in enumerate(zip(s.x, s.y)):
                px, py = sx(x), sy(y)
                if px is None or py is None:
                    continue
                x0 = px - sx.band() * 0.4 + j * bw
                els.append({"rect": (x0, min(py, base), bw, abs(base - py)), "x": x, "y": y,
                            "tip": s.tips[k] if s.tips else None, "href": None})
        elif s.kind == "hbars":
            bh = sy.band() * 0.7
            base = sx(0.0)
            for k, (x, y) in enumerate(zip(s.x, s.y)):
                px, py = sx(x), sy(y)
                if px is None or py is None:
                    continue
                els.append({"rect": (min(px, base), py - bh / 2, abs(px - base), bh), "x": x,
                            "y": y, "tip": s.tips[k] if s.tips else None, "href": None})
        else:
            raise ValueError(f"unknown series kind {s.kind!r}")
        series.append({"name": s.name, "kind": s.kind, "colour": s.colour, "symbol": s.symbol,
                       "width": s.width, "dash": _DASHES.get(s.dash), "elements": els})
    refs = []
    for r in ax.refs:
        p = (sx if r.axis == "x" else sy)(r.value)
        if p is None:
            continue
        line = (p, top, p, top + h) if r.axis == "x" else (left, p, left + w, p)
        refs.append({"line": line, "value": r.value, "axis": r.axis, "name": r.name,
                     "colour": r.colour, "width": r.width, "dash": _DASHES.get(r.dash)})
    labels = []
    if ax.xlabel:
        labels.append({"x": left + w / 2, "y": top + h + 34, "anchor": "middle", "rotate": 0,
                       "parts": sub_parts(ax.xlabel)})
    if ax.ylabel:
        labels.append({"x": left - box["margin"] + 14, "y": top + h / 2, "anchor": "middle",
                       "rotate": -90, "parts": sub_parts(ax.ylabel)})
    return {"box": box, "clip": clip, "xlog": ax.xlog, "ylog": ax.ylog, "x": sx.data(),
            "y": sy.data(), "grid": grid, "ticks": ticks, "labels": labels,
            "series": series, "refs": refs, "empty": not any(s["elements"] for s in series)}


def layout(chart: Chart) -> dict:
    """``chart`` in pixels, for ``templates/chart.svg.j2``."""
    legend, rows = _legend(chart)
    top = 40 + rows * _ROW + (4 if rows else 0)
    bottom = 46 if any(a.xlabel for a in chart.axes) else 30
    n = len(chart.axes)
    margins = []
    for ax in chart.axes:
        cats = [str(v) for s in ax.series if s.kind == "hbars" for v in s.y]
        margins.append(max(64, 24 + _CHAR * max((len(c) for c in cats), default=0))
                       + (16 if ax.ylabel else 0))
    width = (WIDTH - 16 - sum(margins)) / n
    axes, left = [], 0.0
    for k, (ax, m) in enumerate(zip(chart.axes, margins)):
        left += m
        box = {"left": left, "top": top, "width": width, "height": chart.height - top - bottom,
               "margin": m}
        axes.append(_axes_layout(ax, box, f"{chart.id}-clip{k}"))
        left += width
    for e in legend:
        e["y"] += 46
    return {"id": chart.id, "width": WIDTH, "height": chart.height,
            "title": sub_parts(chart.title), "legend": legend, "axes": axes}
