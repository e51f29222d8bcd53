"""What every figure of omms shares: the envelope decimation, the figure grid, the files.

Only the object-oriented matplotlib API with the Agg canvas is used: no pyplot, no global
figure state, nothing left open; a figure is a plain :class:`matplotlib.figure.Figure`.
"""
from __future__ import annotations

import math
import os
import struct
import zlib

import numpy as np
from matplotlib import __version__ as mpl_version
from matplotlib import colors as mcolors
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from ..config import ConfigError
from ..model.kinds import RunStatus

__all__ = ["MAX_POINTS", "DPI", "FORMATS", "MM", "DEG", "envelope", "new_figure", "save",
           "write_png", "legend_above", "check_formats", "window_rows", "window_note",
           "run_tag", "plot_trace", "plot_line", "darker", "placeholder"]

#: Most points drawn per trace (per-bin min and max, so half as many bins).
MAX_POINTS = 4000
#: Resolution of the PNG files, dots per inch: a print resolution (an 8 in wide figure is
#: 1600 px). SVG and PDF are vector files; the resolution does not apply to them.
DPI = 200
#: The file formats make_figures writes on request (matplotlib's names).
FORMATS = ("png", "svg", "pdf")
#: zlib level of the PNG files (write_png).
PNG_COMPRESS = 3

MM = 1e3                  # m -> mm
DEG = 180.0 / math.pi     # rad -> deg
MARGINS_IN = (0.95, 0.25, 0.6, 0.5)    # left, right, bottom, top figure margins, inches
LEGEND_TOP_IN = 0.8                     # top margin with a legend above the first panel
PANEL_IN = 2.4                          # height of one stacked panel incl. gap, inches
GAP_IN = 0.5                            # gap between stacked panels (a legend row), inches
MAIN_IN = 6.8                           # width of the full-time axes, inches
DETAIL_IN = 2.5                         # width of a detail axes (excerpt, tail), inches
DETAIL_GAP_IN = 0.7                     # gap between the main and the detail axes, inches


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
# Figures and files
# ---------------------------------------------------------------------------

def new_figure(nrows: int = 1, detail: bool = False, width: float | None = None,
               height: float | None = None, *, legends_above: bool = False):
    """A pyplot-free Agg figure of ``nrows`` stacked panels, and its axes.

    Parameters
    ----------
    nrows : int
        Stacked panels; they share their time axis.
    detail : bool
        Whether each row has a narrow detail axes on the right (an excerpt of a few
        seconds, the tail after the transient...); the detail axes share their x axis.
    width, height : float, optional
        Figure size in inches; by default from the rows and columns.
    legends_above : bool
        Room above the first panel for its legend (:func:`legend_above`).

    Returns
    -------
    fig : Figure
    axes : list of Axes
        The main (left) axes, top to bottom.
    details : list of Axes or None
        The detail axes, or Nones when ``detail`` is False.

    Notes
    -----
    The margins are fixed in inches (no layout engine: it would cost an extra text-layout
    pass per figure).
    """
    left, right, bottom, top = MARGINS_IN
    if legends_above:
        top = LEGEND_TOP_IN
    if width is None:
        width = left + right + MAIN_IN + (DETAIL_GAP_IN + DETAIL_IN if detail else 0.0)
    if height is None:
        height = (1.1 + PANEL_IN * nrows if nrows > 1 else 4.5) + top - MARGINS_IN[3]
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    kw = dict(left=left / width, right=1.0 - right / width, bottom=bottom / height,
              top=1.0 - top / height, hspace=GAP_IN / (PANEL_IN - GAP_IN))
    if not detail:
        gs = fig.add_gridspec(nrows, 1, **kw)
        axes = [fig.add_subplot(gs[i, 0]) for i in range(nrows)]
        details = [None] * nrows
    else:
        gs = fig.add_gridspec(nrows, 2, width_ratios=(MAIN_IN, DETAIL_IN),
                              wspace=DETAIL_GAP_IN / ((MAIN_IN + DETAIL_IN) / 2), **kw)
        axes = [fig.add_subplot(gs[i, 0]) for i in range(nrows)]
        details = [fig.add_subplot(gs[i, 1]) for i in range(nrows)]
        for d in details[1:]:
            d.sharex(details[0])
    for a in axes[1:]:
        a.sharex(axes[0])
    for a in axes[:-1]:
        a.tick_params(labelbottom=False)
    return fig, axes, details


def check_formats(formats, field: str = "formats") -> tuple[str, ...]:
    """The figure file formats as a tuple of :data:`FORMATS` names, in the order given.

    ``formats`` is a sequence of names or one comma-separated string ("png,svg"); case
    and blanks are ignored, repeats dropped.

    Raises
    ------
    omms.config.ConfigError
        ``field``: an empty list or a name not in :data:`FORMATS`.
    """
    if isinstance(formats, str):
        formats = formats.split(",")
    names = []
    for f in formats:
        f = str(f).strip().lower().lstrip(".")
        if not f:
            continue             # "png," or "": an empty entry names nothing
        if f not in FORMATS:
            raise ConfigError(field, f"unknown figure format {f!r}; choose from "
                              + ", ".join(FORMATS) + " (comma-separated)")
        if f not in names:
            names.append(f)
    if not names:
        raise ConfigError(field, "no figure format given; choose from " + ", ".join(FORMATS))
    return tuple(names)


#: File metadata without the creation date, so that the same run writes the same bytes.
_METADATA = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}


def save(fig: Figure, folder: str, stem: str, formats=("png",), *, dpi: float = DPI) -> list[str]:
    """Write ``fig`` as ``stem.<format>`` for each of ``formats`` into ``folder``.

    PNG at ``dpi`` dots per inch (:func:`write_png`); SVG and PDF as vector files through
    matplotlib, without a creation date. Returns the file names written, relative to
    ``folder``.
    """
    names = []
    for fmt in formats:
        name = f"{stem}.{fmt}"
        path = os.path.join(folder, name)
        if fmt == "png":
            write_png(fig, path, dpi)
        else:
            fig.savefig(path, format=fmt, metadata=_METADATA[fmt])
        names.append(name)
    return names


def _chunk(tag: bytes, data: bytes) -> bytes:
    return (struct.pack(">I", len(data)) + tag + data
            + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))


def write_png(fig: Figure, path: str, dpi: float = DPI) -> None:
    """Render ``fig`` on its Agg canvas at ``dpi`` and write it as an 8-bit RGB PNG.

    Why not ``savefig``: at 200 dpi, PIL's PNG encoder (RGBA, a filter chosen per row)
    took longer than drawing the figure. A plot is mostly flat colour, which zlib
    compresses as well without the filters: rows unfiltered, RGB (the figure is opaque),
    zlib level :data:`PNG_COMPRESS` write the same pixels in a third of the time and in
    files no larger. The resolution is recorded in the ``pHYs`` chunk (pixels per metre).
    """
    old = fig.dpi
    fig.dpi = dpi
    try:
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
    finally:
        fig.dpi = old
    h, w = rgba.shape[:2]
    raw = np.empty((h, 1 + 3 * w), np.uint8)
    raw[:, 0] = 0                                   # filter type 0 (none) on every row
    raw[:, 1:] = rgba[:, :, :3].reshape(h, 3 * w)
    ppm = int(round(dpi / 0.0254))
    with open(path, "wb") as fh:
        fh.write(b"\x89PNG\r\n\x1a\n")
        fh.write(_chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)))
        fh.write(_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)))
        fh.write(_chunk(b"tEXt", b"Software\x00omms (matplotlib " + mpl_version.encode()
                        + b")"))
        fh.write(_chunk(b"IDAT", zlib.compress(raw.tobytes(), PNG_COMPRESS)))
        fh.write(_chunk(b"IEND", b""))


# ---------------------------------------------------------------------------
# Time windows and titles
# ---------------------------------------------------------------------------

def window_rows(t: np.ndarray, window: float | None) -> slice:
    """Rows with ``t <= t[0] + window`` (all rows for ``window=None``); never empty."""
    if window is None or t.size == 0:
        return slice(None)
    return slice(0, max(1, int(np.searchsorted(t, t[0] + window, side="right"))))


def window_note(t: np.ndarray, window: float | None) -> str:
    """Title suffix describing the plotted time span (s)."""
    if window is None:
        return ""
    span = float(t[-1] - t[0]) if t.size else 0.0
    if span + 1e-9 < window:
        return f" — first {span:g} s (run shorter than {window:g} s)"
    return f" — first {window:g} s"


def run_tag(result) -> str:
    """``[scenario name]``, flagged when the run stopped early."""
    if RunStatus.of(result.status) is RunStatus.COMPLETED:
        return f"[{result.scenario.name}]"
    return f"[{result.scenario.name}; run stopped early at t = {result.t[-1]:g} s]"


# ---------------------------------------------------------------------------
# Traces
# ---------------------------------------------------------------------------

def darker(colour, factor: float = 0.6):
    """``colour`` with its RGB scaled by ``factor`` (< 1 darkens): the average of a trace
    drawn over its raw samples in the same hue."""
    r, g, b = mcolors.to_rgb(colour)
    return (r * factor, g * factor, b * factor)


def plot_trace(ax, t: np.ndarray, y: np.ndarray, label: str, *, colour=None,
               alpha: float = 1.0, band_alpha: float = 0.3, lw: float = 0.9,
               zorder: float = 2.0) -> str:
    """Draw one trace on ``ax``; returns its colour.

    A short trace is drawn as it is.  A long one is drawn as its
    :func:`envelope`: lower and upper curves plus a light band between them,
    which shows a chattering signal's range and is cheap to render.
    """
    t_lo, y_lo, t_hi, y_hi = envelope(t, y)
    (line,) = ax.plot(t_lo, y_lo, lw=lw, label=label, color=colour, alpha=alpha,
                      zorder=zorder)
    c = line.get_color()
    if y_lo is not y:
        ax.plot(t_hi, y_hi, lw=lw, color=c, alpha=alpha, zorder=zorder)
        band = np.column_stack([np.concatenate([t_lo, t_hi[::-1]]),
                                np.concatenate([y_lo, y_hi[::-1]])])
        ax.add_collection(PolyCollection([band], facecolors=c, alpha=band_alpha * alpha,
                                         linewidths=0, zorder=zorder))
    return c


def plot_line(ax, t: np.ndarray, y: np.ndarray, **kw):
    """Draw a smooth signal (a moving average, a position) decimated by plain striding to
    at most :data:`MAX_POINTS` points, the last sample kept; returns the Line2D."""
    step = max(1, -(-t.size // MAX_POINTS))
    if step > 1:
        t = np.append(t[::step], t[-1])
        y = np.append(y[::step], y[-1])
    (line,) = ax.plot(t, y, **kw)
    return line


def _label_width(label: str) -> float:
    """Rough width of a legend entry at x-small (6.9 pt) in inches, handle included:
    mathtext's markup is not drawn, so it is not counted."""
    text = label
    for ch in "${}\\_^":
        text = text.replace(ch, "")
    return 0.45 + 0.055 * len(text)


def legend_above(ax, width: float = MAIN_IN) -> None:
    """The legend of ``ax`` in rows above it, outside the data: inside, a legend hides
    part of a full-time chattering trace wherever it goes (and "best" placement costs a
    search through every vertex). As many columns as fit in ``width`` inches."""
    handles, labels = ax.get_legend_handles_labels()
    if not labels:
        return
    widths = [_label_width(lab) for lab in labels]
    ncol = 1
    for n in range(len(labels), 0, -1):
        rows = -(-len(labels) // n)
        # matplotlib fills the columns first: column k holds entries k*rows..k*rows+rows-1
        if sum(max(widths[k:k + rows]) for k in range(0, len(labels), rows)) <= width:
            ncol = n
            break
    ax.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.0, 1.0, 1.0, 0.0),
              ncol=ncol, fontsize="x-small", frameon=False, borderaxespad=0.15,
              handlelength=1.8, columnspacing=1.0, labelspacing=0.2)


def placeholder(ax, text: str) -> None:
    """An axes with nothing to show: ``text`` in its middle, no ticks."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
            fontsize="small", color="0.4", wrap=True)
    # tick_params, not set_xticks: shared axes share their tickers
    ax.tick_params(left=False, bottom=False, labelleft=False, labelbottom=False)
