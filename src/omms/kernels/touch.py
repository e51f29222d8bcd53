"""The touch sensor of Fig. 6 and Eq. 47 against the rail, as kernels.

Geometry (the assumptions are in docs/sensors.md, "Touch sensor"): a slider runs
along link 3 on the line through the end-effector point E; its displacement
``d_e`` (m) is measured by a linear potentiometer, from E along link 3's outward
direction ``u3 = [cos phi3, sin phi3]`` (W). The slider carries the pivot O
(rotary potentiometer) of a bar with two rollers of radius ``r_r`` whose centres
sit at ``+-b`` from O along the bar. Springs press both rollers against the rail,
whose working face is the planned path (lines and arcs); the rollers ride on its
right-hand side, so their centres lie on the offset curve ``c(s) = p(s) - r_r n(s)``.
The rotary pot reads ``psi``, the angle from ``-u3`` to the bar (rear to front
roller), counter-clockwise; ``psi = pi/2`` with the bar perpendicular to link 3.

Eq. 47 reads ``e3 = psi - pi/2``, ``e1 = -r_r sin e3``, ``e2 = d_e + r_r cos e3``:
exact relative to the rail point R* under the pivot on straight lines. On an arc
of curvature ``kappa`` the pivot sits at :func:`pivot_height` ``h(kappa) != r_r``;
:func:`eq47_compensated` uses ``h`` and is exact on lines and arcs.

Curves are tables ``(n + 1, 5)`` (omms.sensors.touch.guide_table), one row per
segment plus a final row for the end: ``[s0, X0, Y0, heading0, kappa]`` (m, m, m,
rad, 1/m, W); beyond both ends the rail continues straight along the end tangents
for :data:`GUIDE_EXTENSION`. ``tables`` stacks the rail and the roller-centre
curve, ``(2, n + 1, 5)``.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernel
from .adc import pot_code, pot_value
from .endeffector import wrap_angle
from .records import Contact

__all__ = ["GUIDE_EXTENSION", "guide_point", "guide_nearest", "pivot_height", "eq47_arc_bias",
           "contact", "codes", "lifted_codes", "valid", "values", "readings", "eq47",
           "eq47_compensated"]

#: Length of the straight rail past each end of the path, m (assumption). A finite
#: length matters: the paper path's last line, continued, passes 11 mm from its start.
GUIDE_EXTENSION = 0.1

_G_S, _G_X, _G_Y, _G_H, _G_K = range(5)   # columns of a curve table


@kernel
def _segment_pose(table: np.ndarray, i: int, ds: float):
    x0, y0, h0, k = table[i, _G_X], table[i, _G_Y], table[i, _G_H], table[i, _G_K]
    if k == 0.0:
        return x0 + ds * math.cos(h0), y0 + ds * math.sin(h0), h0
    h = h0 + k * ds
    return x0 + (math.sin(h) - math.sin(h0)) / k, y0 - (math.cos(h) - math.cos(h0)) / k, h


@kernel
def guide_point(table: np.ndarray, s: float):
    """Pose and curvature of the curve ``table`` at arc length ``s``.

    Parameters
    ----------
    table : (n + 1, 5) array
        :func:`guide_table` or :func:`offset_table`.
    s : float
        Arc length along the curve, m.

    Returns
    -------
    X, Y, heading, kappa : float
        Point (m, m) and tangent direction (rad) in W, curvature (1/m, + = left).
        Equals :meth:`omms.model.path.Path.at_arclength` on ``[0, length)``; outside it
        the curve continues straight along the end tangents (``kappa = 0``).
    """
    n = table.shape[0] - 1
    if s < table[0, _G_S]:
        x0, y0, h0 = table[0, _G_X], table[0, _G_Y], table[0, _G_H]
        ds = s - table[0, _G_S]
        return x0 + ds * math.cos(h0), y0 + ds * math.sin(h0), h0, 0.0
    i = n
    for j in range(n):
        if s < table[j + 1, _G_S]:
            i = j
            break
    x, y, h = _segment_pose(table, i, s - table[i, _G_S])
    return x, y, h, table[i, _G_K]


@kernel
def guide_nearest(table: np.ndarray, x: float, y: float) -> float:
    """Arc length of the point of curve ``table`` nearest to ``(x, y)``, in closed form.

    Parameters
    ----------
    table : (n + 1, 5) array
        :func:`guide_table` or :func:`offset_table`.
    x, y : float
        Query point in W, m.

    Returns
    -------
    float
        Arc length (m) of the foot of the normal through the point: each line
        and arc is projected exactly and the closest candidate wins (the end
        extensions of :data:`GUIDE_EXTENSION` included).
    """
    n = table.shape[0] - 1
    best_s = table[0, _G_S]
    best_d = np.inf
    for i in range(-1, n + 1):
        row = max(i, 0)
        if i == -1 or i == n:
            lo, hi, k = ((-GUIDE_EXTENSION, 0.0, 0.0) if i == -1
                         else (0.0, GUIDE_EXTENSION, 0.0))
        else:
            lo, hi, k = 0.0, table[i + 1, _G_S] - table[i, _G_S], table[i, _G_K]
        x0, y0, h0 = table[row, _G_X], table[row, _G_Y], table[row, _G_H]
        if k == 0.0:
            ds = (x - x0) * math.cos(h0) + (y - y0) * math.sin(h0)
        else:
            mx, my = x0 - math.sin(h0) / k, y0 + math.cos(h0) / k
            a = math.atan2(y - my, x - mx)
            ht = a + 0.5 * math.pi if k > 0.0 else a - 0.5 * math.pi
            mid = 0.5 * k * hi
            ds = (mid + wrap_angle(ht - h0 - mid)) / k
        ds = min(max(ds, lo), hi)
        if k == 0.0:
            px, py = x0 + ds * math.cos(h0), y0 + ds * math.sin(h0)
        else:
            px, py, _ = _segment_pose(table, row, ds)
        d = (px - x) ** 2 + (py - y) ** 2
        if d < best_d:
            best_d = d
            best_s = table[row, _G_S] + ds
    return best_s


@kernel
def pivot_height(r: float, b: float, kappa: float) -> float:
    """Distance (m) from the guide to the pivot when both rollers touch a curve of curvature kappa.

    Rollers of radius ``r`` on the right of the guide, centres at ``+-b`` from the
    pivot; ``kappa`` in 1/m, positive turning left.  Exactly
    ``(sqrt((1 + r kappa)^2 - b^2 kappa^2) - 1) / kappa``, written in a form
    that is exact at ``kappa = 0`` (where it is ``r``).
    """
    g = 1.0 + r * kappa
    return (2.0 * r + (r * r - b * b) * kappa) / (1.0 + math.sqrt(g * g - b * b * kappa * kappa))


@kernel
def eq47_arc_bias(r: float, b: float, kappa: float) -> float:
    """``r - pivot_height`` (m): Eq. 47's bias of e2 on an arc, ``b^2 kappa / 2`` to first order.

    Not on the loop's path (the loop uses the compensated Eq. 47); the analysis of
    docs/sensors.md.
    """
    return r - pivot_height(r, b, kappa)


@kernel
def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


@kernel
def contact(p_WE, phi3_W: float, tables, tp):
    """True geometry of the touch sensor: both rollers on the rail.

    Parameters
    ----------
    p_WE : 2- or 3-tuple
        End-effector point E ``(X_E, Y_E, ...)`` in W, m.
    phi3_W : float
        Direction of link 3 in W (``Phi_C + theta1 + theta2 + theta3``), rad.
    tables : (2, n + 1, 5) array
        The rail and the roller-centre curve (module docstring).
    tp : TouchParams

    Returns
    -------
    Contact
        The unquantised readings ``d_e`` (m) and ``psi`` (rad), the rail point R*
        under the pivot (pose, arc length, curvature), the contact residual (m) and
        ``ok`` (the rollers touch and the slider is within its stroke).

    Method: the rear and front roller centres are points ``c(s1), c(s3)`` of the
    roller-centre curve, ``|c(s3) - c(s1)| = 2 b``, whose midpoint lies on link 3's
    line through E; two equations in ``(s1, s3)``, solved by Newton's method from the
    closed-form nearest point, parametrised by the curve's own arc length so that the
    Jacobian is continuous across junctions.
    """
    guide = tables[0]
    cur = tables[1]
    b = tp.roller_offset
    ex, ey = p_WE[0], p_WE[1]
    ux, uy = math.cos(phi3_W), math.sin(phi3_W)
    # point of the roller curve on link 3's line: Newton on cross(u3, c(s) - E) = 0
    s = guide_nearest(cur, ex, ey)
    for _ in range(8):
        cx, cy, h, _k = guide_point(cur, s)
        f = _cross(ux, uy, cx - ex, cy - ey)
        df = _cross(ux, uy, math.cos(h), math.sin(h))
        if abs(df) < 1e-6:
            break
        step = -f / df
        step = min(max(step, -b), b)
        s += step
        if abs(step) < 1e-15:
            break
    s1, s3 = s - b, s + b
    for _ in range(30):
        x1, y1, h1, _k1 = guide_point(cur, s1)
        x3, y3, h3, _k3 = guide_point(cur, s3)
        dx, dy = x3 - x1, y3 - y1
        f1 = (dx * dx + dy * dy - 4.0 * b * b) / (4.0 * b)
        f2 = _cross(ux, uy, 0.5 * (x1 + x3) - ex, 0.5 * (y1 + y3) - ey)
        res = math.sqrt(f1 * f1 + f2 * f2)
        if res < 1e-14:
            break
        t1x, t1y, t3x, t3y = math.cos(h1), math.sin(h1), math.cos(h3), math.sin(h3)
        a11 = -(dx * t1x + dy * t1y) / (2.0 * b)
        a12 = (dx * t3x + dy * t3y) / (2.0 * b)
        a21 = 0.5 * _cross(ux, uy, t1x, t1y)
        a22 = 0.5 * _cross(ux, uy, t3x, t3y)
        det = a11 * a22 - a12 * a21
        if abs(det) < 1e-12:
            break
        d1 = (-f1 * a22 + f2 * a12) / det
        d3 = (-a11 * f2 + a21 * f1) / det
        d1 = min(max(d1, -b), b)
        d3 = min(max(d3, -b), b)
        s1 += d1
        s3 += d3
    x1, y1, _h1, _k1 = guide_point(cur, s1)
    x3, y3, _h3, _k3 = guide_point(cur, s3)
    ox, oy = 0.5 * (x1 + x3), 0.5 * (y1 + y3)
    chord = math.hypot(x3 - x1, y3 - y1)
    res = math.hypot((chord * chord - 4.0 * b * b) / (4.0 * b), _cross(ux, uy, ox - ex, oy - ey))
    wx, wy = (x3 - x1) / chord, (y3 - y1) / chord
    d_e = (ox - ex) * ux + (oy - ey) * uy
    psi = math.atan2(_cross(-ux, -uy, wx, wy), -ux * wx - uy * wy)
    ss = guide_nearest(guide, ox, oy)
    gx, gy, gh, gk = guide_point(guide, ss)
    lin = tp.slider
    inside = lin.x_min <= d_e <= lin.x_min + lin.x_span
    return Contact(d_e, psi, gx, gy, gh, ss, gk, res, res < 1e-9 and s1 < s3 and inside)


@kernel
def codes(d_e: float, psi: float, tp, n_lin: float, n_rot: float):
    """The ADC codes ``(slider, bar)`` of the touch sensor's two potentiometers.

    ``d_e`` and ``psi`` are the true slider displacement (m) and bar angle (rad)
    (:func:`contact`), ``n_lin, n_rot`` standard normal samples for the two pots;
    ``psi`` is unwrapped onto the rotary pot's travel around its centre.
    """
    rot = tp.bar
    centre = rot.x_min + 0.5 * rot.x_span
    psi_u = centre + wrap_angle(psi - centre)
    return (pot_code(d_e, tp.slider, n_lin), pot_code(psi_u, rot, n_rot))


@kernel
def lifted_codes(tp, n_lin: float, n_rot: float):
    """The ADC codes with the rollers off the rail: the springs push the slider onto its
    outer end stop and the bar to the middle of its travel (assumption)."""
    lin, rot = tp.slider, tp.bar
    return (pot_code(lin.x_min + lin.x_span, lin, n_lin),
            pot_code(rot.x_min + 0.5 * rot.x_span, rot, n_rot))


@kernel
def valid(slider: float, bar: float, tp) -> bool:
    """The master's check of a touch reading from its codes alone: neither pot within
    ``tp.valid_margin`` codes of an end of its range. A slider on its end stop (the
    rollers lifted off, or the rail beyond its stroke) or a bar beyond its pot's travel
    reads there; the true geometry is not consulted."""
    m = tp.valid_margin
    top_s, top_b = tp.slider.levels - 1.0 - m, tp.bar.levels - 1.0 - m
    return m <= slider <= top_s and m <= bar <= top_b


@kernel
def values(slider: float, bar: float, tp):
    """``(d_e, psi)`` (m, rad) as the master reconstructs them from the two ADC codes."""
    return (pot_value(slider, tp.slider), pot_value(bar, tp.bar))


@kernel
def readings(d_e: float, psi: float, tp, n_lin: float, n_rot: float):
    """Quantised readings ``(d_e, psi)`` (m, rad) as the master gets them: :func:`codes`,
    then :func:`values`."""
    c = codes(d_e, psi, tp, n_lin, n_rot)
    return values(c[0], c[1], tp)


@kernel
def eq47(d_e: float, psi: float, r: float):
    """Eq. 47: the tracking errors from the touch sensor's readings.

    Parameters
    ----------
    d_e : float
        Slider displacement, m.
    psi : float
        Bar angle, rad.
    r : float
        Roller radius r_r (the ``r`` of Eq. 47), m.

    Returns
    -------
    3-tuple
        ``(e1, e2, e3)`` (m, m, rad) in the end-effector frame (Eq. 19):
        ``e3 = psi - pi/2``, ``e1 = -r sin e3``, ``e2 = d_e + r cos e3``.  Exact
        relative to R* on a straight guide.
    """
    e3 = wrap_angle(psi - 0.5 * math.pi)
    return (-r * math.sin(e3), d_e + r * math.cos(e3), e3)


@kernel
def eq47_compensated(d_e: float, psi: float, r: float, b: float, kappa: float):
    """Eq. 47 with the pivot height :func:`pivot_height` in place of ``r``.

    Parameters
    ----------
    d_e, psi : float
        Readings, m and rad.
    r, b : float
        Roller radius and pivot-to-roller distance, m.
    kappa : float
        Curvature of the guide at R* (from the planned path at the estimated
        along-track position), 1/m.

    Returns
    -------
    3-tuple
        ``(e1, e2, e3)`` (m, m, rad), end-effector frame; exact relative to R* on
        lines and arcs of curvature ``kappa``.
    """
    return eq47(d_e, psi, pivot_height(r, b, kappa))
