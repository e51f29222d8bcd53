"""The touch sensor of Fig. 6 (Eq. 47): its spec, the rail's tables, and study helpers.

The sensor's geometry and Eq. 47 are kernels (omms.kernels.touch, where the
geometry is described); the controller's use of it is omms.kernels.sensing.
This module builds the rail's tables from the path and holds the functions the
studies and tests use to look at the sensor alone: :func:`touch_errors`,
:func:`touch_reconstruction_error`, :func:`shift_reference`,
:func:`pose_with_error` and :func:`eq47_error_along_path`.

What the sensor cannot see: R* is a point of the rail, not the reference point
R(t) that moves along it in time. Eq. 47's e1 is only the geometric offset of R*
from E (``-r_r sin e3``); the along-track error relative to R(t) is not observable
from the rail. :func:`shift_reference` moves the touch errors from R* to another
rail point (e.g. R(t)) given an along-track estimate of R* from elsewhere
(odometry); docs/sensors.md discusses the choice.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import ConfigError, count, finite, nonnegative, param, positive
from ..kernels.endeffector import wrap_angle
from ..kernels.records import TouchParams
from ..kernels.touch import GUIDE_EXTENSION, contact, eq47, eq47_compensated, guide_point, readings
from .joints import adc_channel

__all__ = ["TouchSensorSpec", "GUIDE_EXTENSION", "WAVE_PIECES", "guide_table", "offset_table",
           "subdivide_table", "wavy_table", "laid_table", "touch_tables",
           "touch_errors", "touch_reconstruction_error", "shift_reference", "pose_with_error",
           "eq47_error_along_path", "draw_touch_noise"]

_G_S, _G_X, _G_Y, _G_H, _G_K = range(5)


@dataclass(frozen=True)
class TouchSensorSpec:
    """Touch sensor of Fig. 6: rollers, slider and the two potentiometers (docs/sensors.md).

    ====================  =====  ===========================================================
    field                 unit   source
    ====================  =====  ===========================================================
    roller_radius         m      assumption: 608 ball bearing as roller (22 mm OD); Eq. 47 r
    roller_offset         m      assumption: pivot to each roller centre, b = |O O3|
    slider_stroke         m      assumption: 50 mm linear potentiometer
    slider_center         m      assumption: d_e at mid-stroke minus the nominal -r_r
    bar_range_deg         deg    assumption: 340 deg electrical travel, rotary pot
    bar_center_deg        deg    assumption: psi at mid-travel (bar perpendicular to link 3)
    vref                  V      Section 4.4: PIC18F452 on 5 V
    adc_bits              bit    Section 4.4: PIC18F452 10-bit ADC
    noise_lsb             LSB    assumption: 0.5 LSB rms before quantisation
    linearity             1      assumption: 0 (calibrated); datasheets 0.1-1 %
    valid_margin_lsb      LSB    the master's check: a reading within this many codes of
                                 either end of a pot's range is not taken (the slider on
                                 its end stop: the rollers lifted off, or beyond the stroke)
    rail_offset_mm        mm     the rail as laid: a lateral offset from the planned path
                                 (+ left); assumption 0 (laid exactly)
    rail_rotation_deg     deg    the rail as laid: turned about the path's start;
                                 assumption 0
    rail_waviness_mm      mm     the rail as laid: a lateral waviness of this amplitude,
                                 ``A sin(2 pi s / wavelength + phase)`` at the planned
                                 arc length s (+ left); assumption 0 (straight and true)
    rail_wavelength_m     m      the waviness's wavelength along the rail; assumption
                                 0.5 m (a rail bent by hand between fixings)
    rail_waviness_phase_deg deg  its phase at the path's start; assumption 0
    ====================  =====  ===========================================================

    The rail's errors are what the controller cannot know: it reads Eq. 47 against the
    planned path. A wavy rail is held as short arcs (:func:`wavy_table`, 32 a wavelength).
    """

    roller_radius: float = param(0.011, "m", "assumption (608 bearing); Eq. 47 r_r", positive)
    roller_offset: float = param(0.02, "m", "assumption; Fig. 6 |O2 O3|", positive)
    slider_stroke: float = param(0.05, "m", "assumption (50 mm linear pot)", positive)
    slider_center: float = param(0.0, "m", "assumption", finite)
    bar_range_deg: float = param(340.0, "deg", "assumption (datasheet-typical)", positive)
    bar_center_deg: float = param(90.0, "deg", "assumption", finite)
    vref: float = param(5.0, "V", "Section 4.4 (PIC18F452)", positive)
    adc_bits: int = param(10, "bit", "Section 4.4 (PIC18F452)", count(1, 24))
    noise_lsb: float = param(0.5, "LSB", "assumption", nonnegative)
    linearity: float = param(0.0, "1", "assumption (calibrated)", nonnegative)
    valid_margin_lsb: int = param(2, "LSB", "the master's validity check", count(0, 100))
    rail_offset_mm: float = param(0.0, "mm", "assumption: laid exactly", finite)
    rail_rotation_deg: float = param(0.0, "deg", "assumption: laid exactly", finite)
    rail_waviness_mm: float = param(0.0, "mm", "assumption: a true rail", nonnegative)
    rail_wavelength_m: float = param(0.5, "m", "assumption: fixings every 0.5 m", positive)
    rail_waviness_phase_deg: float = param(0.0, "deg", "assumption", finite)

    def __post_init__(self):
        if self.bar_range_deg > 360.0:
            raise ConfigError("bar_range_deg", "a single-turn potentiometer covers <= 360 deg")
        if not 1 <= self.adc_bits <= 24:
            raise ConfigError("adc_bits", "must be between 1 and 24")
        if self.linearity >= 0.1:
            raise ConfigError("linearity", "must be < 0.1 (10 % of full scale)")
        if self.rail_waviness_mm:
            # The wave's own radius of curvature, 1 / (A (2 pi / wavelength)^2) at least,
            # must leave the rollers room to follow it (check_path, on the rail as laid).
            k = self.rail_waviness_mm * 1e-3 * (2 * math.pi / self.rail_wavelength_m) ** 2
            if not 1.0 / k > self.roller_radius + self.roller_offset:
                raise ConfigError("rail_waviness_mm", f"{self.rail_waviness_mm:g} mm at a "
                                  f"wavelength of {self.rail_wavelength_m:g} m bends the rail "
                                  f"to a radius of {1.0 / k:.3g} m, which the rollers (r_r + b"
                                  f" = {self.roller_radius + self.roller_offset:.3g} m) cannot "
                                  "follow")
            if self.rail_wavelength_m < 4 * self.roller_offset:
                raise ConfigError("rail_wavelength_m", f"{self.rail_wavelength_m:g} m is less "
                                  f"than four roller offsets (4 b = {4 * self.roller_offset:g} "
                                  "m): the bar would bridge the waves")

    @property
    def slider_lsb(self) -> float:
        """Resolution of d_e, m per ADC code (48.8 um by default)."""
        return self.slider_stroke / 2 ** self.adc_bits

    @property
    def bar_lsb(self) -> float:
        """Resolution of psi (and e3), rad per ADC code (5.80 mrad = 0.332 deg by default)."""
        return math.radians(self.bar_range_deg) / 2 ** self.adc_bits

    def check_path(self, min_radius: float) -> None:
        """Raise ConfigError if the rollers cannot follow arcs of radius ``min_radius`` (m)."""
        r, b = self.roller_radius, self.roller_offset
        if not min_radius - r > b:
            raise ConfigError("roller_radius", f"rollers (r_r + b = {r + b:.3g} m) do not fit "
                                               f"an arc of radius {min_radius:.3g} m")

    def params(self) -> TouchParams:
        """The kernels' :class:`~omms.kernels.records.TouchParams` (omms.kernels.touch)."""
        d_mid = -self.roller_radius + self.slider_center
        span = math.radians(self.bar_range_deg)
        return TouchParams(
            float(self.roller_radius), float(self.roller_offset),
            adc_channel(d_mid - 0.5 * self.slider_stroke, self.slider_stroke, self.vref,
                        self.adc_bits, noise_lsb=self.noise_lsb, linearity=self.linearity),
            adc_channel(math.radians(self.bar_center_deg) - 0.5 * span, span, self.vref,
                        self.adc_bits, noise_lsb=self.noise_lsb, linearity=self.linearity),
            float(self.valid_margin_lsb))


# --------------------------------------------------------------------------- rail tables


def guide_table(path) -> np.ndarray:
    """Plain-array table ``(n + 1, 5)`` of an :class:`omms.model.path.Path` (see module doc).

    Row ``i < n`` is segment i's start ``[s0, X0, Y0, heading0, kappa]`` (m, m, m,
    rad, 1/m, in W); row ``n`` is the end pose with ``kappa = 0`` (the straight
    continuation past the end).
    """
    s0 = path.junctions
    n = s0.size - 1
    table = np.zeros((n + 1, 5))
    for i in range(n):
        x, y, h, k = path.at_arclength(s0[i])
        table[i] = (s0[i], float(x), float(y), float(h), float(k))
    xe, ye, he = path.end
    table[n] = (s0[n], xe, ye, he, 0.0)
    return table


def offset_table(table: np.ndarray, offset: float) -> np.ndarray:
    """Table of the curve at signed lateral ``offset`` (m, + = left) from the curve ``table``.

    Segment i keeps its heading; its curvature becomes ``kappa / (1 - offset kappa)``
    and its length ``l (1 - offset kappa)``; the new ``s0`` is the arc length of the
    offset curve.  Needs ``1 - offset kappa > 0`` on every arc.
    """
    m = table.shape[0]
    out = np.empty((m, 5))
    s = table[0, _G_S]
    for i in range(m):
        h = table[i, _G_H]
        k = table[i, _G_K]
        g = 1.0 - offset * k
        out[i, _G_S] = s
        out[i, _G_X] = table[i, _G_X] - offset * math.sin(h)
        out[i, _G_Y] = table[i, _G_Y] + offset * math.cos(h)
        out[i, _G_H] = h
        out[i, _G_K] = k / g
        if i + 1 < m:
            s += (table[i + 1, _G_S] - table[i, _G_S]) * g
    return out


def subdivide_table(table: np.ndarray, max_length: float) -> np.ndarray:
    """The same curve as ``table`` with each segment cut into equal pieces of at most
    ``max_length`` (m): rows ``[s0, X0, Y0, heading0, kappa]`` as :func:`guide_table`."""
    rows = []
    n = table.shape[0] - 1
    for i in range(n):
        length = table[i + 1, _G_S] - table[i, _G_S]
        m = max(1, math.ceil(length / max_length - 1e-9))
        for j in range(m):
            ds = length * j / m
            x, y, h, k = guide_point(table, table[i, _G_S] + ds) if j else table[i, 1:5]
            rows.append((table[i, _G_S] + ds, x, y, h, table[i, _G_K]))
    rows.append(tuple(table[n]))
    return np.array(rows, dtype=float)


#: Pieces a wavelength of a wavy rail is held as (:func:`wavy_table`): its lateral error
#: against the wave it stands for is under 0.5 % of the amplitude (tests/test_touch_validity).
WAVE_PIECES = 32


def wavy_table(fine: np.ndarray, offset: float, amplitude: float, wavelength: float,
               *, phase: float) -> np.ndarray:
    """The curve at the lateral distance ``w(s) = offset + amplitude sin(2 pi s /
    wavelength + phase)`` (m, + left) from the curve ``fine`` at its arc length ``s``, as
    one arc a row of ``fine`` (cut short enough: :func:`subdivide_table`).

    Each piece ends in the offset curve's heading, ``heading + atan2(w', 1 - kappa w)``,
    and starts in the last one's end heading; its length is the offset curve's (Simpson's
    rule over the piece) and its curvature the change of heading over that length. The
    points follow from the arcs, so the table is one smooth (G1) curve, as the contact's
    Newton steps need.
    """
    two_pi_l = 2.0 * math.pi / wavelength

    def w(s):
        return offset + amplitude * math.sin(two_pi_l * s + phase)

    def dw(s):
        return amplitude * two_pi_l * math.cos(two_pi_l * s + phase)

    def heading(s, h, k):
        return h + math.atan2(dw(s), 1.0 - k * w(s))

    def speed(s, k):
        return math.hypot(1.0 - k * w(s), dw(s))

    m = fine.shape[0]
    out = np.empty((m, 5))
    s0, x0, y0, h0 = fine[0, _G_S], fine[0, _G_X], fine[0, _G_Y], fine[0, _G_H]
    x, y = x0 - w(s0) * math.sin(h0), y0 + w(s0) * math.cos(h0)
    sigma = 0.0
    for i in range(m - 1):
        a, b = fine[i, _G_S], fine[i + 1, _G_S]
        k = fine[i, _G_K]
        # The start heading is the last piece's end heading: where the plan's curvature
        # jumps, the ideal offset curve turns by about w' w dkappa (1e-5 rad at 0.5 mm);
        # the table stays smooth instead.
        h_start = heading(a, fine[i, _G_H], k) if i == 0 else h_end
        h_end = heading(b, fine[i, _G_H] + k * (b - a), k)
        length = (b - a) / 6.0 * (speed(a, k) + 4.0 * speed(0.5 * (a + b), k) + speed(b, k))
        kap = (h_end - h_start) / length
        out[i] = (sigma, x, y, h_start, kap)
        if kap == 0.0:
            x, y = x + length * math.cos(h_start), y + length * math.sin(h_start)
        else:
            x = x + (math.sin(h_end) - math.sin(h_start)) / kap
            y = y - (math.cos(h_end) - math.cos(h_start)) / kap
        sigma += length
    b = fine[m - 1, _G_S]
    out[m - 1] = (sigma, x, y, heading(b, fine[m - 1, _G_H], 0.0), 0.0)
    return out


def laid_table(table: np.ndarray, offset: float, rotation: float, waviness: float = 0.0,
               *, wavelength: float = 0.5, phase: float = 0.0) -> np.ndarray:
    """The rail as laid: ``table`` offset laterally by ``offset`` (m, + left, as
    :func:`offset_table`), wavy with amplitude ``waviness`` (m) at ``wavelength`` (m) and
    ``phase`` (rad) (:func:`wavy_table`; then ``table`` must be cut into pieces of at most
    a :data:`WAVE_PIECES`-th of the wavelength) and turned by ``rotation`` (rad) about its
    start point."""
    if waviness:
        out = wavy_table(table, offset, waviness, wavelength, phase=phase)
    else:
        out = offset_table(table, offset) if offset else table.copy()
    if rotation:
        x0, y0 = table[0, _G_X], table[0, _G_Y]
        c, s = math.cos(rotation), math.sin(rotation)
        dx, dy = out[:, _G_X] - x0, out[:, _G_Y] - y0
        out[:, _G_X] = x0 + c * dx - s * dy
        out[:, _G_Y] = y0 + s * dx + c * dy
        out[:, _G_H] = out[:, _G_H] + rotation
    return out


def touch_tables(path, spec: TouchSensorSpec) -> np.ndarray:
    """``(3, n + 1, 5)``: tables of the rail as laid, of its roller-centre curve (offset
    ``-r_r``), and of the rail as planned (the path: what the controller reads Eq. 47
    against). Without rail errors the first and the last are the same table."""
    g = guide_table(path)
    arcs = g[:-1, _G_K] != 0.0
    if np.any(arcs):
        spec.check_path(float(np.min(1.0 / np.abs(g[:-1, _G_K][arcs]))))
    if spec.rail_waviness_mm:
        # The plan cut into the wave's pieces: the same lines and arcs, row for row with
        # the wavy rail (the tables are stacked).
        g = subdivide_table(g, spec.rail_wavelength_m / WAVE_PIECES)
    laid = laid_table(g, spec.rail_offset_mm * 1e-3, math.radians(spec.rail_rotation_deg),
                      spec.rail_waviness_mm * 1e-3, wavelength=spec.rail_wavelength_m,
                      phase=math.radians(spec.rail_waviness_phase_deg))
    return np.stack((laid, offset_table(laid, -spec.roller_radius), g))


# --------------------------------------------------------------------------- studies


def touch_errors(p_WE, phi3_W: float, tables: np.ndarray, tp: TouchParams, *, noise,
                 kappa: float, compensate: bool) -> np.ndarray:
    """The measured tracking errors: geometry, ADC, then Eq. 47.

    Parameters
    ----------
    p_WE : (2,) or (3,) array
        End-effector point in W, m.
    phi3_W : float
        Direction of link 3 in W, rad.
    tables : (2, n + 1, 5) array
        :func:`touch_tables`.
    tp : TouchParams
        :meth:`TouchSensorSpec.params`.
    noise : (2,) array
        Standard normal samples for the two ADC channels.
    kappa : float
        Curvature used by the compensated reconstruction, 1/m.
    compensate : bool
        Use Eq. 47 compensated for the curvature instead of the printed Eq. 47.

    Returns
    -------
    (3,) array
        ``[e1, e2, e3]`` (m, m, rad) in the end-effector frame, relative to R*,
        the rail point under the pivot (not to R(t)).
    """
    g = contact(p_WE, phi3_W, tables, tp)
    rd = readings(g.d_e, g.psi, tp, noise[0], noise[1])
    if compensate:
        return np.array(eq47_compensated(rd[0], rd[1], tp.roller_radius, tp.roller_offset,
                                         kappa))
    return np.array(eq47(rd[0], rd[1], tp.roller_radius))


def touch_reconstruction_error(q_WE, phi3_W: float, tables: np.ndarray, tp: TouchParams,
                               *, compensate: bool) -> np.ndarray:
    """Error of Eq. 47's reconstruction for one pose, without quantisation.

    Parameters
    ----------
    q_WE : (3,) array
        End-effector posture ``[X_E, Y_E, Phi_E]`` in W, m, m, rad.
    phi3_W : float
        Direction of link 3 in W, rad (``Phi_E + pi/2`` in omms).
    tables, tp
        :func:`touch_tables` and :meth:`TouchSensorSpec.params`.
    compensate : bool
        Reconstruct with Eq. 47 compensated for the curvature at R*.

    Returns
    -------
    (3,) array
        ``e_rec - e_true`` (m, m, rad; angle wrapped to [-pi, pi)), where
        ``e_true = A(Phi_E) (q_R* - q_E)`` (Eq. 19) with R* the rail point under
        the pivot.
    """
    g = contact(q_WE, phi3_W, tables, tp)
    if compensate:
        rec = eq47_compensated(g.d_e, g.psi, tp.roller_radius, tp.roller_offset, g.kappa_Rs)
    else:
        rec = eq47(g.d_e, g.psi, tp.roller_radius)
    c, s = math.cos(q_WE[2]), math.sin(q_WE[2])
    dx, dy = g.X_Rs - q_WE[0], g.Y_Rs - q_WE[1]
    return np.array([rec[0] - (c * dx + s * dy), rec[1] - (-s * dx + c * dy),
                     wrap_angle(rec[2] - wrap_angle(g.Phi_Rs - q_WE[2]))])


def shift_reference(e_o, guide: np.ndarray, s_from: float, s_to: float) -> np.ndarray:
    """Move tracking errors from one rail point to another.

    Parameters
    ----------
    e_o : (3,) array
        Errors relative to ``R_a = p(s_from)``, end-effector frame, m, m, rad.
    guide : (n + 1, 5) array
        The rail's table (``tables[0]``).
    s_from, s_to : float
        Arc lengths of R_a and R_b, m.

    Returns
    -------
    (3,) array
        ``A(Phi_E) (q_Rb - q_E)`` (m, m, rad) with ``R_b = p(s_to)`` and
        ``Phi_E = Phi_Ra - e3``: exact for any two rail points. With ``s_from`` an
        estimate of R*'s arc length (odometry) and ``s_to = v_R t`` it turns the
        touch sensor's errors into errors relative to R(t).
    """
    xa, ya, ha, _ka = guide_point(guide, s_from)
    xb, yb, hb, _kb = guide_point(guide, s_to)
    phi_e = ha - e_o[2]
    c, s = math.cos(phi_e), math.sin(phi_e)
    dx, dy = xb - xa, yb - ya
    return np.array([e_o[0] + c * dx + s * dy, e_o[1] - s * dx + c * dy,
                     wrap_angle(e_o[2] + hb - ha)])


def pose_with_error(path, s: float, e1: float, e2: float, *, e3: float) -> np.ndarray:
    """``q_WE`` (m, m, rad, W) whose error relative to the path point at ``s`` (m) is ``e1..e3``.

    Inverse of Eq. 19: ``Phi_E = Phi_R - e3``, ``p_E = p_R - R(Phi_E) [e1, e2]``.
    """
    x, y, h, _k = (float(v) for v in path.at_arclength(s))
    phi = h - e3
    c, sn = math.cos(phi), math.sin(phi)
    return np.array([x - (c * e1 - sn * e2), y - (sn * e1 + c * e2), phi])


def eq47_error_along_path(path, spec: TouchSensorSpec, s: np.ndarray, e2: float = 0.0,
                          *, e3: float = 0.0, compensate: bool = False) -> np.ndarray:
    """Eq. 47's reconstruction error ``(len(s), 3)`` (m, m, rad) along ``path``.

    At each arc length ``s`` (m) E is placed with error ``(0, e2, e3)`` relative to
    the path point (m, rad) and link 3 perpendicular to Phi_E (omms convention);
    the rows are :func:`touch_reconstruction_error`.
    """
    tables = touch_tables(path, spec)
    tp = spec.params()
    out = np.empty((len(s), 3))
    for i, si in enumerate(s):
        q = pose_with_error(path, float(si), 0.0, e2, e3=e3)
        out[i] = touch_reconstruction_error(q, q[2] + 0.5 * math.pi, tables, tp, compensate=compensate)
    return out


def draw_touch_noise(n_steps: int, rng: np.random.Generator) -> np.ndarray:
    """Standard normal samples ``(n_steps, 2)`` for the touch sensor's two ADC channels."""
    return rng.standard_normal((n_steps, 2))
