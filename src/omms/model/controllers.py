"""The controller's settings: which law, its gains and options (the specs of Section 3).

The laws themselves are kernels (omms.kernels.laws); a user's own law is a Python
class (omms.sim.laws, docs/controllers.md) named by ``law``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..config import ConfigError, nonnegative, one_of, param, positive
from ..kernels.records import DisturbanceMode, Kind, OmegaDot, PhiDotE, QddRef, Switching, ThetaDDd, enum_names

__all__ = ["Gains", "PIDGains", "ControllerSpec", "KINDS", "THETA_DD_D", "QDD_REF",
           "OMEGA_DOT", "PHI_DOT_E", "SWITCHING", "DISTURBANCE", "COUPLING", "law_reference"]


def law_reference(v: str) -> str | None:
    """Check of ``controller.law``: empty, or ``SOURCE:CLASS`` (the class is loaded at run time)."""
    if v == "":
        return None
    src, sep, cls = v.rpartition(":")
    if not sep or not src or not cls.isidentifier():
        return f"expected 'FILE.py:CLASS' or 'package.module:CLASS', got {v!r}"
    return None


law_reference.allowed = (  # type: ignore[attr-defined]
    "`\"\"`, `FILE.py:CLASS` or `package.module:CLASS`")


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
    loops of omms.model.hierarchy (PI on each motor's rate) do the rest, so the arm
    runs a joint-space PID against the integrated reference.
    """

    posture_kp: tuple[float, float, float] = param((1.0, 1.0, 1.0), "1/s", "", nonnegative)
    posture_ki: tuple[float, float, float] = param((0.1, 0.1, 0.1), "1/s^2", "", nonnegative)


KINDS = enum_names(Kind)

#: Options of the paper controller and what each means (docs/paper-notes.md); the
#: spellings are the kernels' option enums (omms.kernels.records).
THETA_DD_D = enum_names(ThetaDDd)       # Eq. 22's ddtheta_d
QDD_REF = enum_names(QddRef)            # Eq. 38's reference acceleration
OMEGA_DOT = enum_names(OmegaDot)        # Eq. 40's d(omega_c)/dt
PHI_DOT_E = enum_names(PhiDotE)         # Phi_E rate inside dA/dt of Eq. 21
SWITCHING = enum_names(Switching)       # Eqs. 44-46, Eqs. 26/40, or computed torque
DISTURBANCE = enum_names(DisturbanceMode)  # tau_1d, u_d in Eqs. 22/38
COUPLING = ("none", "model")            # Eqs. 12/18 alone, or with omms.kernels.coupling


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
    leave out (omms.kernels.coupling): the ISMC supplies the torques that the platform's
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
    coupling: str = param("none", "", "arm-platform coupling in the model "
                          "(omms.kernels.coupling)", one_of(*COUPLING))
    law: str = param("", "", "a Python law instead of the built-in 'kind': 'FILE.py:CLASS' or "
                     "'package.module:CLASS' (docs/controllers.md)", law_reference)
