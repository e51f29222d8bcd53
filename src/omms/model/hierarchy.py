"""The control hierarchy of Section 4.4: a master at the control period, slaves on each motor.

The slaves are kernels (omms.kernels.slaves); this is their spec.

The PIC18F452 master runs the kinematic controller and the platform controller
every ``dt_control``. Each slave closes a local loop on its own motor, at
``slave_steps`` times that rate, reading its own encoder: the paper says a
velocity loop for each wheel, a position loop for each joint. omms models both
as rate servos around the master's command:

* The master's command is the slave's feed-forward: wheel voltage (Eq. 38) or
  joint torque (Eq. 22).
* The set-point is the rate the master's law asks for. For a joint, that is
  ``dtheta(t_k) + (ddtheta_d + mu) (t - t_k)`` (Eq. 23). For a wheel, it is Eq. 6
  applied to ``dq_C(t_k) + (ddq_ref + eta) (t - t_k)`` (Eq. 39). With
  ``setpoint = "hold"`` the ramp is left out.
* The slave adds PI feedback on its own rate error:
  ``tau_i += J_i (joint_kp e + joint_ki int e)``, where ``J_i`` is the joint's
  nominal inertia (``M1_ii`` of the controller's model at the desired posture),
  and ``u_i += wheel_kp e_z + wheel_ki int e_z``.

The slaves' rates come from their encoders, differenced over the slave period
(``sensors.mode = "hardware"``), or are exact (``"ideal"``).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..config import count, nonnegative, one_of, param, positive

__all__ = ["HierarchySpec"]


@dataclass(frozen=True)
class HierarchySpec:
    """Master/slave control (Section 4.4); off in the paper scenario."""

    enabled: bool = param(False, "", "Section 4.4")
    slave_steps: int = param(10, "", "slave period = dt_control / slave_steps",
                             count(1, 1000))
    setpoint: str = param("ramp", "", "between master ticks", one_of("ramp", "hold"))
    joint_kp: tuple[float, float, float] = param((100.0, 100.0, 100.0), "1/s", "", nonnegative)
    joint_ki: tuple[float, float, float] = param((2000.0, 2000.0, 2000.0), "1/s^2", "",
                                                 nonnegative)
    wheel_kp: tuple[float, float, float] = param((1.0, 1.0, 1.0), "V s/rad", "", nonnegative)
    wheel_ki: tuple[float, float, float] = param((20.0, 20.0, 20.0), "V/rad", "", nonnegative)
