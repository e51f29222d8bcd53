"""Steady motion on each kind of path segment, in closed form: the wheel speeds Fig. 26 shows.

When the controllers have converged, the end-effector E moves along the path at the
reference speed ``v`` with its heading on the tangent (e1 = e2 = e3 = 0) and the arm holds
its desired posture ``theta_d`` (e4 = e5 = e6 = 0). On a segment of constant signed
curvature ``kappa`` (1/m, > 0 turning left, 0 on a line) the platform's body twist is then
constant, and so are the wheel speeds. The derivation (docs/paper-notes.md, "Wheel speeds
on any path"):

* ``p_P = (x_E, y_E)``: E in the platform frame P at ``theta_d`` (Eq. 16), m.
* ``delta = theta1_d + theta2_d + theta3_d - pi/2``: the heading of E relative to the
  platform (``Phi_E = Phi_C + delta``, docs/paper-notes.md, "The angle convention of Phi_E").
* ``p_WC = p_WE - R(Phi_C) p_P`` with ``dPhi_C/dt = dPhi_E/dt = kappa v``, so in P the
  platform's velocity is ``v (cos delta + kappa y_E, sin delta - kappa x_E)`` and its yaw
  rate ``kappa v``.
* Eq. 5 in P (heading 0): ``omega_i = (-sin a_i v_x + cos a_i v_y + L kappa v) / r``.

On the paper's path (``theta_d`` = (45, 90, -45) deg, so ``p_P = (0, D)``, ``D = 0.435 m``,
``delta = 0``) this is ``(0, -sin60 v, sin60 v) / r`` on the lines and
``(L w, -sin60 (1 + kappa D) v + L w, sin60 (1 + kappa D) v + L w) / r`` with ``w = kappa v``
on the arcs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kernels import platform
from ..kernels.arm import fk_local, link_vectors

__all__ = ["body_twist", "wheel_speeds", "SegmentKind", "segment_kinds", "inside"]


def _arm_offset(scenario) -> tuple[float, float, float]:
    """``(x_E, y_E, delta)``: E in P at the desired posture (m, m) and E's heading in P
    relative to the platform's X0 axis (rad)."""
    arm = scenario.robot.arm
    theta_d = tuple(math.radians(a) for a in scenario.controller.gains.theta_d_deg)
    x, y, t123 = fk_local(*link_vectors(theta_d, arm.L1, arm.L2, arm.L3))
    return x, y, t123 - math.pi / 2.0


def body_twist(kappa: float, v: float, p_P: tuple[float, float], delta: float = 0.0):
    """The platform's steady twist in its own frame P while E follows a segment.

    Parameters
    ----------
    kappa : float
        Signed curvature of the segment, 1/m (> 0 turns left, 0 for a line).
    v : float
        The reference speed v_R, m/s.
    p_P : (float, float)
        E in the platform frame P, m (Eq. 16 at the desired posture).
    delta : float, optional
        E's heading relative to the platform's X0 axis, rad (0 at the paper's posture).

    Returns
    -------
    (v_x, v_y, w) : tuple of float
        Platform velocity in P (m/s, m/s) and yaw rate (rad/s).
    """
    w = kappa * v
    return (v * math.cos(delta) + w * p_P[1], v * math.sin(delta) - w * p_P[0], w)


def wheel_speeds(kappa: float, v: float, scenario) -> tuple[float, float, float]:
    """Steady wheel speeds ``(omega_1, omega_2, omega_3)`` (rad/s) of ``scenario``'s robot
    while E follows a segment of curvature ``kappa`` (1/m) at speed ``v`` (m/s).

    Eq. 5 with the heading 0 (the twist is in P), on the true robot's ``L`` and ``r`` and
    arm (``scenario.robot``) at the desired posture ``controller.gains.theta_d_deg``.
    """
    x, y, delta = _arm_offset(scenario)
    pl = scenario.robot.platform
    vx, vy, w = body_twist(kappa, v, (x, y), delta)
    S, C = platform.wheel_directions(0.0)
    return tuple(float(z) for z in platform.wheel_speeds(S, C, (vx, vy, w), pl.L, pl.r))


@dataclass(frozen=True)
class SegmentKind:
    """The segments of a path that share one curvature, and their steady wheel speeds.

    Attributes
    ----------
    key : str
        Identifier used in claim ids: ``"line"``, ``"left_arc_r0.3"``, ``"right_arc_r0.25"``.
    label : str
        For people: ``"straight lines"``, ``"left arcs of radius 0.3 m"``.
    kappa : float
        Signed curvature, 1/m.
    expected : (float, float, float)
        Steady wheel speeds (:func:`wheel_speeds`), rad/s.
    spans : tuple of (float, float)
        When the reference point R is on each segment of this kind, s.
    """

    key: str
    label: str
    kappa: float
    expected: tuple
    spans: tuple


def _kind_of(seg) -> tuple[str, str]:
    if seg.kind == "line":
        return "line", "straight lines"
    side = "left" if seg.angle_deg > 0 else "right"
    return f"{side}_arc_r{seg.radius:g}", f"{side} arcs of radius {seg.radius:g} m"


def segment_kinds(scenario) -> list[SegmentKind]:
    """The path's segments grouped by kind (line, left or right arc of each radius), in
    the order each kind first appears, with their steady wheel speeds and time spans."""
    spec = scenario.path
    j = scenario.path_model.junctions / spec.speed
    groups: dict[str, list] = {}
    for i, seg in enumerate(spec.segments):
        key, label = _kind_of(seg)
        kappa = 0.0 if seg.kind == "line" else math.copysign(1.0 / seg.radius, seg.angle_deg)
        g = groups.setdefault(key, [label, kappa, []])
        g[2].append((float(j[i]), float(j[i + 1])))
    return [SegmentKind(key, label, kappa, wheel_speeds(kappa, spec.speed, scenario),
                        tuple(spans)) for key, (label, kappa, spans) in groups.items()]


def inside(t: np.ndarray, spans, margin: float, start: float) -> np.ndarray:
    """Samples of ``t`` (s) more than ``margin`` s inside one of ``spans`` and at or after
    ``start`` s: where the motion has settled into a segment's steady state."""
    m = np.zeros(t.size, bool)
    for a, b in spans:
        m |= (t > a + margin) & (t < b - margin)
    return m & (t >= start)
