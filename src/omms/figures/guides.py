"""Guides drawn over the signals: the bounds, expected values and instants a claim checks.

A figure shows what its claim (omms.analysis.claims) tests: a horizontal :class:`Level`
for a bound or an expected value, a :class:`Band` for a tolerance around one, a vertical
:class:`Mark` for an instant (the end of the transient, a settling-time limit, a path
junction), a :class:`Span` for a stretch of time (where a claim averages) and
:class:`Steps` for a value that changes from one path segment to the next (the steady
wheel speeds). All values are in the panel's display units and times in s.

Each artist drawn carries the guide's ``role`` as its matplotlib ``gid`` ("bound",
"expected", "paper", "transient", "junction"...), so that a test, or a reader of the SVG,
finds the line a claim is judged against.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Level", "Band", "Mark", "Span", "Steps", "Guide", "draw_guides", "step_xy", "BOUND"]

#: Colour of a claim's bound or tolerance.
BOUND = "tab:red"


@dataclass(frozen=True)
class Level:
    """A horizontal line at ``y`` (display units), at ``-y`` too if ``symmetric``."""

    y: float
    label: str | None
    role: str = "bound"
    symmetric: bool = False
    colour: object = BOUND
    style: str = "--"
    width: float = 1.1


@dataclass(frozen=True)
class Band:
    """A horizontal band from ``lo`` to ``hi`` (display units): a tolerance; from time
    ``start`` (s) on, or over the whole axes for None."""

    lo: float
    hi: float
    label: str
    role: str = "tolerance"
    colour: object = BOUND
    alpha: float = 0.2
    start: float | None = None


@dataclass(frozen=True)
class Mark:
    """A vertical line at time ``t`` (s); ``label`` None leaves it out of the legend."""

    t: float
    label: str | None
    role: str = "mark"
    colour: object = "0.35"
    style: str = ":"
    width: float = 1.2


@dataclass(frozen=True)
class Span:
    """Stretches of time ``spans = ((t0, t1), ...)`` (s), shaded."""

    spans: tuple
    label: str
    role: str = "window"
    colour: object = "tab:green"
    alpha: float = 0.08


@dataclass(frozen=True)
class Steps:
    """A value constant on each of the intervals ``edges[k]..edges[k + 1]`` (s): ``values[k]``
    (display units), drawn as a step line."""

    edges: tuple
    values: tuple
    label: str
    role: str = "expected"
    colour: object = "k"
    style: str = "--"
    width: float = 1.3


Guide = Level | Band | Mark | Span | Steps


def draw_guides(ax, guides, t_end: float | None = None) -> None:
    """Draw ``guides`` on ``ax``; marks and steps after ``t_end`` (s) are left out, so that
    they do not stretch the time axis past the run."""
    for g in guides:
        if isinstance(g, Level):
            for k, y in enumerate((g.y, -g.y) if g.symmetric and g.y != 0 else (g.y,)):
                ax.axhline(y, color=g.colour, ls=g.style, lw=g.width, gid=g.role, zorder=4,
                           label=g.label if k == 0 else None)
        elif isinstance(g, Band):
            # a light fill and thin edges: the fill alone vanishes under a dense trace
            if g.start is None or t_end is None:
                ax.axhspan(g.lo, g.hi, facecolor=g.colour, alpha=g.alpha, lw=0, gid=g.role,
                           label=g.label, zorder=1)
                for y in (g.lo, g.hi):
                    ax.axhline(y, color=g.colour, lw=0.8, gid=g.role, zorder=4)
            elif g.start < t_end:
                ax.fill_between([g.start, t_end], g.lo, g.hi, facecolor=g.colour,
                                alpha=g.alpha, lw=0, gid=g.role, label=g.label, zorder=1)
                ax.hlines((g.lo, g.hi), g.start, t_end, colors=g.colour, lw=0.8, gid=g.role,
                          zorder=4)
        elif isinstance(g, Mark):
            if t_end is None or g.t <= t_end:
                ax.axvline(g.t, color=g.colour, ls=g.style, lw=g.width, gid=g.role,
                           label=g.label, zorder=4)
        elif isinstance(g, Span):
            first = True
            for a, b in g.spans:
                if t_end is not None:
                    b = min(b, t_end)
                if b > a:
                    ax.axvspan(a, b, color=g.colour, alpha=g.alpha, lw=0, gid=g.role,
                               label=g.label if first else None, zorder=0.5)
                    first = False
        elif isinstance(g, Steps):
            x, y = step_xy(g.edges, g.values, t_end)
            if x.size:
                ax.plot(x, y, color=g.colour, ls=g.style, lw=g.width, gid=g.role,
                        label=g.label, zorder=4)
        else:
            raise TypeError(f"not a guide: {g!r}")


def step_xy(edges, values, t_end):
    """The vertices of a step line: each value held from its interval's start to its end,
    clipped at ``t_end``."""
    xs, ys = [], []
    for a, b, v in zip(edges[:-1], edges[1:], values):
        if t_end is not None:
            if a >= t_end:
                break
            b = min(b, t_end)
        xs += [a, b]
        ys += [v, v]
    return np.asarray(xs, float), np.asarray(ys, float)
