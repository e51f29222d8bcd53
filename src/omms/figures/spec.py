"""The one declaration of the time-series figures of a run (Figs. 10-27): what the PNG
figures (omms.figures.series, matplotlib) and the HTML report (omms.html.plots, plotly)
both draw.

:data:`TIME_FIGURES` lists the paper's figures: each is a :class:`TimeFigure` of stacked
:class:`Panel` s of :class:`Trace` s. A panel also says what its claim checks
(``guides``: the bound, the expected value, the instant from which the claim applies,
as omms.figures.guides records: :class:`~omms.figures.guides.Level`, ``Band``, ``Mark``,
``Span``, ``Steps``), whether each trace's claim-window average is drawn over it
(``average``), and may have a narrow ``detail`` axes on its right:

* :class:`Excerpt`: a few seconds of the raw samples, where the full time is a solid
  block (the switching friction of Figs. 10-12, the chattering u of Fig. 15);
* :class:`Tail`: ``|x|`` after the transient on a log scale, with the bound the claim
  compares it with (Figs. 13-14: a bound of 0.01 rad/s^2 is invisible beside a transient
  of 10 rad/s^2 on a linear axis);
* :class:`Difference`: the second trace minus the first (measured minus true).

A renderer takes a figure and the :class:`Context` of a run, and draws for each panel
the traces' values (:meth:`Context.values`, display units), their averages
(:meth:`Context.average`), the guides (:func:`panel_guides`, their colours resolved
against the traces'), and the detail (:func:`excerpt_rows`, :func:`tail_bin`,
:func:`bin_max`). Nothing here draws (no matplotlib artist, no HTML; of
omms.figures.draw only the display units are used).

Display units: mm for the position errors e1, e2, e4, e5; deg for the angle errors e3,
e6 and the joint angles; SI otherwise. Labels are matplotlib mathtext (``$u_1$``); the
HTML report converts them.
"""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .. import analysis
from ..analysis import steady
from .draw import DEG, MM
from .guides import BOUND, Band, Level, Mark, Span, Steps

__all__ = ["Trace", "Panel", "TimeFigure", "Excerpt", "Tail", "Difference", "Context",
           "TIME_FIGURES", "THETA_TOLERANCE_DEG", "THETA_FROM_S", "VE_TOLERANCE",
           "VE_FROM_S", "panel_guides", "resolve_colours", "excerpt_rows", "tail_bin",
           "bin_max"]

# The tolerances the claims apply that their dicts do not carry (omms.analysis.claims says
# them in its notes; tests/test_plotting.py checks that the two agree).
#: theta_after_12s: max |theta - theta_d| after THETA_FROM_S, deg.
THETA_TOLERANCE_DEG = 0.5
THETA_FROM_S = 12.0
#: vE_after_5s: the 1 s average of v_E within this fraction of v_R from VE_FROM_S.
VE_TOLERANCE = 0.10
VE_FROM_S = 5.0


# ---------------------------------------------------------------------------
# Records
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Trace:
    """One signal: ``(column - offset(scenario)) * scale`` in display units.

    Attributes
    ----------
    column : str
        Column of the result (SI, omms.kernels.records.COLUMN_UNITS).
    label : str
        Legend text (mathtext).
    scale : float
        SI to display units (e.g. 1e3 for m -> mm).
    offset : callable, optional
        ``offset(scenario)`` (SI) subtracted before scaling: theta - theta_d.
    colour : str, optional
        Matplotlib colour; channel i of a vector is "C{i-1}" wherever it is drawn, also
        alone in its panel. None: the next of the axes' cycle.
    """

    column: str
    label: str
    scale: float = 1.0
    offset: Callable | None = None
    colour: str | None = None


@dataclass(frozen=True)
class Excerpt:
    """Detail: ``length`` s of raw samples from ``start`` s (the run's last ``length`` s
    when it ends earlier)."""

    length: float = 3.0
    start: float = analysis.TRANSIENT


@dataclass(frozen=True)
class Tail:
    """Detail: ``|x|`` from ``start`` s on, its maxima over bins of ``bin`` s on a log
    scale, with the panel's bounds (the guides of role "bound")."""

    start: float = analysis.TRANSIENT
    bin: float = 0.25


@dataclass(frozen=True)
class Difference:
    """Detail: the panel's second trace minus its first, over the panel's time span."""

    label: str = "measured − true"


@dataclass(frozen=True)
class Panel:
    """One row of a figure.

    Attributes
    ----------
    traces : tuple of Trace
    ylabel : str
    guides : tuple of callables
        Each ``g(ctx, panel) -> [Guide, ...]`` (omms.figures.guides), in display units;
        a :class:`~omms.figures.guides.Level` whose ``colour`` is an int takes the colour
        of the panel's trace of that index.
    detail : Excerpt, Tail, Difference or None
        The narrow axes on the right.
    average : bool
        Also draw each trace's centred moving average over ``analysis.AVERAGE_WINDOW``
        (the "average value" of Figs. 15-16, 27), darker, over the raw samples.
    ylim : callable, optional
        ``ylim(ctx, panel) -> (lo, hi) or None``: y limits, display units.
    """

    traces: tuple[Trace, ...]
    ylabel: str
    guides: tuple = ()
    detail: Excerpt | Tail | Difference | None = None
    average: bool = False
    ylim: Callable | None = None

    @property
    def unit(self) -> str:
        """The unit of the panel's values: the bracketed end of its ``ylabel`` ("V" of
        "$u_1$ [V]"), "" without one."""
        m = re.search(r"\[([^\[\]]*)\]\s*$", self.ylabel)
        return m.group(1) if m else ""


@dataclass(frozen=True)
class TimeFigure:
    """One figure of stacked time-series panels.

    ``name`` is the file stem ("fig15_u"); ``window`` (s) restricts the plot to the first
    ``window`` seconds of the run (clipped to the run's length), ``None`` plots the whole
    run; ``applies(result)`` says whether the figure is drawn for a run (None: always).
    """

    name: str
    title: str
    panels: tuple[Panel, ...]
    window: float | None = None
    applies: Callable | None = None

    @property
    def filename(self) -> str:
        """The PNG's file name."""
        return f"{self.name}.png"

    @property
    def key(self) -> str:
        """A short name: the paper's figure numbers ("fig15", "fig10-12") for Figs. 10-27,
        the file stem for the others ("sensors_eo")."""
        head = self.name.split("_", 1)[0]
        return head if re.fullmatch(r"fig\d+(-\d+)?", head) else self.name


@dataclass(frozen=True)
class Context:
    """A run, its claims and the derived signals its figures share.

    Attributes
    ----------
    result : omms.sim.result.SimulationResult
    claims : dict
        The run's claims (omms.analysis.claims) by id.
    nav : int
        Samples in one averaging window (``analysis.AVERAGE_WINDOW`` / control period).
    """

    result: object
    claims: dict
    nav: int
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def of(cls, result, claims=None) -> "Context":
        """The context of ``result``; ``claims`` (a list of claim dicts) are computed with
        omms.analysis.claims when not given."""
        if claims is None:
            claims = analysis.claims(result)
        nav = int(round(analysis.AVERAGE_WINDOW / result.scenario.sim.dt_control))
        return cls(result, {c["id"]: c for c in claims}, max(1, nav))

    def expected(self, cid: str) -> float | None:
        """The value claim ``cid`` is judged against, None if the run has no such claim."""
        c = self.claims.get(cid)
        v = None if c is None else c.get("expected")
        return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None

    def paper(self, cid: str) -> float | None:
        """The paper's printed value of claim ``cid``, None where it does not apply."""
        c = self.claims.get(cid)
        v = None if c is None else c.get("paper")
        return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None

    def values(self, tr: Trace) -> np.ndarray:
        """``tr``'s samples over the whole run, display units."""
        key = ("values", tr)
        if key not in self._cache:
            y = np.asarray(self.result[tr.column], dtype=float)
            if tr.offset is not None:
                y = y - tr.offset(self.result.scenario)
            self._cache[key] = y * tr.scale
        return self._cache[key]

    def average(self, tr: Trace) -> np.ndarray:
        """The centred moving average of ``tr`` over the whole run (analysis.moving_average,
        the one the claims use), display units."""
        key = ("average", tr)
        if key not in self._cache:
            self._cache[key] = analysis.moving_average(self.values(tr), self.nav)
        return self._cache[key]


# ---------------------------------------------------------------------------
# Guides from the claims
# ---------------------------------------------------------------------------

def _bound(cid: str, text: str) -> Callable:
    """+-the value claim ``cid`` is judged against, labelled ``text.format(v)``."""
    def guides(ctx, panel):
        v = ctx.expected(cid)
        return [] if v is None else [Level(v, text.format(v), symmetric=True)]
    return guides


def _transient(ctx, panel):
    """The end of the transient: the claims "after the transient" start there."""
    return [Mark(analysis.TRANSIENT, f"{analysis.TRANSIENT:g} s: claims apply after it",
                 role="transient")]


def _settling(cid: str) -> Callable:
    """Claim ``cid``'s settling time: the paper's and the limit the run is judged by."""
    def guides(ctx, panel):
        out = []
        p, e = ctx.paper(cid), ctx.expected(cid)
        if p is not None:
            out.append(Mark(p, f"paper: settled at {p:g} s", role="paper", colour="0.2",
                            style="-.", width=1.0))
        if e is not None:
            out.append(Mark(e, f"claim: settled by {e:g} s", role="limit", colour=BOUND))
        return out
    return guides


def _settle_bands(ctx, panel):
    """Each trace's settling band (the claims' settling time is the last exit from it):
    +-SETTLE_FRACTION of its peak |x| over the first PEAK_WINDOW s, in its colour."""
    t = ctx.result.t
    early = t <= analysis.PEAK_WINDOW
    out = []
    for k, tr in enumerate(panel.traces):
        y = ctx.values(tr)[early]
        peak = float(np.nanmax(np.abs(y))) if y.size and not np.isnan(y).all() else 0.0
        if peak > 0.0:
            out.append(Level(analysis.SETTLE_FRACTION * peak,
                             f"{analysis.SETTLE_FRACTION:.0%} of early peak" if k == 0 else None,
                             role="settle", symmetric=True, colour=k, style=":", width=0.9))
    return out


def _desired_angles(ctx, panel):
    """theta_d (deg) in each joint's colour, and the instant the claim starts checking."""
    th = ctx.result.scenario.controller.gains.theta_d_deg
    out = [Level(v, rf"$\theta_{{{i + 1}d}}$ = {v:g}°", role="desired", colour=i, width=1.0)
           for i, v in enumerate(th)]
    return out + [Mark(THETA_FROM_S, f"{THETA_FROM_S:g} s", role="claim_start")]


def _theta_band(ctx, panel):
    """The claim theta_after_12s: |theta - theta_d| <= THETA_TOLERANCE_DEG after 12 s."""
    tol = THETA_TOLERANCE_DEG
    return [Band(-tol, tol, f"claim: within ±{tol:g}° after {THETA_FROM_S:g} s",
                 start=THETA_FROM_S),
            Level(0.0, None, role="expected", colour="k", style="-", width=0.6),
            Mark(THETA_FROM_S, f"{THETA_FROM_S:g} s", role="claim_start")]


def _theta_ylim(ctx, panel):
    """The deviation at the claim's scale: the approach (tens of deg) is in the panel
    above, and would hide a 0.2 deg deviation here."""
    late = ctx.result.t >= THETA_FROM_S
    m = 0.0
    if late.any():
        m = max(float(np.nanmax(np.abs(ctx.values(tr)[late]), initial=0.0))
                for tr in panel.traces)
    lim = max(3.0 * THETA_TOLERANCE_DEG, 1.25 * m)
    return (-lim, lim)


def _wheel_guides(i: int) -> Callable:
    """Fig. 26, wheel ``i`` (1..3): the steady speed each segment implies (omms.analysis.steady),
    the paper's printed values on its path, the segment junctions and where the claims
    average."""
    def guides(ctx, panel):
        scen = ctx.result.scenario
        kinds = steady.segment_kinds(scen)
        pieces = sorted(((a, b, k) for k in kinds for a, b in k.spans), key=lambda p: p[0])
        edges = tuple([pieces[0][0]] + [b for _, b, _ in pieces]) if pieces else ()
        out = [Steps(edges, tuple(k.expected[i - 1] for _, _, k in pieces),
                     "expected (closed form)", role="expected", colour="k")]
        if analysis.printed_values_apply(scen):
            printed = analysis.PAPER_WHEEL_SPEEDS
            if all(k.key in printed for _, _, k in pieces):
                out.append(Steps(edges, tuple(printed[k.key][i - 1] for _, _, k in pieces),
                                 "paper (Fig. 26)", role="paper", colour="tab:red",
                                 style=":", width=1.6))
        out += [Mark(b, "segment junctions" if n == 0 else None, role="junction",
                     colour="0.45", style="-", width=0.7)
                for n, b in enumerate(edges[1:-1])]
        windows = []
        margin = analysis.PHASE_MARGIN
        for k in kinds:
            for a, b in k.spans:
                lo, hi = max(a + margin, analysis.TRANSIENT), b - margin
                if hi > lo:
                    windows.append((lo, hi))
        if windows:
            out.append(Span(tuple(sorted(windows)), "claims average here"))
        return out
    return guides


def _speed_guides(ctx, panel):
    """Fig. 27: v_R, the +-10 % band the claim vE_after_5s allows, and its start."""
    v = ctx.expected("vE_after_5s")
    if v is None:
        v = float(ctx.result.scenario.path.speed)
    return [Band(v * (1 - VE_TOLERANCE), v * (1 + VE_TOLERANCE),
                 f"claim: 1 s average within ±{VE_TOLERANCE:.0%} of $v_R$", start=VE_FROM_S),
            Level(v, f"$v_R$ = {v:g} m/s", role="expected", colour="k", width=1.0),
            Mark(VE_FROM_S, f"{VE_FROM_S:g} s", role="claim_start")]


# ---------------------------------------------------------------------------
# The table
# ---------------------------------------------------------------------------

def _three(prefix: str, symbol: str, sub: str = "", scale: float = 1.0):
    return tuple(Trace(f"{prefix}{i}", f"${symbol}_{{{sub}{i}}}$", scale, colour=f"C{i - 1}")
                 for i in (1, 2, 3))


def _one(column: str, label: str, scale: float = 1.0) -> tuple[Trace]:
    """A trace alone in its panel, in the colour of its channel (the column's last digit)."""
    i = int(column[-1]) if column[-1].isdigit() else 1
    return (Trace(column, label, scale, colour=f"C{(i - 1) % 3}"),)


_EO_SETTLE = (_settle_bands, _settling("eo_settling"))


def _error_panels(i: int, j: int, k: int, guides) -> tuple[Panel, Panel]:
    """Position errors ``e_i, e_j`` (mm) and angle error ``e_k`` (deg) as two panels."""
    pos = Panel((Trace(f"e{i}", f"$e_{i}$", MM, colour="C0"),
                 Trace(f"e{j}", f"$e_{j}$", MM, colour="C1")),
                f"$e_{i}$, $e_{j}$ [mm]", guides)
    ang = Panel((Trace(f"e{k}", f"$e_{k}$", DEG, colour="C2"),), f"$e_{k}$ [deg]", guides)
    return pos, ang


_AVG = "claim: 1 s average within ±{:g}"
_FD_UNITS = ("N", "N", "N m")

#: Every time-series figure of the paper: file stem, title, panels, window.
TIME_FIGURES: tuple[TimeFigure, ...] = (
    TimeFigure("fig10-12_friction_disturbance", "Figs. 10-12: friction disturbance", tuple(
        Panel(_one(f"fd{i}", f"$f_{{d{i}}}$"), f"$f_{{d{i}}}$ [{u}]",
              (_bound(f"fd{i}_range", "claim: within ±{:g} " + u),), Excerpt(3.0))
        for i, u in zip((1, 2, 3), _FD_UNITS))),
    TimeFigure("fig13_tau", r"Fig. 13: joint torques $\tau$", (
        Panel(_three("tau", r"\tau"), r"$\tau$ [N m]",
              (_bound("tau_range", "claim: within ±{:g} N m after 10 s"), _transient),
              Tail()),)),
    TimeFigure("fig14_mu", r"Fig. 14: arm control input $\mu$", (
        Panel(_three("mu", r"\mu"), r"$\mu$ [rad/s$^2$]",
              (_bound("mu_range", "claim: within ±{:g} rad/s² after 10 s"), _transient),
              Tail()),)),
    TimeFigure("fig15_u", "Fig. 15: wheel voltages $u$", tuple(
        Panel(_one(f"u{i}", f"$u_{i}$"), f"$u_{i}$ [V]",
              (_bound("u_average_range", _AVG + " V after 10 s"), _transient),
              Excerpt(2.0), average=True) for i in (1, 2, 3))),
    TimeFigure("fig16_eta", r"Fig. 16: platform control input $\eta$", (
        Panel(_three("eta", r"\eta")[:2], r"$\eta_1, \eta_2$ [m/s$^2$]",
              (_bound("eta_average_range", _AVG + " m/s² after 10 s"), _transient),
              Excerpt(2.0), average=True),
        Panel(_three("eta", r"\eta")[2:], r"$\eta_3$ [rad/s$^2$]",
              # the claim holds eta_3 to the same number, in rad/s^2
              (_bound("eta_average_range", _AVG + " (rad/s², the claim's number)"),
               _transient), Excerpt(2.0), average=True))),
    TimeFigure("fig17_eo_begin", "Fig. 17: tracking error $e_o$ (beginning)",
               _error_panels(1, 2, 3, _EO_SETTLE), 10.0),
    TimeFigure("fig18_eo_full", "Fig. 18: tracking error $e_o$",
               _error_panels(1, 2, 3, (_settle_bands,))),
    TimeFigure("fig19_Sv_begin", "Fig. 19: integral sliding surface $S_v$ (beginning)",
               (Panel(_three("Sv", "S", "v"), "$S_v$ [rad/s]",
                      (_settle_bands, _settling("Sv_settling"))),), 10.0),
    TimeFigure("fig20_ev_begin", "Fig. 20: angular-velocity error $e_v$ (beginning)",
               (Panel(_three("ev", "e", "v"), "$e_v$ [rad/s]",
                      (_settle_bands, _settling("ev_settling"))),), 10.0),
    TimeFigure("fig21_ev_full", "Fig. 21: angular-velocity error $e_v$",
               (Panel(_three("ev", "e", "v"), "$e_v$ [rad/s]", (_settle_bands,)),)),
    TimeFigure("fig22_S_begin", "Fig. 22: sliding surface $S$ (beginning)", (
        Panel(tuple(Trace(f"S{i}", f"$S_{i}$", colour=f"C{i - 4}") for i in (4, 5)),
              "$S_4, S_5$ [m/s]",
              (_settle_bands, _settling("S_settling"))),
        Panel((Trace("S6", "$S_6$", colour="C2"),), "$S_6$ [rad/s]",
              (_settle_bands, _settling("S_settling")))),
        2.0),
    TimeFigure("fig23_e_begin", "Fig. 23: posture error $e$ (beginning)",
               _error_panels(4, 5, 6, (_settle_bands,)), 20.0),
    TimeFigure("fig24_e_full", "Fig. 24: posture error $e$",
               _error_panels(4, 5, 6, (_settle_bands,))),
    TimeFigure("fig25_theta", r"Fig. 25: joint angles $\theta$", (
        Panel(_three("theta", r"\theta", scale=DEG), r"$\theta$ [deg]", (_desired_angles,)),
        Panel(tuple(Trace(f"theta{i}", rf"$\theta_{i} - \theta_{{{i}d}}$", DEG,
                          (lambda s, k=i - 1: math.radians(s.controller.gains.theta_d_deg[k])),
                          f"C{i - 1}")
                    for i in (1, 2, 3)),
              r"$\theta - \theta_d$ [deg]", (_theta_band,), ylim=_theta_ylim))),
    TimeFigure("fig26_wheel_speeds", r"Fig. 26: wheel angular speeds $\omega$", tuple(
        Panel(_one(f"w{i}", rf"$\omega_{i}$"), rf"$\omega_{i}$ [rad/s]", (_wheel_guides(i),))
        for i in (1, 2, 3))),
    TimeFigure("fig27_vE", "Fig. 27: end-effector speed $v_E$", (
        Panel(_one("vE", "$v_E$"), "$v_E$ [m/s]", (_speed_guides,), average=True),)),
)




# ---------------------------------------------------------------------------
# What every renderer computes the same way
# ---------------------------------------------------------------------------

def resolve_colours(guides, colours) -> list:
    """``guides`` with a colour given as a trace index (a :class:`Level` of one trace's
    settling band, its desired angle) replaced by that trace's colour in ``colours``."""
    out = []
    for g in guides:
        c = getattr(g, "colour", None)
        if isinstance(c, int) and not isinstance(c, bool):
            g = dataclasses.replace(g, colour=colours[c % len(colours)])
        out.append(g)
    return out


def panel_guides(ctx: "Context", panel: Panel, colours=None) -> list:
    """The guides of ``panel`` for ``ctx``'s run, in the order declared; with
    ``colours`` (the traces' colours, in order) the index colours resolved, without
    them left as the trace indices."""
    guides = [g for make in panel.guides for g in make(ctx, panel)]
    return guides if colours is None else resolve_colours(guides, colours)


def excerpt_rows(t: np.ndarray, ex: Excerpt) -> slice:
    """The rows of an excerpt: ``ex.length`` s from ``ex.start``, or the run's last
    ``ex.length`` s when it ends before ``ex.start + ex.length``."""
    end = float(t[-1])
    a = ex.start if end >= ex.start + ex.length else max(float(t[0]), end - ex.length)
    i0 = int(np.searchsorted(t, a, side="left"))
    i1 = int(np.searchsorted(t, a + ex.length, side="right"))
    return slice(min(i0, t.size - 1), max(i1, i0 + 1))


def tail_bin(t: np.ndarray, det: Tail) -> int:
    """Samples per bin of a :class:`Tail`: ``det.bin`` s, and at most 1000 bins."""
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    return max(1, int(round(det.bin / dt)) if dt > 0 else 1, -(-t.size // 1000))


def bin_max(t: np.ndarray, y: np.ndarray, size: int):
    """Per-bin maxima of ``y`` (NaN ignored) at each bin's first time: what a claim on
    ``max |x|`` compares with its bound, without the dips of every zero crossing, which
    would stretch a log axis over decades."""
    if size <= 1:
        return t, y
    n = -(-y.size // size)
    yp = np.concatenate([y, np.full(n * size - y.size, np.nan)]).reshape(n, size)
    ok = ~np.isnan(yp).all(axis=1)
    m = np.full(n, np.nan)
    m[ok] = np.nanmax(yp[ok], axis=1)
    return t[::size], m
