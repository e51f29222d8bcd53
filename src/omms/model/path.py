"""Reference trajectory: a path of straight lines and circular arcs (Fig. 9).

The reference point R moves along the path at constant speed ``v_R`` starting
at ``t = 0``; ``q_R = [X_R, Y_R, Phi_R]`` is its posture in the world frame W
(m, m, rad), ``Phi_R`` the path tangent's direction.  After the end of the path
R stays at the end point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import ConfigError, finite, one_of, param, positive

__all__ = ["Segment", "PathSpec", "Path", "PAPER_SEGMENTS"]


@dataclass(frozen=True)
class Segment:
    """One piece of the path.

    ``kind = "line"`` uses ``length`` (m); ``kind = "arc"`` uses ``radius`` (m)
    and ``angle_deg`` (deg, positive turns left, negative turns right).
    """

    kind: str = param("line", "", "Fig. 9", one_of("line", "arc"))
    length: float = param(0.0, "m", "Fig. 9", finite)
    radius: float = param(0.0, "m", "Fig. 9", finite)
    angle_deg: float = param(0.0, "deg", "Fig. 9", finite)

    def __post_init__(self):
        if self.kind == "line" and not self.length > 0:
            raise ConfigError("length", "a line segment needs length > 0")
        if self.kind == "arc":
            if not self.radius > 0:
                raise ConfigError("radius", "an arc segment needs radius > 0")
            if self.angle_deg == 0:
                raise ConfigError("angle_deg", "an arc segment needs a non-zero angle")

    @property
    def arc_length(self) -> float:
        """Length of the segment along the path, m."""
        if self.kind == "line":
            return self.length
        return self.radius * abs(math.radians(self.angle_deg))


#: Fig. 9 / Section 5.1: l1 = 0.3 m, arc (0.3 m, 90 deg), l2 = 0.3 m,
#: arc (0.3 m, 180 deg), l3 = 0.3 m, both arcs turning left.
PAPER_SEGMENTS = (Segment("line", length=0.3), Segment("arc", radius=0.3, angle_deg=90.0),
                  Segment("line", length=0.3), Segment("arc", radius=0.3, angle_deg=180.0),
                  Segment("line", length=0.3))


@dataclass(frozen=True)
class PathSpec:
    """Path and reference motion (Fig. 9, Table 2).

    ``X0, Y0, heading0_deg`` is R's posture at t = 0 (Table 2: X_R, Y_R, Phi_R).
    """

    X0: float = param(0.4, "m", "Table 2 X_R", finite)
    Y0: float = param(0.4, "m", "Table 2 Y_R", finite)
    heading0_deg: float = param(0.0, "deg", "Table 2 Phi_R", finite)
    speed: float = param(0.01, "m/s", "Table 2 v_R", positive)
    segments: tuple[Segment, ...] = param(PAPER_SEGMENTS, "", "Fig. 9")

    def __post_init__(self):
        if len(self.segments) == 0:
            raise ConfigError("segments", "the path needs at least one segment")


class Path:
    """Evaluate a :class:`PathSpec`: geometry as a function of arc length and of time."""

    def __init__(self, spec: PathSpec):
        self.spec = spec
        n = len(spec.segments)
        self._s0 = np.zeros(n + 1)
        self._x0 = np.zeros(n)
        self._y0 = np.zeros(n)
        self._h0 = np.zeros(n)
        self._kappa = np.zeros(n)
        x, y, h = spec.X0, spec.Y0, math.radians(spec.heading0_deg)
        for i, seg in enumerate(spec.segments):
            self._x0[i], self._y0[i], self._h0[i] = x, y, h
            ell = seg.arc_length
            self._s0[i + 1] = self._s0[i] + ell
            if seg.kind == "arc":
                k = math.copysign(1.0 / seg.radius, seg.angle_deg)
                self._kappa[i] = k
                dh = k * ell
                x += (math.sin(h + dh) - math.sin(h)) / k
                y += -(math.cos(h + dh) - math.cos(h)) / k
                h += dh
            else:
                x += ell * math.cos(h)
                y += ell * math.sin(h)
        self.end = (x, y, h)

    @property
    def length(self) -> float:
        """Total path length, m."""
        return float(self._s0[-1])

    @property
    def duration(self) -> float:
        """Time R takes to traverse the path at ``speed``, s."""
        return self.length / self.spec.speed

    @property
    def junctions(self) -> np.ndarray:
        """Arc length at the start of each segment and at the end, m."""
        return self._s0.copy()

    def at_arclength(self, s):
        """Pose and curvature at arc length ``s`` (m, scalar or array).

        Returns ``(X, Y, heading, kappa)`` in W (m, m, rad, 1/m); ``s`` is clipped
        to ``[0, length]``.
        """
        return self._geometry(s)[:4]

    def _geometry(self, s):
        """:meth:`at_arclength` and the sine and cosine of the heading (computed once)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        i = np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, len(self._kappa) - 1)
        ds = s - self._s0[i]
        h0, k = self._h0[i], self._kappa[i]
        # Sines and cosines of the segments' start headings, per segment then per sample.
        sh0, ch0 = np.sin(self._h0)[i], np.cos(self._h0)[i]
        arc = k != 0.0
        ksafe = np.where(arc, k, 1.0)
        h = h0 + k * ds
        sh, ch = np.sin(h), np.cos(h)
        x = np.where(arc, self._x0[i] + (sh - sh0) / ksafe, self._x0[i] + ds * ch0)
        y = np.where(arc, self._y0[i] - (ch - ch0) / ksafe, self._y0[i] + ds * sh0)
        return x, y, h, k, sh, ch

    def reference(self, t) -> np.ndarray:
        """Reference trajectory at times ``t`` (s): array ``(n, 9)``.

        Columns: ``q_R`` (X_R m, Y_R m, Phi_R rad), ``V_R = dq_R/dt`` (m/s, m/s,
        rad/s) and ``ddq_R`` (m/s^2, m/s^2, rad/s^2), all in W.  The acceleration
        is the centripetal one on arcs (the speed is constant); it jumps at
        junctions where the curvature does.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        v = self.spec.speed
        s = v * t
        x, y, h, k, sh, ch = self._geometry(s)
        moving = (s >= 0.0) & (s < self.length)
        vv = np.where(moving, v, 0.0)
        out = np.empty((t.size, 9))
        out[:, 0], out[:, 1], out[:, 2] = x, y, h
        out[:, 3] = vv * ch
        out[:, 4] = vv * sh
        out[:, 5] = vv * k
        out[:, 6] = -vv * vv * k * sh
        out[:, 7] = vv * vv * k * ch
        out[:, 8] = 0.0
        return out
