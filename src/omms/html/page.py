"""What every page shares: the templates (jinja2), the static files (CSS, JS), the
number formats, the table cells, and :func:`render_page`, which puts a page together.

A page is a :class:`Page`: a title, a subtitle, :class:`Section` s (each a template under
``templates/sections/`` and the data it shows) and the plotly figures its signals need
(``figures``; none on the batch, comparison and tuning pages, whose few charts are inline
SVG, omms.html.svg). plotly.js (4.8 MB, from the ``plotly`` package) is embedded only in
a page that has plotly figures; every page is one self-contained file that fetches
nothing.
"""
from __future__ import annotations

import datetime
import json
import math
from dataclasses import dataclass, field
from importlib import resources

import jinja2
from markupsafe import Markup

from .._version import __version__
from ..config import ConfigError, install_hint

try:                                   # the html extra: needed by the pages that plot signals
    from plotly.offline import get_plotlyjs, get_plotlyjs_version
except ImportError:                    # pragma: no cover
    get_plotlyjs = get_plotlyjs_version = None

__all__ = ["Page", "Section", "Cell", "render_page", "fmt", "number", "holds_cell",
           "COLOURS", "MM", "DEG", "plotly_typed_arrays"]

MM = 1e3
DEG = 180.0 / math.pi
#: Trace colours (matplotlib's tab10, as omms's PNG figures).
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")

_ENV = jinja2.Environment(loader=jinja2.PackageLoader("omms.html", "templates"),
                          autoescape=True, trim_blocks=True, lstrip_blocks=True,
                          undefined=jinja2.StrictUndefined, keep_trailing_newline=True)


@dataclass(frozen=True)
class Section:
    """One section of a page: its anchor ``id``, its ``heading``, the template that shows
    it (``sections/<template>.html.j2``) and that template's ``data``."""

    id: str
    heading: str
    template: str
    data: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Page:
    """A whole page: ``figures`` are plotly figures (``{id, data, layout}``) whose
    ``<div id=...>`` the sections hold; ``charts`` counts the inline SVG charts."""

    title: str
    subtitle: str
    sections: list
    figures: list = field(default_factory=list)
    charts: int = 0


@dataclass(frozen=True)
class Cell:
    """A table cell: ``text`` (escaped), in ``<code>`` if ``code``; ``cls`` the cell's
    class (yes, no, na); ``anchor`` an id on its text, ``href`` a link, ``colour`` a
    background swatch; ``html`` trusted markup in place of the text."""

    text: object = ""
    cls: str | None = None
    code: bool = False
    anchor: str | None = None
    href: str | None = None
    colour: str | None = None
    html: Markup | None = None


def fmt(v, digits: int = 4) -> str:
    """A value as the pages write it: 4 significant digits, "—" for none or NaN, yes/no
    for a bool, a list comma-separated."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "—" if not math.isfinite(v) else f"{v:.{digits}g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(fmt(x, digits) for x in v)
    return str(v)


def number(v) -> float | None:
    """``v`` as a finite float, None for anything else (a gap in a chart, "—" in a table)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def holds_cell(v) -> Cell:
    """Whether a claim or bound holds: green yes, red no, grey "not assessed" for None."""
    if v is None:
        return Cell("not assessed", "na")
    return Cell("yes", "yes") if v else Cell("no", "no")


_ENV.filters["fmt"] = fmt


def _static(name: str) -> str:
    return resources.files(__package__).joinpath("static", name).read_text(encoding="utf-8")


def _plotly_js() -> str:
    if get_plotlyjs is None:
        raise ConfigError("report", "the HTML page of a run plots its signals with plotly: "
                          + install_hint("html"))
    return get_plotlyjs()


def plotly_typed_arrays() -> bool:
    """Whether the embedded plotly.js reads base64 typed arrays (``{dtype, bdata}``:
    plotly.js 2.28, shipped from plotly 5.19 on)."""
    if get_plotlyjs_version is None:   # pragma: no cover
        return False
    try:
        return tuple(int(p) for p in get_plotlyjs_version().split(".")[:2]) >= (2, 28)
    except ValueError:                 # pragma: no cover - an unusual version string
        return False


def render_page(page: Page) -> str:
    """The page's HTML text (``templates/page.html.j2``)."""
    # "</" inside the JSON would end the script element: written as "<\/".
    blob = json.dumps(page.figures, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    when = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    plotly = bool(page.figures)
    return _ENV.get_template("page.html.j2").render(
        page=page, version=__version__, when=when, css=Markup(_static("report.css")),
        plotly=plotly, plotly_js=Markup(_plotly_js()) if plotly else "",
        figures_json=Markup(blob), js=Markup(_static("plots.js")) if plotly else "")
