"""Baseline laws to compare the paper's with (the computed-torque baseline is the paper's
law with ``switching = "none"``, an option).

The PID baseline (``controller.kind = "pid"``, needs the slaves): no plant model and no
feed-forward. The master runs the kinematic controller (Eq. 21) for the joint-rate
set-points, and a PI law on the posture error for the platform velocity set-point,
``v_C,ref = V_E + G^T (posture_kp e + posture_ki int e)`` in W; the slave loops
(omms.kernels.slaves) do the rest, so the arm runs a joint-space PID against the
integrated reference. Its log carries the paper's sliding variables computed on the
same measurements, for comparison.
"""
from __future__ import annotations

from .. import kernel
from ..linalg3 import add3, mul3
from ..records import Command, Setpoints
from .paper import terms

__all__ = ["pid_law"]


@kernel(inline=True)
def pid_law(y, ref, kin, st, ctl):
    """One sample of the PID baseline: ``(Command, Setpoints, PaperState, PaperLog)``.

    The command is zero (the slaves' feed-forward); arguments as
    omms.kernels.laws.paper.terms.
    """
    _cmd, thd, _ddth, _acc, state, log = terms(y, ref, kin, st, ctl)
    g = ctl.gains
    e, VE, cC, sC = kin.e, kin.V_WE, kin.c_C, kin.s_C
    fb = add3(mul3(g.posture_kp, e), mul3(g.posture_ki, st.Ie))
    vref = (VE[0] + cC * fb[0] - sC * fb[1], VE[1] + sC * fb[0] + cC * fb[1], VE[2] + fb[2])
    zero = (0.0, 0.0, 0.0)
    return Command(zero, zero), Setpoints(thd, zero, vref, zero), state, log
