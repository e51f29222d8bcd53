"""The paper's controllers: KC (Eq. 21), ISMC (Eqs. 22-26, 44), DSMC (Eqs. 37-40, 45).

One control step is the pure function :func:`paper_step`; its only memory is
the explicit state vector ``xc`` it takes and returns.  It sees the plant only
through the measurement ``y`` and, in the paper's "disturbance known" mode,
the disturbance values handed to it explicitly by the loop.  Its model of the
plant (``mp``, packed like :func:`omms.plant.pack_params`) is a separate object
from the true plant's parameters, so that model mismatch can be studied.

Inputs of :func:`paper_step`
============================

===========  =====  ===========================================  ==================
name         size   content                                      unit
===========  =====  ===========================================  ==================
y            12     measured q_WC, dq_WC, theta, dtheta          as plant state
ref          9      q_R, V_R, ddq_R (omms.path.Path.reference)   m, rad, s
d_known      6      tau_1d (Eq. 22) and f_d (Eq. 38), or zeros   N m, N
u_applied    12     what acted over the last period, clip flags  V, N m
xc           NXC    controller state, see ``XC_NAMES``
===========  =====  ===========================================  ==================

Outputs: the command ``[u1, u2, u3, tau_M1, tau_M2, tau_M3]`` (V, N m), the new
state and a log vector named by :data:`LOG_NAMES`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import arm, coupling
from .config import ConfigError, nonnegative, one_of, param, positive
from .endeffector import (V_WE_t, posture_error_rate_t, posture_error_t, q_WE_t,
                          target_point_local_t, tracking_error_t)
from .linalg3 import (add3, div3, mattvec3_t, matvec3_t, mul3, put3, put3s, row3, scale3,
                      solve3_t, sub3, vec3)
from .platform import wheel_directions, wheel_matrix_inverse_t, wheel_matrix_t
from .plant import (P_ALPHA, P_BETA, P_G, P_I, P_L, P_L1, P_L2, P_L3, P_M, P_M1, P_M2, P_M3,
                    P_PRINTED)

__all__ = ["Gains", "ControllerSpec", "sat", "paper_step", "paper_step_into", "pack_gains",
           "pack_options", "LOG_NAMES", "XC_NAMES", "initial_state"]


@dataclass(frozen=True)
class Gains:
    """Controller gains after Table 2 (see docs/paper-notes.md, "Gain list").

    ``Pv`` and ``P`` resolve the printed list's repeated names: the list runs
    in pairs (ISMC gain, DSMC gain) as ``Qv, Q`` do, so the printed
    "P4 = P5 = P6 = 0.3" is the ISMC's ``P_v`` and the printed
    "Q4 = 0.2, P5 = P6 = 0.2" the DSMC's ``P`` (Q4 a typo for P4).
    """

    K: tuple[float, float, float] = param((1.7, 1.7, 1.7), "1/s", "k1..k3, Eq. 21", positive)
    Kv: tuple[float, float, float] = param((0.2, 0.2, 0.2), "1/s", "k_v1..3, Eq. 25", positive)
    k: tuple[float, float, float] = param((0.4, 1.5, 0.4), "1/s", "k4..k6, Eq. 37", positive)
    Pv: tuple[float, float, float] = param((0.3, 0.3, 0.3), "rad/s^2", "P_v, Eqs. 26/44",
                                           nonnegative)
    Qv: tuple[float, float, float] = param((15.0, 15.0, 15.0), "1/s", "Q_v4..6, Eqs. 26/44",
                                           nonnegative)
    P: tuple[float, float, float] = param((0.2, 0.2, 0.2), "m/s^2", "P4..P6, Eqs. 40/45",
                                          nonnegative)
    Q: tuple[float, float, float] = param((20.0, 20.0, 20.0), "1/s", "Q4..Q6, Eqs. 40/45",
                                          nonnegative)
    delta: float = param(0.1, "m/s or rad/s", "delta, Eq. 46", positive)
    theta_d_deg: tuple[float, float, float] = param((45.0, 90.0, -45.0), "deg",
                                                    "Section 3.2 desired posture")
    observer_bandwidth: tuple[float, float] = param((30.0, 30.0), "rad/s",
                                                    "disturbance observer (arm, platform)",
                                                    positive)

    def __post_init__(self):
        if abs(math.sin(math.radians(self.theta_d_deg[1]))) < 1e-3:
            raise ConfigError("theta_d_deg", "desired posture is singular (theta2 = 0 or 180 deg)")


@dataclass(frozen=True)
class PIDGains:
    """The PID baseline (``controller.kind = "pid"``; needs ``hierarchy.enabled``).

    No plant model and no feed-forward: the master runs the kinematic
    controller (Eq. 21) for the joint-rate set-points, and a PI law on the
    posture error for the platform velocity set-point,
    ``v_C,ref = V_E + G^T (posture_kp e + posture_ki int(e))`` in W.  The slave
    loops of omms.hierarchy (PI on each motor's rate) do the rest, so the arm
    runs a joint-space PID against the integrated reference.
    """

    posture_kp: tuple[float, float, float] = param((1.0, 1.0, 1.0), "1/s", "", nonnegative)
    posture_ki: tuple[float, float, float] = param((0.1, 0.1, 0.1), "1/s^2", "", nonnegative)


KINDS = ("paper", "pid")

#: Options of the paper controller and what each means (docs/paper-notes.md).
THETA_DD_D = ("difference", "zero")            # Eq. 22's ddtheta_d
QDD_REF = ("reference", "difference", "zero")  # Eq. 38's reference acceleration
OMEGA_DOT = ("commanded", "difference", "zero")  # Eq. 40's d(omega_c)/dt
PHI_DOT_E = ("commanded", "measured")          # Phi_E rate inside dA/dt of Eq. 21
SWITCHING = ("sat", "sign", "none")            # Eqs. 44-46, Eqs. 26/40, or computed torque
DISTURBANCE = ("known", "unknown", "observer")  # tau_1d, u_d in Eqs. 22/38
COUPLING = ("none", "model")                   # Eqs. 12/18 alone, or with omms.coupling


@dataclass(frozen=True)
class ControllerSpec:
    """The paper controller's settings.

    ``disturbance = "known"`` is the paper's law, which feeds the true tau_1d
    and u_d to Eqs. 22 and 38; it is not realisable on a real robot.
    ``switching = "none"`` drops the switching terms of Eqs. 44-45, which turns
    the ISMC and the DSMC into computed-torque laws with PD action on
    (integral of e_v, e_v) and on (e, de): the computed-torque baseline.

    ``anti_windup = true`` stops the ISMC's integral of e_v (Eq. 25) for a
    joint whose torque the actuators clipped during the last period
    (conditional integration).

    ``"unknown"`` drops those terms.  ``"observer"`` puts in their place the
    estimates of a disturbance observer: the residual of the controller's own
    model over the last period, from the command applied and the measured rate
    change, low-pass filtered at ``gains.observer_bandwidth``::

        tau_d_hat <- tau_d_hat + g (tau_applied - M1 (dtheta_k - dtheta_k-1)/T - V1 - G1 - tau_d_hat)
        f_d_hat   <- f_d_hat + g (alpha H^-T u_applied - V dq_k - M (dq_k - dq_k-1)/T - f_d_hat)

    with ``g = 1 - exp(-bandwidth T)``.

    ``coupling = "model"`` adds to the controller's model what Eqs. 12 and 18
    leave out (omms.coupling): the ISMC supplies the torques that the platform's
    commanded motion puts on the arm, and the DSMC the force and moment with which
    the arm, moving as commanded, pushes on the platform (joint 1's motor reacts
    with ``-tau1`` on its yaw). The observer then estimates only what remains.
    The paper's law is ``"none"``.
    """

    kind: str = param("paper", "", "Section 3; baselines", one_of(*KINDS))
    disturbance: str = param("known", "", "Eqs. 22, 38", one_of(*DISTURBANCE))
    gains: Gains = Gains()
    pid: PIDGains = PIDGains()
    theta_dd_d: str = param("difference", "", "Eq. 22", one_of(*THETA_DD_D))
    qdd_ref: str = param("reference", "", "Eq. 38", one_of(*QDD_REF))
    omega_dot: str = param("commanded", "", "Eq. 40", one_of(*OMEGA_DOT))
    phi_dot_E: str = param("commanded", "", "Eq. 21", one_of(*PHI_DOT_E))
    switching: str = param("sat", "", "Eqs. 44-46", one_of(*SWITCHING))
    anti_windup: bool = param(False, "", "Eq. 25 under saturation")
    coupling: str = param("none", "", "arm-platform coupling in the model (omms.coupling)",
                          one_of(*COUPLING))


LOG_NAMES = ("X_E", "Y_E", "Phi_E", "dX_E", "dY_E", "dPhi_E", "e1", "e2", "e3",
             "e4", "e5", "e6", "de4", "de5", "de6", "ev1", "ev2", "ev3", "Sv1", "Sv2", "Sv3",
             "S4", "S5", "S6", "mu1", "mu2", "mu3", "eta1", "eta2", "eta3",
             "dtheta1_d", "dtheta2_d", "dtheta3_d", "ddtheta1_d", "ddtheta2_d", "ddtheta3_d",
             "domega_c", "detJ", "taud_hat1", "taud_hat2", "taud_hat3",
             "fd_hat1", "fd_hat2", "fd_hat3", "vC_ref1", "vC_ref2", "vC_ref3",
             "qdd_ref1", "qdd_ref2", "qdd_ref3")
XC_NAMES = ("Iv1", "Iv2", "Iv3", "dtheta1_d_prev", "dtheta2_d_prev", "dtheta3_d_prev",
            "omega_c_prev", "dX_E_prev", "dY_E_prev", "dPhi_E_prev", "started",
            "taud_hat1", "taud_hat2", "taud_hat3", "fd_hat1", "fd_hat2", "fd_hat3",
            "dtheta1_prev", "dtheta2_prev", "dtheta3_prev", "dX_C_prev", "dY_C_prev",
            "dPhi_C_prev", "Ie4", "Ie5", "Ie6")
NXC = len(XC_NAMES)

# Rows of the packed gain array.
G_K, G_KV, G_k, G_PV, G_QV, G_P, G_Q, G_DELTA, G_THD, G_OBS, G_PKP, G_PKI = range(12)
# Entries of the packed option array; O_DIST holds the index in DISTURBANCE.
O_DIST, O_THDD, O_QDD, O_OMDOT, O_PHIDOT, O_SIGN, O_KIND, O_AW, O_COUP = range(9)
K_PAPER, K_PID = range(2)
D_KNOWN, D_UNKNOWN, D_OBSERVER = range(3)

#: |det J| below this (m^2) means the Jacobian of Eq. 17 is singular.
DET_J_MIN = 1e-8


def pack_gains(g: Gains, pid: PIDGains | None = None) -> np.ndarray:
    """Gains as a ``(12, 3)`` float array (rows K, Kv, k, Pv, Qv, P, Q, delta, theta_d [rad],
    observer bandwidths [rad/s], the PID baseline's posture kp and ki)."""
    pid = pid or PIDGains()
    out = np.zeros((12, 3))
    out[G_PKP], out[G_PKI] = pid.posture_kp, pid.posture_ki
    out[G_OBS, 0:2] = g.observer_bandwidth
    out[G_K], out[G_KV], out[G_k] = g.K, g.Kv, g.k
    out[G_PV], out[G_QV], out[G_P], out[G_Q] = g.Pv, g.Qv, g.P, g.Q
    out[G_DELTA] = g.delta
    out[G_THD] = np.radians(g.theta_d_deg)
    return out


def pack_options(spec: ControllerSpec) -> np.ndarray:
    """Controller options as an int array indexed by the ``O_*`` constants."""
    return np.array([DISTURBANCE.index(spec.disturbance), THETA_DD_D.index(spec.theta_dd_d),
                     QDD_REF.index(spec.qdd_ref), OMEGA_DOT.index(spec.omega_dot),
                     PHI_DOT_E.index(spec.phi_dot_E), SWITCHING.index(spec.switching),
                     KINDS.index(spec.kind), int(spec.anti_windup),
                     COUPLING.index(spec.coupling)],
                    dtype=np.int64)


def initial_state() -> np.ndarray:
    """Controller state at t = 0: zero integrals, no previous sample."""
    return np.zeros(NXC)


def sat(s: float, delta: float) -> float:
    """Saturation function of Eq. 46: ``s/delta`` clipped to [-1, 1]."""
    v = s / delta
    if v > 1.0:
        return 1.0
    if v < -1.0:
        return -1.0
    return v


def _switch(s: float, delta: float, mode: int) -> float:
    """The switching function of the option index ``mode`` (SWITCHING)."""
    if mode == 1:
        return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    if mode == 2:
        return 0.0
    return sat(s, delta)


def _observe(prev_a, prev_p, th, trig, dth, dqC, phi, S, C, u_applied, xc, M1, V1, G1, mp,
             gains, T, coupled):
    """One update of the disturbance observer (see :class:`ControllerSpec`).

    ``prev_a, prev_p`` are the last estimates of tau_1d (N m) and f_d (N, N, N m);
    ``S, C`` the wheel directions at the measured heading (omms.platform),
    ``trig`` from omms.arm.joint_trig(th) and ``M1, V1, G1`` the model's arm terms
    in tuple form (omms.arm). With
    ``coupled`` the coupling terms (omms.coupling), at the measured accelerations,
    are part of the model. Returns the new estimates as two 3-tuples.
    """
    ga = 1.0 - math.exp(-gains[G_OBS, 0] * T)
    gp = 1.0 - math.exp(-gains[G_OBS, 1] * T)
    acc = div3(sub3(dth, vec3(xc, 17)), T)
    raw_a = sub3(sub3(sub3(vec3(u_applied, 3), matvec3_t(M1, acc)), V1), G1)
    alpha, beta, Lp = mp[P_ALPHA], mp[P_BETA], mp[P_L]
    gen = mattvec3_t(wheel_matrix_t(S, C, Lp), vec3(u_applied, 0))
    dv = div3(sub3(dqC, vec3(xc, 20)), T)
    raw_p = (alpha * gen[0] - 1.5 * beta * dqC[0] - mp[P_M] * dv[0],
             alpha * gen[1] - 1.5 * beta * dqC[1] - mp[P_M] * dv[1],
             alpha * gen[2] - 3.0 * beta * Lp * Lp * dqC[2] - mp[P_I] * dv[2])
    if coupled:
        V1m = arm.coriolis_t(trig, (dth[0] + dqC[2], dth[1], dth[2]), mp[P_M1], mp[P_M2],
                             mp[P_M3], mp[P_L1], mp[P_L2], mp[P_L3], mp[P_PRINTED] != 0.0)
        coef = coupling.moment_coefficients(mp[P_M1], mp[P_M2], mp[P_M3], mp[P_L1], mp[P_L2],
                                            mp[P_L3])
        raw_a = sub3(raw_a, coupling.base_motion_torques(M1, V1m, V1, phi, th, dv[2], dv[0],
                                                         dv[1], coef))
        raw_p = sub3(raw_p, coupling.arm_reaction(phi, th, dqC[2], dth, dv[2], acc, dv[0], dv[1],
                                                  u_applied[3], coef,
                                                  mp[P_M1] + mp[P_M2] + mp[P_M3]))
    return (add3(prev_a, scale3(sub3(raw_a, prev_a), ga)),
            add3(prev_p, scale3(sub3(raw_p, prev_p), gp)))


def paper_step(y, ref, d_known, u_applied, xc, mp, gains, opts, T):
    """One sample of the paper's controller (KC + ISMC for the arm, DSMC for the platform).

    Parameters
    ----------
    y : (12,) array
        Measurement: q_WC (m, m, rad), dq_WC (m/s, m/s, rad/s), theta (rad), dtheta (rad/s).
    ref : (9,) array
        q_R, V_R, ddq_R in W at this sample.
    d_known : (6,) array
        tau_1d (N m) and f_d (N, N, N m) for the "disturbance known" mode; ignored otherwise.
    u_applied : (12,) array
        What acted on the plant over the last period: the mean command after the
        actuators' limits, delay and slave loops (V, N m), then 1.0 for each channel
        the actuators clipped during that period.
    xc : array
        Controller state (``XC_NAMES``).
    mp : array
        The controller's model of the plant, packed by :func:`omms.plant.pack_params`.
    gains : (12, 3) array
        From :func:`pack_gains`.
    opts : int array
        From :func:`pack_options`.
    T : float
        Control period, s.

    Returns
    -------
    cmd : (6,) array
        Wheel voltages (V) and joint torques (N m), held over the next period.
    xc_new : array
    log : (len(LOG_NAMES),) array
    """
    cmd = np.empty(6)
    xc_new = np.empty(NXC)
    log = np.empty(len(LOG_NAMES))
    paper_step_into(y, ref, d_known, u_applied, xc, mp, gains, opts, T, cmd, xc_new, log)
    return cmd, xc_new, log


def paper_step_into(y, ref, d_known, u_applied, xc, mp, gains, opts, T, cmd, xc_new, log):
    """:func:`paper_step` into ``cmd`` (6,), ``xc_new`` (NXC,) and ``log``; allocates nothing.

    ``xc_new`` must not be ``xc``.  Scalar code on 3-tuples (omms.linalg3): each
    sine and cosine is computed once and shared between the laws.
    """
    L1, L2, L3 = mp[P_L1], mp[P_L2], mp[P_L3]
    qC, dqC, th, dth = vec3(y, 0), vec3(y, 3), vec3(y, 6), vec3(y, 9)
    qR, VR, AR = vec3(ref, 0), vec3(ref, 3), vec3(ref, 6)
    K, Kv, k = row3(gains, G_K), row3(gains, G_KV), row3(gains, G_k)
    Pv, Qv, P, Q = row3(gains, G_PV), row3(gains, G_QV), row3(gains, G_P), row3(gains, G_Q)
    delta = gains[G_DELTA, 0]
    switch_mode = opts[O_SIGN]
    started = xc[10] > 0.5
    zero = (0.0, 0.0, 0.0)

    mode = opts[O_DIST]
    printed = mp[P_PRINTED] != 0.0
    trig = arm.joint_trig(th)
    M1 = arm.mass_matrix_t(trig, mp[P_M1], mp[P_M2], mp[P_M3], L1, L2, L3, printed)
    V1 = arm.coriolis_t(trig, dth, mp[P_M1], mp[P_M2], mp[P_M3], L1, L2, L3, printed)
    G1 = arm.gravity_t(th, mp[P_M1], mp[P_M2], mp[P_M3], L1, mp[P_G], printed)
    Sw, Cw = wheel_directions(qC[2])
    dist_a = zero
    dist_p = zero
    if mode == D_KNOWN:
        dist_a, dist_p = vec3(d_known, 0), vec3(d_known, 3)
    elif mode == D_OBSERVER:
        dist_a, dist_p = vec3(xc, 11), vec3(xc, 14)
        if started:
            dist_a, dist_p = _observe(dist_a, dist_p, th, trig, dth, dqC, qC[2], Sw, Cw,
                                      u_applied, xc, M1, V1, G1, mp, gains, T,
                                      opts[O_COUP] == 1)

    X, Y, t123 = arm.link_vectors(th, L1, L2, L3)
    pE = arm.fk_local_t(X, Y, t123)
    J = arm.jacobian_t(X, Y)
    cC, sC = math.cos(qC[2]), math.sin(qC[2])
    qE = q_WE_t(qC, cC, sC, pE)
    VE = V_WE_t(dqC, cC, sC, pE, matvec3_t(J, dth))
    detJ = arm.jacobian_det(th, L1, L2)

    # --- Kinematic controller, Eq. 21 -------------------------------------
    cE, sE = math.cos(qE[2]), math.sin(qE[2])
    eo = tracking_error_t(qR, qE, cE, sE)
    if opts[O_PHIDOT] == 0:
        # The Phi_E rate that Eq. 21 itself commands (row 3 of Eq. 29): it makes
        # dA/dt A^-1 exact whenever the arm follows dtheta_d, without an algebraic loop.
        phidot_E = VR[2] + K[2] * eo[2]
    else:
        phidot_E = VE[2]
    w0 = phidot_E * eo[1] + K[0] * eo[0]
    w1 = -phidot_E * eo[0] + K[1] * eo[1]
    w2 = K[2] * eo[2]
    VE_des = (VR[0] + cE * w0 - sE * w1, VR[1] + sE * w0 + cE * w1, VR[2] + w2)
    rx, ry = cC * pE[0] - sC * pE[1], sC * pE[0] + cC * pE[1]
    om = dqC[2]
    gx = VE_des[0] - dqC[0] + om * ry
    gy = VE_des[1] - dqC[1] - om * rx
    local = (cC * gx + sC * gy, -sC * gx + cC * gy, VE_des[2] - om)
    thd_dot = zero
    if abs(detJ) > DET_J_MIN:
        thd_dot = solve3_t(J, local)

    # --- ISMC, Eqs. 22-26 and 44 ------------------------------------------
    thdd_d = zero
    if opts[O_THDD] == 0 and started:
        thdd_d = div3(sub3(thd_dot, vec3(xc, 3)), T)
    ev = sub3(dth, thd_dot)
    Iv = vec3(xc, 0)
    Sv = add3(ev, mul3(Kv, Iv))
    mu = (-Qv[0] * Sv[0] - Pv[0] * _switch(Sv[0], delta, switch_mode) - Kv[0] * ev[0],
          -Qv[1] * Sv[1] - Pv[1] * _switch(Sv[1], delta, switch_mode) - Kv[1] * ev[1],
          -Qv[2] * Sv[2] - Pv[2] * _switch(Sv[2], delta, switch_mode) - Kv[2] * ev[2])
    tau = add3(add3(matvec3_t(M1, add3(thdd_d, mu)), V1), G1)
    if mode != D_UNKNOWN:
        tau = add3(tau, dist_a)

    # --- DSMC, Eqs. 33-40 and 45 ------------------------------------------
    pP = target_point_local_t(row3(gains, G_THD), L1, L2, L3)
    e = posture_error_t(qC, cC, sC, qE, pP)
    de = posture_error_rate_t(dqC, cC, sC, VE, e, pP)
    S = add3(de, mul3(k, e))
    qdd_ref = zero
    if opts[O_QDD] == 0:
        qdd_ref = AR
    elif opts[O_QDD] == 1 and started:
        qdd_ref = div3(sub3(VE, vec3(xc, 7)), T)
    # Row 3 of G^-1 is [0 0 1] and row 3 of Delta_1 has no domega_c, so eta3 is
    # known first and fixes the platform's commanded angular acceleration.
    eta3 = Q[2] * S[2] + P[2] * _switch(S[2], delta, switch_mode) + k[2] * de[2]
    if opts[O_OMDOT] == 0:
        domega = qdd_ref[2] + eta3
    elif opts[O_OMDOT] == 1 and started:
        domega = (om - xc[6]) / T
    else:
        domega = 0.0
    ax, ay = e[0] + pP[0], e[1] + pP[1]
    d1 = domega * ay + 2.0 * om * de[1] + om * om * ax + k[0] * de[0]
    d2 = -domega * ax - 2.0 * om * de[0] + om * om * ay + k[1] * de[1]
    z0 = Q[0] * S[0] + P[0] * _switch(S[0], delta, switch_mode) + d1
    z1 = Q[1] * S[1] + P[1] * _switch(S[1], delta, switch_mode) + d2
    eta = (cC * z0 - sC * z1, sC * z0 + cC * z1, eta3)
    H = wheel_matrix_inverse_t(Sw, Cw, mp[P_L])
    alpha, beta, Lp = mp[P_ALPHA], mp[P_BETA], mp[P_L]
    acc = add3(qdd_ref, eta)
    gen = (mp[P_M] * acc[0] + 1.5 * beta * dqC[0],
           mp[P_M] * acc[1] + 1.5 * beta * dqC[1],
           mp[P_I] * acc[2] + 3.0 * beta * Lp * Lp * dqC[2])
    if mode != D_UNKNOWN:
        gen = add3(gen, dist_p)
    if opts[O_COUP] == 1:
        # The coupled robot (omms.coupling): the arm rides on the platform's commanded
        # motion, and pushes back as it moves by the accelerations just commanded.
        coef = coupling.moment_coefficients(mp[P_M1], mp[P_M2], mp[P_M3], L1, L2, L3)
        V1m = arm.coriolis_t(trig, (dth[0] + om, dth[1], dth[2]), mp[P_M1], mp[P_M2], mp[P_M3],
                             L1, L2, L3, printed)
        tau = add3(tau, coupling.base_motion_torques(M1, V1m, V1, qC[2], th, acc[2], acc[0],
                                                     acc[1], coef))
        gen = add3(gen, coupling.arm_reaction(qC[2], th, om, dth, acc[2], add3(thdd_d, mu),
                                              acc[0], acc[1], tau[0], coef,
                                              mp[P_M1] + mp[P_M2] + mp[P_M3]))
    u = div3(mattvec3_t(H, gen), alpha)
    vref = zero
    if opts[O_KIND] == K_PID:
        # Baseline: no model, no feed-forward; set-points for the slave loops only.
        fb = add3(mul3(row3(gains, G_PKP), e), mul3(row3(gains, G_PKI), vec3(xc, 23)))
        vref = (VE[0] + cC * fb[0] - sC * fb[1], VE[1] + sC * fb[0] + cC * fb[1],
                VE[2] + fb[2])
        u = zero
        tau = zero

    put3s(cmd, 0, (u, tau))
    put3(xc_new, 0, add3(Iv, scale3(ev, T)))
    if opts[O_AW] == 1 and started:
        for i in range(3):
            # The integral of the last period is what saturation made useless.
            if u_applied[9 + i] > 0.5:
                xc_new[i] = Iv[i]
    put3(xc_new, 3, thd_dot)
    xc_new[6] = om
    put3(xc_new, 7, VE)
    xc_new[10] = 1.0
    put3s(xc_new, 11, (dist_a, dist_p))
    put3s(xc_new, 17, (dth, dqC, add3(vec3(xc, 23), scale3(e, T))))
    # The log, in the order of LOG_NAMES.
    put3s(log, 0, (qE, VE, eo, e, de, ev, Sv, S, mu, eta, thd_dot, thdd_d))
    log[36], log[37] = domega, detJ
    put3s(log, 38, (dist_a, dist_p, vref, qdd_ref))
