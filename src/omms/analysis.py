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

import numpy as np

from . import engine

__all__ = ["TRANSIENT", "settling_time", "moving_average", "columns", "metrics", "claims",
           "phase_masks"]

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
    """Boolean masks of the samples well inside straight and arc segments.

    Samples within PHASE_MARGIN of a junction, or before TRANSIENT, are left out.
    """
    path = result.scenario.path_model
    t = result.t
    s = path.spec.speed * t
    j = path.junctions
    kinds = [seg.kind for seg in path.spec.segments]
    margin = PHASE_MARGIN * path.spec.speed
    masks = {"line": np.zeros(t.size, bool), "arc": np.zeros(t.size, bool)}
    for i, kind in enumerate(kinds):
        inside = (s > j[i] + margin) & (s < j[i + 1] - margin)
        masks[kind] |= inside
    for m in masks.values():
        m &= t >= TRANSIENT
    return masks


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
        """max |centred moving average over n samples| after the transient (:func:`moving_average`)."""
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
                 "tau1", "tau2", "tau3", "u1", "u2", "u3", "fd1", "fd2", "fd3"):
        m, m_after, rms, settle = result.stats(name)
        out[name] = {"max_after_transient": m_after, "rms_after_transient": rms, "max": m,
                     "settling_time_s": settle}
    out["min_abs_detJ_m2"] = float(np.min(np.abs(result["detJ"])))
    return out


def _claim(cid, text, paper, measured, unit, holds, note=""):
    """A claim; ``holds = None`` means the run cannot assess it (``measured`` is then None)."""
    d = {"id": cid, "text": text, "paper": paper, "measured": measured, "unit": unit,
         "holds": None if holds is None else bool(holds)}
    if note:
        d["note"] = note
    return d


def _unlogged(result, names) -> bool:
    """Whether the law left all of ``names`` unlogged (NaN: a Python law without ``log``)."""
    return all(np.isnan(result[n]).all() for n in names)


def _not_assessed(cid, text, paper, unit, what):
    return _claim(cid, text, paper, None, unit, None,
                  f"not assessed: the law does not log {what} (its columns are NaN)")


def _round(x, n=6):
    if isinstance(x, float) and math.isfinite(x):
        return float(f"{x:.{n}g}")
    return x


def claims(result) -> list[dict]:
    """Each numeric claim of Section 5.1 with what this run measured.

    ``holds`` applies the tolerance stated in each entry's ``note``. ``result`` is a
    SimulationResult or its :func:`columns`.
    """
    result = columns(result)
    t = result.t
    T = result.scenario.sim.dt_control
    nav = int(round(AVERAGE_WINDOW / T))
    cl = []
    full = result.completed and t[-1] >= result.scenario.path_model.duration - T

    for i, (paper, unit) in enumerate(((8.0, "N"), (8.0, "N"), (2.16, "N m")), start=1):
        m = result.stats(f"fd{i}")[0]
        cl.append(_claim(f"fd{i}_range", f"Figs. 10-12: f_{i}d changes within +-{paper} {unit}",
                         paper, _round(m), unit, 0.9 * paper <= m <= 1.01 * paper,
                         "max |f_d| over the run within [0.90, 1.01] x the paper's bound"))
    m = max(result.stats(f"tau{i}")[1] for i in (1, 2, 3))
    cl.append(_claim("tau_range", "Fig. 13: tau_M converges to constant values within +-2 N m",
                     2.0, _round(m), "N m", m <= 2.0, "max |tau_M| after the transient <= 2"))
    text = "Fig. 14: mu converges to constant values within +-0.01 rad/s^2"
    if _unlogged(result, ("mu1", "mu2", "mu3")):
        cl.append(_not_assessed("mu_range", text, 0.01, "rad/s^2", "mu"))
    else:
        m = max(result.stats(f"mu{i}")[1] for i in (1, 2, 3))
        cl.append(_claim("mu_range", text, 0.01, _round(m), "rad/s^2", m <= 0.01,
                         "max |mu| after the transient <= 0.01"))
    m = max(result.average_maxabs(f"u{i}", nav) for i in (1, 2, 3))
    raw = max(result.stats(f"u{i}")[1] for i in (1, 2, 3))
    cl.append(_claim("u_average_range", "Fig. 15: the average of u converges within +-24 V",
                     24.0, _round(m), "V", m <= 24.0,
                     f"1 s moving average after the transient; the raw max |u| is {raw:.1f} V"))
    text = "Fig. 16: the average of eta converges within +-0.2 m/s^2"
    if _unlogged(result, ("eta1", "eta2", "eta3")):
        cl.append(_not_assessed("eta_average_range", text, 0.2, "m/s^2", "eta"))
    else:
        m = max(result.average_maxabs(f"eta{i}", nav) for i in (1, 2, 3))
        cl.append(_claim("eta_average_range", text, 0.2, _round(m), "m/s^2", m <= 0.2,
                         "1 s moving average after the transient"))
    def residual(names, scale, unit):
        vals = ", ".join(f"{n} {scale * result.stats(n)[1]:.3g}" for n in names)
        return f"; max after {TRANSIENT:g} s ({unit}): {vals}"
    settle = "settling time into 5 % of the early peak (the run's end if never), <= "
    ts_eo = max(result.stats(n)[3] for n in ("e1", "e2", "e3"))
    cl.append(_claim("eo_settling", "Figs. 17-18: e1, e2, e3 converge to zero after about 4 s",
                     4.0, _round(ts_eo), "s", ts_eo <= 6.0, settle + "6 s"
                     + residual(("e1", "e2"), 1e3, "mm") + residual(("e3",), 180 / math.pi, "deg")))
    for cid, text, paper, limit, names, what, unit in (
            ("Sv_settling", "Fig. 19: S_v approaches zero from 4 s", 4.0, 6.0,
             ("Sv1", "Sv2", "Sv3"), "S_v", "rad/s"),
            ("ev_settling", "Figs. 20-21: e_v goes to zero from 4 s and stays there", 4.0, 6.0,
             ("ev1", "ev2", "ev3"), "e_v", "rad/s"),
            ("S_settling", "Fig. 22: S approaches zero very quickly from 0.2 s", 0.2, 0.5,
             ("S4", "S5", "S6"), "S", "m/s, m/s, rad/s")):
        if _unlogged(result, names):
            cl.append(_not_assessed(cid, text, paper, "s", what))
            continue
        ts = max(result.stats(n)[3] for n in names)
        cl.append(_claim(cid, text, paper, _round(ts), "s", ts <= limit,
                         settle + f"{limit:g} s" + residual(names, 1.0, unit)))
    ts_e = max(result.stats(n)[3] for n in ("e4", "e5", "e6"))
    cl.append(_claim("e_slower_than_eo", "Figs. 23-24: e4, e5, e6 converge to zero, more slowly "
                     "than e1, e2, e3", _round(ts_eo), _round(ts_e), "s",
                     ts_e > ts_eo and ts_e < t[-1] - TRANSIENT,
                     "paper = settling time of e_o; measured = settling time of e; holds if "
                     "e settles, later than e_o" + residual(("e4", "e5"), 1e3, "mm")
                     + residual(("e6",), 180 / math.pi, "deg")))
    thd = np.radians(result.scenario.controller.gains.theta_d_deg)
    after12 = t >= 12.0
    dev = max(_maxabs(np.degrees(result[f"theta{i + 1}"][after12] - thd[i])) for i in range(3))
    cl.append(_claim("theta_after_12s", "Fig. 25: after 12 s theta reaches (45, 90, -45) deg",
                     0.0, _round(dev), "deg", dev <= 0.5,
                     "max |theta - theta_d| after 12 s, <= 0.5 deg"))
    masks = phase_masks(result)
    for phase, papers in (("line", (0.0, -0.21, 0.21)), ("arc", (0.154, -0.382, 0.679))):
        mk = masks[phase]
        for i, paper in enumerate(papers, start=1):
            m = float(np.mean(result[f"w{i}"][mk])) if mk.any() else float("nan")
            tol = max(0.05 * abs(paper), 0.01)
            cl.append(_claim(f"w{i}_{phase}", f"Fig. 26: omega_{i} = {paper} rad/s on the "
                             f"{'straight lines' if phase == 'line' else 'left arcs'}", paper,
                             _round(m), "rad/s", abs(m - paper) <= tol,
                             f"mean inside the {phase} segments, within +-{tol:.3g} rad/s"))
    mk = masks["arc"]
    if mk.any():
        a3, a2 = abs(np.mean(result["w3"][mk])), abs(np.mean(result["w2"][mk]))
        cl.append(_claim("w3_gt_w2_arc", "Fig. 26: |omega_3| > |omega_2| on left arcs", True,
                         bool(a3 > a2), "", a3 > a2))
    after5 = t >= 5.0
    va = moving_average(result["vE"], nav)[after5]
    vR = result.scenario.path.speed
    dev = _maxabs(va[t[after5] < t[-1] - 1.0] - vR)
    cl.append(_claim("vE_after_5s", "Fig. 27: v_E is about 0.01 m/s from 5 s", vR,
                     _round(_mean(result["vE"][after5])), "m/s",
                     dev <= 0.1 * vR and full,
                     f"1 s average within +-10 % of v_R after 5 s; max deviation {dev:.2e} m/s"))
    dur = result.scenario.path_model.duration
    cl.append(_claim("total_time", "Fig. 29: the full time is 260.4 s", 260.4, _round(dur),
                     "s", abs(dur - 260.4) <= 0.01 * 260.4,
                     "path length / v_R; within 1 %"))
    return cl
