"""Metrics of a run and the numeric claims of Section 5.1, measured.

Definitions used throughout (also in the README):

* *transient*: the first ``TRANSIENT`` seconds; "after the transient" metrics
  use ``t >= TRANSIENT``.
* *settling time* of a signal: the last time its magnitude exceeds a band of
  ``SETTLE_FRACTION`` of its peak magnitude over the first ``PEAK_WINDOW``
  seconds (0 if it never leaves the band, the run's end if it is outside at
  the end).
* *average* of a chattering signal (Figs. 15-16 speak of the "average
  value"): a centred moving average over ``AVERAGE_WINDOW`` seconds.
"""
from __future__ import annotations

import math

from typing import NamedTuple

import numpy as np

from .. import engine
from . import steady
from ..model.params import ArmParams, PlatformParams
from ..model.path import PathSpec

__all__ = ["TRANSIENT", "settling_time", "moving_average", "columns", "metrics", "claims",
           "ClaimCount", "count_claims", "phase_masks", "printed_values_apply",
           "PAPER_WHEEL_SPEEDS"]

TRANSIENT = 10.0        # s
SETTLE_FRACTION = 0.05
PEAK_WINDOW = 20.0      # s
AVERAGE_WINDOW = 1.0    # s
PHASE_MARGIN = 5.0      # s kept clear of path junctions when averaging per phase


def settling_time(t: np.ndarray, x: np.ndarray, band: float | None = None) -> float:
    """Last time |x| exceeds ``band`` (default: SETTLE_FRACTION of its early peak), s."""
    a = np.abs(x)
    if band is None:
        band = SETTLE_FRACTION * float(a[t <= PEAK_WINDOW].max(initial=0.0))
    out = np.nonzero(a > band)[0]
    if out.size == 0:
        return 0.0
    return float(t[out[-1]])


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples (edges use the samples available)."""
    n = max(1, int(n))
    c = np.concatenate(([0.0], np.cumsum(x)))
    i = np.arange(x.size)
    lo = np.clip(i - n // 2, 0, x.size)
    hi = np.clip(i - n // 2 + n, 0, x.size)
    return (c[hi] - c[lo]) / (hi - lo)


def phase_masks(result) -> dict[str, np.ndarray]:
    """Boolean masks of the samples well inside each kind of segment (omms.analysis.steady), by key.

    Samples within PHASE_MARGIN s of a junction (in time: the controllers settle in
    seconds whatever the speed), or before TRANSIENT, are left out.
    """
    return {k.key: steady.inside(result.t, k.spans, PHASE_MARGIN, TRANSIENT)
            for k in steady.segment_kinds(result.scenario)}


class _Columns:
    """A run's time series read by column name, with each column's statistics computed once.

    Metrics and claims read the same columns several times; :meth:`stats` reads a column in
    one pass (omms.kernels.stats.summary, compiled) and keeps the result.
    """

    def __init__(self, result):
        self._result = result
        self._cols = {}
        self._stats = {}
        self.scenario = result.scenario
        self.completed = result.completed
        self.t = np.ascontiguousarray(result.t)
        # The samples are in time order: "after the transient" is a tail.
        self.after = int(np.searchsorted(self.t, TRANSIENT, side="left"))
        self.peak_end = int(np.searchsorted(self.t, PEAK_WINDOW, side="right"))

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._cols:
            self._cols[name] = np.ascontiguousarray(self._result[name])
        return self._cols[name]

    def stats(self, name: str):
        """``(max |x|, max |x| after the transient, its RMS, settling time in s)`` of a column."""
        if name not in self._stats:
            m, m_after, rms, k = _kernels().stats.summary(self[name], self.after, self.peak_end,
                                                          SETTLE_FRACTION)
            self._stats[name] = (m, m_after, rms, float(self.t[k]) if k >= 0 else 0.0)
        return self._stats[name]

    def average_maxabs(self, name: str, n: int) -> float:
        """max |centred moving average over n samples| after the transient
        (:func:`moving_average`)."""
        return _kernels().stats.moving_average_maxabs(self[name], max(1, int(n)), self.after)


def _kernels():
    return engine.get("compiled")


def _maxabs(x) -> float:
    return float(np.max(np.abs(x))) if x.size else float("nan")


def _mean(x) -> float:
    return float(np.mean(x)) if x.size else float("nan")


def columns(result) -> "_Columns":
    """The columns of ``result`` read out once, for :func:`metrics` and :func:`claims` to share."""
    return result if isinstance(result, _Columns) else _Columns(result)


def metrics(result) -> dict:
    """Per-signal metrics: max and RMS after the transient, and settling times (SI units).

    ``result`` is a SimulationResult or its :func:`columns`."""
    result = columns(result)
    out = {}
    for name in ("e1", "e2", "e3", "e4", "e5", "e6", "ev1", "ev2", "ev3", "Sv1", "Sv2", "Sv3",
                 "S4", "S5", "S6", "mu1", "mu2", "mu3", "eta1", "eta2", "eta3",
                 "tau1", "tau2", "tau3", "u1", "u2", "u3", "fd1", "fd2", "fd3",
                 # The errors as the controller measured them (its sensors' view; equal
                 # to the true ones with ideal sensors), for Section 5.2 as a robot sees it.
                 "e1_meas", "e2_meas", "e3_meas", "e4_meas", "e5_meas", "e6_meas"):
        m, m_after, rms, settle = result.stats(name)
        out[name] = {"max_after_transient": m_after, "rms_after_transient": rms, "max": m,
                     "settling_time_s": settle}
    out["min_abs_detJ_m2"] = float(np.min(np.abs(result["detJ"])))
    return out


def _claim(cid, text, paper, measured, unit, holds, note="", expected=None):
    """A claim; ``holds = None`` means the run cannot assess it (``measured`` is then None).

    ``paper`` is the paper's printed value (None where the path is not the paper's and the
    value depends on the path), ``expected`` what this run is judged against (the paper's
    bound, or the value this run's path implies; ``paper`` when not given).
    """
    d = {"id": cid, "text": text, "paper": paper,
         "expected": paper if expected is None else expected, "measured": measured,
         "unit": unit, "holds": None if holds is None else bool(holds)}
    if note:
        d["note"] = note
    return d


def _too_short(cid, text, paper, unit, ends, needs, expected=None):
    return _claim(cid, text, paper, None, unit, None,
                  f"not assessed: the run ends at {ends:.4g} s; this claim needs {needs:.4g} s",
                  expected)


def _unlogged(result, names) -> bool:
    """Whether the law left all of ``names`` unlogged (NaN: a Python law without ``log``)."""
    return all(np.isnan(result[n]).all() for n in names)


def _not_assessed(cid, text, paper, unit, what):
    return _claim(cid, text, paper, None, unit, None,
                  f"not assessed: the law does not log {what} (its columns are NaN)")


#: Shortest run on which the claims "after the transient" can be assessed, s: the
#: transient and one averaging window after it.
AFTER_TRANSIENT_RUN = TRANSIENT + AVERAGE_WINDOW
#: Distance from the path's end within which the end-effector has "arrived" (total time), m.
ARRIVED = 0.005
#: The paper's steady wheel speeds (Fig. 26), rad/s, by segment kind of its path.
PAPER_WHEEL_SPEEDS = {"line": (0.0, -0.21, 0.21), "left_arc_r0.3": (0.154, -0.382, 0.679)}


def _round(x, n=6):
    if isinstance(x, float) and math.isfinite(x):
        return float(f"{x:.{n}g}")
    return x


def printed_values_apply(scenario) -> bool:
    """Whether the paper's printed values that depend on the motion (Figs. 26, 27, 29) are
    this run's to quote: Section 5.1's path (Fig. 9, Table 2), desired arm posture and robot
    geometry (Table 1's L, r, L1..L3), on which they were measured."""
    ref_pl, ref_arm = PlatformParams(), ArmParams()
    pl, arm = scenario.robot.platform, scenario.robot.arm
    return (scenario.path == PathSpec()
            and tuple(scenario.controller.gains.theta_d_deg) == (45.0, 90.0, -45.0)
            and (pl.L, pl.r) == (ref_pl.L, ref_pl.r)
            and (arm.L1, arm.L2, arm.L3) == (ref_arm.L1, ref_arm.L2, ref_arm.L3))


class ClaimCount(NamedTuple):
    """How many of a run's claims hold, of those it could assess, and how many it could not."""

    held: int
    assessed: int
    not_assessed: int


def count_claims(claim_list: list[dict]) -> ClaimCount:
    """Count the claims of :func:`claims` (``holds`` True, False, or None: not assessed)."""
    assessed = [c for c in claim_list if c.get("holds") is not None]
    return ClaimCount(held=sum(1 for c in assessed if c["holds"]), assessed=len(assessed),
                      not_assessed=len(claim_list) - len(assessed))


def claims(result) -> list[dict]:
    """Each numeric claim of Section 5.1 with what this run measured.

    Each claim is a dict: ``id``, ``text``, ``paper`` (the printed value; None for a value
    that depends on the path when the path is not the paper's), ``expected`` (what the run
    is judged against: the paper's bound, or what this run's path implies, e.g. the steady
    wheel speeds of omms.analysis.steady), ``measured``, ``unit``, ``holds`` (True, False, or None:
    not assessed, because the run is too short, a segment is never reached, or the law does
    not log the signal; ``note`` says which) and ``note`` (the tolerance applied).
    ``result`` is a SimulationResult or its :func:`columns`.
    """
    result = columns(result)
    t = result.t
    scen = result.scenario
    T = scen.sim.dt_control
    nav = int(round(AVERAGE_WINDOW / T))
    ends = float(t[-1]) if t.size else 0.0
    papers = printed_values_apply(scen)
    cl = []

    for i, (paper, unit) in enumerate(((8.0, "N"), (8.0, "N"), (2.16, "N m")), start=1):
        m = result.stats(f"fd{i}")[0]
        cl.append(_claim(f"fd{i}_range", f"Figs. 10-12: f_{i}d changes within +-{paper} {unit}",
                         paper, _round(m), unit, 0.9 * paper <= m <= 1.01 * paper,
                         "max |f_d| over the run within [0.90, 1.01] x the paper's bound"))

    def after_transient(cid, text, paper, unit, *, what, names, measure, note):
        """A claim on the samples after the transient (and a 1 s average of them)."""
        if ends < AFTER_TRANSIENT_RUN:
            return _too_short(cid, text, paper, unit, ends, AFTER_TRANSIENT_RUN)
        if what and _unlogged(result, names):
            return _not_assessed(cid, text, paper, unit, what)
        m = measure()
        return _claim(cid, text, paper, _round(m), unit, m <= paper, note)

    cl.append(after_transient(
        "tau_range", "Fig. 13: tau_M converges to constant values within +-2 N m", 2.0, "N m",
        what="", names=(), measure=lambda: max(result.stats(f"tau{i}")[1] for i in (1, 2, 3)),
        note="max |tau_M| after the transient <= 2"))
    cl.append(after_transient(
        "mu_range", "Fig. 14: mu converges to constant values within +-0.01 rad/s^2", 0.01,
        "rad/s^2", what="mu", names=("mu1", "mu2", "mu3"),
        measure=lambda: max(result.stats(f"mu{i}")[1] for i in (1, 2, 3)),
        note="max |mu| after the transient <= 0.01"))
    raw = max(result.stats(f"u{i}")[1] for i in (1, 2, 3))
    cl.append(after_transient(
        "u_average_range", "Fig. 15: the average of u converges within +-24 V", 24.0, "V", what="",
        names=(), measure=lambda: max(result.average_maxabs(f"u{i}", nav) for i in (1, 2, 3)),
        note=f"1 s moving average after the transient; the raw max |u| is {raw:.1f} V"))
    cl.append(after_transient(
        "eta_average_range", "Fig. 16: the average of eta converges within +-0.2 m/s^2", 0.2,
        "m/s^2", what="eta", names=("eta1", "eta2", "eta3"),
        measure=lambda: max(result.average_maxabs(f"eta{i}", nav) for i in (1, 2, 3)),
        note="1 s moving average after the transient"))

    def residual(names, scale, unit):
        vals = ", ".join(f"{n} {scale * result.stats(n)[1]:.3g}" for n in names)
        return f"; max after {TRANSIENT:g} s ({unit}): {vals}"
    settle = "settling time into 5 % of the early peak (the run's end if never), <= "
    ts_eo = max(result.stats(n)[3] for n in ("e1", "e2", "e3"))
    text = "Figs. 17-18: e1, e2, e3 converge to zero after about 4 s"
    if ends < AFTER_TRANSIENT_RUN:
        cl.append(_too_short("eo_settling", text, 4.0, "s", ends, AFTER_TRANSIENT_RUN, 6.0))
    else:
        cl.append(_claim("eo_settling", text, 4.0, _round(ts_eo), "s", ts_eo <= 6.0,
                         settle + "6 s" + residual(("e1", "e2"), 1e3, "mm")
                         + residual(("e3",), 180 / math.pi, "deg"), 6.0))
    for cid, text, paper, limit, names, what, unit in (
            ("Sv_settling", "Fig. 19: S_v approaches zero from 4 s", 4.0, 6.0,
             ("Sv1", "Sv2", "Sv3"), "S_v", "rad/s"),
            ("ev_settling", "Figs. 20-21: e_v goes to zero from 4 s and stays there", 4.0, 6.0,
             ("ev1", "ev2", "ev3"), "e_v", "rad/s"),
            ("S_settling", "Fig. 22: S approaches zero very quickly from 0.2 s", 0.2, 0.5,
             ("S4", "S5", "S6"), "S", "m/s, m/s, rad/s")):
        if ends < AFTER_TRANSIENT_RUN:
            cl.append(_too_short(cid, text, paper, "s", ends, AFTER_TRANSIENT_RUN, limit))
            continue
        if _unlogged(result, names):
            cl.append(_not_assessed(cid, text, paper, "s", what))
            continue
        ts = max(result.stats(n)[3] for n in names)
        cl.append(_claim(cid, text, paper, _round(ts), "s", ts <= limit,
                         settle + f"{limit:g} s" + residual(names, 1.0, unit), limit))
    ts_e = max(result.stats(n)[3] for n in ("e4", "e5", "e6"))
    text = "Figs. 23-24: e4, e5, e6 converge to zero, more slowly than e1, e2, e3"
    if ends < 2 * TRANSIENT:
        # "settles" needs the transient after the settling time too.
        cl.append(_too_short("e_slower_than_eo", text, None, "s", ends, 2 * TRANSIENT))
    else:
        cl.append(_claim("e_slower_than_eo", text, _round(ts_eo), _round(ts_e), "s",
                         ts_e > ts_eo and ts_e < t[-1] - TRANSIENT,
                         "paper = settling time of e_o; measured = settling time of e; holds if "
                         "e settles, later than e_o" + residual(("e4", "e5"), 1e3, "mm")
                         + residual(("e6",), 180 / math.pi, "deg")))
    thd = np.radians(scen.controller.gains.theta_d_deg)
    text = "Fig. 25: after 12 s theta reaches (45, 90, -45) deg"
    if ends < 12.0 + AVERAGE_WINDOW:
        cl.append(_too_short("theta_after_12s", text, 0.0, "deg", ends, 12.0 + AVERAGE_WINDOW))
    else:
        after12 = t >= 12.0
        dev = max(_maxabs(np.degrees(result[f"theta{i + 1}"][after12] - thd[i]))
                  for i in range(3))
        cl.append(_claim("theta_after_12s", text, 0.0, _round(dev), "deg", dev <= 0.5,
                         "max |theta - theta_d| after 12 s, <= 0.5 deg"))
    cl.extend(_wheel_claims(result, papers))
    cl.extend(_speed_and_time_claims(result, papers, nav))
    return cl


def _wheel_claims(result, papers: bool) -> list[dict]:
    """Fig. 26 on any path: the mean wheel speeds inside each kind of segment against their
    steady values in closed form (omms.analysis.steady); the paper's printed values beside them on
    the paper's path."""
    cl = []
    t = result.t
    for kind in steady.segment_kinds(result.scenario):
        mk = steady.inside(t, kind.spans, PHASE_MARGIN, TRANSIENT)
        printed = PAPER_WHEEL_SPEEDS.get(kind.key) if papers else None
        for i, want in enumerate(kind.expected, start=1):
            cid = f"w{i}_{kind.key}"
            paper = printed[i - 1] if printed else None
            want = _round(want, 4)
            text = f"Fig. 26: omega_{i} is steady on the {kind.label}"
            tol = max(0.05 * abs(want), 0.01)
            how = (f"mean inside the {kind.label}, {PHASE_MARGIN:g} s clear of their ends and "
                   f"after {TRANSIENT:g} s, within +-{tol:.3g} rad/s of the closed form "
                   "(omms.analysis.steady)")
            if not mk.any():
                cl.append(_claim(cid, text, paper, None, "rad/s", None,
                                 f"not assessed: no sample inside the {kind.label}, "
                                 f"{PHASE_MARGIN:g} s clear of their ends and after "
                                 f"{TRANSIENT:g} s", want))
                continue
            m = float(np.mean(result[f"w{i}"][mk]))
            cl.append(_claim(cid, text, paper, _round(m), "rad/s", abs(m - want) <= tol, how,
                             want))
        if kind.kappa > 0 and mk.any():
            # The paper's remark on its left arcs, where the closed form says which is larger.
            a3, a2 = abs(np.mean(result["w3"][mk])), abs(np.mean(result["w2"][mk]))
            want = abs(kind.expected[2]) > abs(kind.expected[1])
            cl.append(_claim(f"w3_gt_w2_{kind.key}", "Fig. 26: |omega_3| > |omega_2| on the "
                             f"{kind.label}", True if printed else None, bool(a3 > a2), "",
                             bool(a3 > a2) == want, "the mean magnitudes inside the segments; "
                             "expected: the closed form's", want))
    return cl


def _speed_and_time_claims(result, papers: bool, nav: int) -> list[dict]:
    """Fig. 27 (v_E about v_R from 5 s) and Fig. 29 (the time to go the whole path)."""
    cl = []
    t = result.t
    scen = result.scenario
    vR = scen.path.speed
    text = f"Fig. 27: v_E is about {vR:g} m/s from 5 s"
    window = (t >= 5.0) & (t < t[-1] - 1.0)
    if not window.any():
        cl.append(_too_short("vE_after_5s", text, 0.01 if papers else None, "m/s",
                             float(t[-1]), 6.0 + AVERAGE_WINDOW, vR))
    else:
        va = moving_average(result["vE"], nav)[window]
        dev = _maxabs(va - vR)
        cl.append(_claim("vE_after_5s", text, 0.01 if papers else None,
                         _round(_mean(result["vE"][window])), "m/s", dev <= 0.1 * vR,
                         f"1 s average within +-10 % of v_R from 5 s to 1 s before the run's "
                         f"end; max deviation {dev:.2e} m/s", vR))
    dur = scen.path_model.duration
    text = "Fig. 29: the full time is the path's length over v_R"
    T = scen.sim.dt_control
    if t[-1] < dur - T:
        cl.append(_too_short("total_time", text, 260.4 if papers else None, "s",
                             float(t[-1]), dur, _round(dur)))
        return cl
    X, Y, _h = scen.path_model.end
    far = np.hypot(result["X_E"] - X, result["Y_E"] - Y) > ARRIVED
    # The first sample from which E stays within ARRIVED of the path's end.
    k = int(np.nonzero(far)[0][-1]) + 1 if far.any() else 0
    note = (f"time from which the end-effector stays within {ARRIVED * 1e3:g} mm of the path's "
            f"end, within 1 % of path length / v_R = {dur:.4g} s")
    if papers:
        note += ("; the paper prints 260.4 s, which no reading of Fig. 9 gives "
                 "(docs/paper-notes.md, Path and timing)")
    if k >= t.size:
        cl.append(_claim("total_time", text, 260.4 if papers else None, None, "s", False,
                         note + "; it has not arrived at the run's end", _round(dur)))
    else:
        cl.append(_claim("total_time", text, 260.4 if papers else None, _round(float(t[k])),
                         "s", abs(t[k] - dur) <= 0.01 * dur, note, _round(dur)))
    return cl
