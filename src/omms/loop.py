"""The closed-loop kernel: control steps ``k0 .. k1-1`` of a run, in plain array code.

:func:`run_chunk` is the hot path of omms.  The reference engine runs it as
Python; the compiled engine (:mod:`omms.engine`) compiles this same function
and everything it calls.  It writes one row of :data:`COLUMNS` per control
step into ``out``, updates the plant state ``x`` and the controller state
``xc`` in place and reports how the run stands in ``status``:
``status[0]`` is one of the codes below, ``status[1]`` the last row written.
"""
from __future__ import annotations

import math

import numpy as np

from . import controllers, plant
from .actuators import saturate
from .arm import fk_local_t, jacobian_t, link_vectors
from .hierarchy import HP_ON, HP_STEPS, slave_step
from .endeffector import V_WE_t, posture_error_t, q_WE_t, target_point_local_t, tracking_error_t
from .linalg3 import matvec3_t, put3, row3, vec3
from .platform import wheel_directions, wheel_speeds_t
from .sensors import (SP_MODE, SP_TOUCH, hardware_measurement, ideal_measurement_into,
                      touch_correction)
from .sensors import ideal_measurement  # noqa: F401  (omms.twin.run takes it from here)

__all__ = ["COLUMNS", "run_chunk", "status_message", "RUNNING", "COMPLETED", "SINGULAR",
           "BAD_COMMAND", "DIVERGED"]

#: Columns of the time series, one row per control step, SI units, angles in rad.
COLUMNS = ("t", "X_R", "Y_R", "Phi_R", "X_E", "Y_E", "Phi_E", "X_C", "Y_C", "Phi_C",
           "theta1", "theta2", "theta3", "dX_C", "dY_C", "dPhi_C", "dtheta1", "dtheta2", "dtheta3",
           "e1", "e2", "e3", "e4", "e5", "e6", "de4", "de5", "de6", "ev1", "ev2", "ev3",
           "Sv1", "Sv2", "Sv3", "S4", "S5", "S6", "tau1", "tau2", "tau3", "mu1", "mu2", "mu3",
           "u1", "u2", "u3", "eta1", "eta2", "eta3", "w1", "w2", "w3", "fd1", "fd2", "fd3",
           "taud1", "taud2", "taud3", "vE", "dtheta1_d", "dtheta2_d", "dtheta3_d",
           "ddtheta1_d", "ddtheta2_d", "ddtheta3_d", "domega_c", "detJ", "nsat",
           "taud_hat1", "taud_hat2", "taud_hat3", "fd_hat1", "fd_hat2", "fd_hat3",
           "e1_meas", "e2_meas", "e3_meas", "e4_meas", "e5_meas", "e6_meas")

RUNNING, COMPLETED, SINGULAR, BAD_COMMAND, DIVERGED = 0, 1, 2, 3, 4

_C = {n: i for i, n in enumerate(COLUMNS)}
_L = {n: i for i, n in enumerate(controllers.LOG_NAMES)}
# Pairs (column, log index) of controller log entries copied into the time series.
_LOG_MAP = tuple((_C[n], _L[n]) for n in controllers.LOG_NAMES if n in _C)
_LOG_COLS = np.array([c for c, _ in _LOG_MAP], dtype=np.int64)
_LOG_IDX = np.array([i for _, i in _LOG_MAP], dtype=np.int64)
_NLOG = len(_LOG_MAP)
_C_T, _C_XR, _C_XC, _C_TH = _C["t"], _C["X_R"], _C["X_C"], _C["theta1"]
_C_TAU, _C_U, _C_W, _C_FD, _C_TAUD, _C_VE = (_C["tau1"], _C["u1"], _C["w1"], _C["fd1"],
                                            _C["taud1"], _C["vE"])
_L_DXE, _L_DYE, _L_DETJ = _L["dX_E"], _L["dY_E"], _L["detJ"]
_C_NSAT = _C["nsat"]
_C_XE, _C_E1, _C_E4, _C_EM = _C["X_E"], _C["e1"], _C["e4"], _C["e1_meas"]
_L_E1 = _L["e1"]
_L_THDD, _L_MU, _L_ETA = _L["ddtheta1_d"], _L["mu1"], _L["eta1"]
_L_THD, _L_VREF, _L_QDD = _L["dtheta1_d"], _L["vC_ref1"], _L["qdd_ref1"]


def run_chunk(k0, k1, n, x, xc, held, last, xs, hs, out, status, tk, ref, samples, p, mp,
              gains, opts, act, sp, hp, T, nsub, tt, tn, tsp):
    """Advance the closed loop through control steps ``k0 <= k < k1`` (of ``n + 1``).

    Parameters
    ----------
    k0, k1, n : int
        First and one-past-last step of this chunk; index of the run's last sample.
    x, xc : arrays
        Plant state (omms.plant) and controller state (omms.controllers), updated in place.
    held : (6,) array
        The command waiting to act, with a one-sample delay (updated in place).
    last : (12,) array
        What acted over the last period, for the controller: the mean command (V,
        N m), then 1 for each channel the actuators clipped (updated in place).
    xs : array
        Sensor state (omms.sensors.sensor_setup), updated in place.
    hs : array
        Slave controllers' state (omms.hierarchy), updated in place.
    out : (n + 1, len(COLUMNS)) array
        Time series, written row by row.
    status : (2,) array
        ``[code, last row written]``, updated in place.
    tk, ref, samples : arrays
        Sample times (s), the reference at each sample (omms.path) and the friction samples.
    p, mp : arrays
        True plant parameters and the controller's model (omms.plant.pack_params).
    gains, opts : arrays
        From omms.controllers.pack_gains and pack_options.
    act : (5,) array
        Actuator limits and delay (omms.actuators.pack_actuators).
    sp : array
        Sensor parameters (omms.sensors.sensor_setup).
    hp : array
        Master/slave hierarchy (omms.hierarchy.pack_hierarchy); off: single-rate loop.
    T : float
        Control period, s.
    nsub : int
        RK4 steps per control period.
    tt, tn, tsp : arrays
        The touch sensor's tables, noise samples (one row per sample) and parameters
        (omms.sensors.touch_setup); used with ``sensors.tracking = "touch"``.
    """
    h = T / nsub
    known = opts[controllers.O_DIST] == controllers.D_KNOWN
    pP = target_point_local_t(row3(gains, controllers.G_THD), p[plant.P_L1], p[plant.P_L2],
                              p[plant.P_L3])
    # The parameters as tuples: passed by value, they need no reference counting.
    pt, mpt = plant.params_t(p), plant.params_t(mp)
    hardware = sp[SP_MODE] > 0.5
    touch = sp[SP_TOUCH] > 0.5
    slaves = hp[HP_ON] > 0.5
    pid = opts[controllers.O_KIND] == controllers.K_PID
    ns = int(hp[HP_STEPS]) if slaves else 1
    hs_dt = T / ns
    nsub_s = max(1, nsub // ns)
    # Work buffers, allocated once per chunk: the steps themselves allocate nothing
    # (with ideal sensors and no slaves).
    sv = np.zeros(12)
    cmd_ff = np.zeros(6)
    d_known = np.zeros(6)
    uu = np.zeros(12)
    y = np.zeros(12)
    fd = np.zeros(3)
    taud = np.zeros(3)
    cmd = np.zeros(6)
    xc_new = np.zeros(controllers.NXC)
    log = np.zeros(len(controllers.LOG_NAMES))
    for k in range(k0, k1):
        t = tk[k]
        if hardware:
            y = hardware_measurement(x, xs, sp, mp[plant.P_L], mp[plant.P_R])
            if touch:
                touch_correction(y, x, xs, tt, tn[k], tsp, p[plant.P_L1], p[plant.P_L2],
                                 p[plant.P_L3], mp[plant.P_L1], mp[plant.P_L2], mp[plant.P_L3])
        else:
            ideal_measurement_into(x, y)
        put3(fd, 0, plant.disturbance_vector_t(x, row3(samples, k, 0), row3(samples, k, 3), pt))
        put3(taud, 0, plant.arm_disturbance_t(t, pt))
        if known:
            for i in range(3):
                d_known[i] = taud[i]
                d_known[3 + i] = fd[i]
        controllers.paper_step_into(y, ref[k], d_known, last, xc, mpt, gains, opts, T, cmd,
                                    xc_new, log)
        for i in range(controllers.NXC):
            xc[i] = xc_new[i]
        if slaves:
            # Set-points for the slaves: the rates the master's laws command (Eqs. 23, 39).
            slave_setpoints(sv, y, log, pid)
            for i in range(6):
                cmd_ff[i] = cmd[i]
            c0 = slave_step(cmd_ff, sv, 0.0, x, hs, hp, xs, sp, hardware, hs_dt, y[2],
                            mp[plant.P_L], mp[plant.P_R])
            for i in range(6):
                cmd[i] = c0[i]
        if act[4] > 0.5:  # one-sample computation delay
            for i in range(6):
                cmd[i], held[i] = held[i], cmd[i]
        for i in range(6):
            last[6 + i] = 0.0
        nsat = saturate(cmd, act, last[6:12])
        for i in range(6):
            last[i] = cmd[i]
        write_row(out[k], t, ref[k], x, log, cmd, fd, taud, nsat, not hardware, pt, pP)
        status[1] = k
        if abs(log[_L_DETJ]) <= controllers.DET_J_MIN:
            status[0] = SINGULAR
            return
        if not _all_finite(cmd):
            status[0] = BAD_COMMAND
            return
        if k == n:
            status[0] = COMPLETED
            return
        for i in range(6):
            uu[i] = cmd[i]
            uu[6 + i] = samples[k, i]
        if not slaves:
            x_new = plant.rk4_t(t, plant.state_t(x), plant.input_t(uu), pt, h, nsub)
            if not _all_finite(x_new):
                status[0] = DIVERGED
                return
            for i in range(plant.NX):
                x[i] = x_new[i]
            continue
        # Master/slave: the slaves run ns times per period; the observer sees their mean.
        for i in range(6):
            last[i] = 0.0
        for j in range(ns):
            if j > 0:
                cj = slave_step(cmd_ff, sv, j * hs_dt, x, hs, hp, xs, sp, hardware, hs_dt, y[2],
                                mp[plant.P_L], mp[plant.P_R])
                saturate(cj, act, last[6:12])
                for i in range(6):
                    uu[i] = cj[i]
            for i in range(6):
                last[i] += uu[i] / ns
            x_new = plant.rk4_t(t + j * hs_dt, plant.state_t(x), plant.input_t(uu), pt,
                                hs_dt / nsub_s, nsub_s)
            if not _all_finite(x_new):
                status[0] = DIVERGED
                return
            for i in range(plant.NX):
                x[i] = x_new[i]


def _all_finite(a) -> bool:
    """Whether every entry of the 1-D array or tuple ``a`` is finite (without a temporary)."""
    for i in range(len(a)):
        if not math.isfinite(a[i]):
            return False
    return True


def slave_setpoints(sv, y, log, pid):
    """Set-points for the slaves (omms.hierarchy) from the master's measurement and log.

    The paper's laws: the rates measured now and the accelerations the laws command
    (Eqs. 23, 39). The PID baseline: its rate set-points, with no ramp.
    """
    if pid:
        for i in range(3):
            sv[i] = log[_L_THD + i]
            sv[3 + i] = 0.0
            sv[6 + i] = log[_L_VREF + i]
            sv[9 + i] = 0.0
    else:
        for i in range(3):
            sv[i] = y[9 + i]
            sv[3 + i] = log[_L_THDD + i] + log[_L_MU + i]
            sv[6 + i] = y[3 + i]
            sv[9 + i] = log[_L_QDD + i] + log[_L_ETA + i]


def write_row(row, t, refk, x, log, cmd, fd, taud, nsat, exact, p, pP):
    """Fill one time-series row (:data:`COLUMNS`) for control step at time ``t`` (s).

    ``x`` is the true plant state (omms.plant layout), ``log`` the controller's
    log, ``cmd`` the command applied, ``fd``/``taud`` the true disturbances, ``p``
    the true plant's parameters and ``pP`` the target point (Eq. 33).  With
    ``exact`` measurements the controller's errors are the true ones and are
    copied; otherwise the true errors are computed from ``x``.
    """
    L1, L2, L3 = p[plant.P_L1], p[plant.P_L2], p[plant.P_L3]
    S, C = wheel_directions(x[2])
    qC, dqC = vec3(x, 0), vec3(x, 6)
    w = wheel_speeds_t(S, C, dqC, p[plant.P_L], p[plant.P_R])
    row[_C_T] = t
    for j in range(_NLOG):
        row[_LOG_COLS[j]] = log[_LOG_IDX[j]]
    for i in range(3):
        row[_C_XR + i] = refk[i]
        row[_C_XC + i] = x[i]
        row[_C_TAU + i] = cmd[3 + i]
        row[_C_U + i] = cmd[i]
        row[_C_W + i] = w[i]
        row[_C_FD + i] = fd[i]
        row[_C_TAUD + i] = taud[i]
    for i in range(9):
        row[_C_TH + i] = x[3 + i]
    # The true errors, from the plant's state; the controller's own are *_meas.  With
    # exact measurements (the model's link lengths are the plant's) they are the same.
    if not exact:
        X, Y, t123 = link_vectors(vec3(x, 3), L1, L2, L3)
        pE = fk_local_t(X, Y, t123)
        c, s = math.cos(x[2]), math.sin(x[2])
        qE = q_WE_t(qC, c, s, pE)
        VE = V_WE_t(dqC, c, s, pE, matvec3_t(jacobian_t(X, Y), vec3(x, 9)))
        eo = tracking_error_t(vec3(refk, 0), qE, math.cos(qE[2]), math.sin(qE[2]))
        ep = posture_error_t(qC, c, s, qE, pP)
        for i in range(3):
            row[_C_XE + i] = qE[i]
            row[_C_E1 + i] = eo[i]
            row[_C_E4 + i] = ep[i]
        row[_C_VE] = math.hypot(VE[0], VE[1])
    else:
        row[_C_VE] = math.hypot(log[_L_DXE], log[_L_DYE])
    for i in range(6):
        row[_C_EM + i] = log[_L_E1 + i]
    row[_C_NSAT] = nsat


def status_message(code: int, row: np.ndarray) -> str:
    """Human-readable status of a run from its code and its last row."""
    t = row[_C_T]
    if code == COMPLETED:
        return "completed"
    if code == SINGULAR:
        return f"stopped at t = {t:.3f} s: arm Jacobian singular (det J = {row[_C['detJ']]:.2e} m^2)"
    if code == BAD_COMMAND:
        return f"stopped at t = {t:.3f} s: non-finite control command"
    if code == DIVERGED:
        return f"stopped after t = {t:.3f} s: plant state diverged (non-finite)"
    return f"interrupted at t = {t:.3f} s"
