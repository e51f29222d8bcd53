"""The sampled-data loop: a control tick every ``T``, the plant held in between.

:func:`run_chunk` advances a run through control steps ``k0 <= k < k1``: at each,
:func:`omms.kernels.tick.tick` (measure, law, slaves, actuators, log), then the
plant over the period with the command held (zero-order hold). It is the one loop
of omms: compiled whole for a built-in law on the analytic plant, and run by
omms.engine as Python around the same compiled tick when the plant (the MuJoCo
twin) or the law (a user's Python class) is an object in the ``plant`` or ``law``
slot: the slot's object then stands for :func:`advance` or for the built-in
``control``.
"""
from __future__ import annotations

import math

from . import kernel
from .linalg3 import row3
from .plant import rk4
from .records import Input, LoopState, Status
from .slaves import mean_applied, substep
from .tick import tick

__all__ = ["finite", "advance", "step", "run_chunk"]


@kernel
def finite(x) -> bool:
    """Whether every entry of the State ``x`` is finite."""
    for v in x:
        if not math.isfinite(v):
            return False
    return True


@kernel(inline=True)
def advance(plant, k: int, x, cmd, st, run):
    """The analytic plant (omms.kernels.plant) over period ``k`` with ``cmd`` held.

    With the slaves on they run ``steps`` times in the period, each sample's command
    held over its own share (omms.kernels.slaves.substep). Returns ``(State,
    LoopState, Status)``: DIVERGED (and the state before the step) if the plant
    state turned non-finite. ``plant`` is the slot of a plant object (unused here).
    """
    t = run.tk[k]
    nM, nA = row3(run.samples, k, 0), row3(run.samples, k, 3)
    sv = run.servo
    if not sv.slaves.on:
        x_new = rk4(t, x, Input(cmd.u, cmd.tau, nM, nA), run.plant, run.T / run.substeps,
                    run.substeps)
        if not finite(x_new):
            return x, st, Status.DIVERGED
        return x_new, st, Status.RUNNING
    nsub = max(1, run.substeps // sv.slaves.steps)
    servo, applied = st.servo, st.applied
    for j in range(sv.slaves.steps):
        cj, servo, applied = substep(j, x, cmd, servo, applied, sv)
        x_new = rk4(t + j * sv.dt, x, Input(cj.u, cj.tau, nM, nA), run.plant, sv.dt / nsub,
                    nsub)
        if not finite(x_new):
            return x, LoopState(st.law, st.sensors, servo, st.held, applied), Status.DIVERGED
        x = x_new
    return x, LoopState(st.law, st.sensors, servo, st.held, mean_applied(applied, sv)), \
        Status.RUNNING


@kernel(inline=True)
def step(k: int, x, st, run, out, plant, law):
    """One control step: the tick at ``t_k``, then the plant to ``t_k + T``.

    Returns ``(State, LoopState, Status)``.
    """
    st, cmd, code = tick(k, x, st, run, out, law)
    if code != Status.RUNNING:
        return x, st, code
    return advance(plant, k, x, cmd, st, run)


@kernel
def run_chunk(k0: int, k1: int, x, st, run, out, plant, law):
    """Control steps ``k0 <= k < k1`` of a run: samples ``out[:, k0:k1]`` written.

    Parameters
    ----------
    k0, k1 : int
        First and one-past-last step (of ``0 .. run.n``).
    x : State
        The plant state at ``t_k0``.
    st : LoopState
    run : Run
    out : (len(COLUMNS), run.n + 1) array
        The time series, one row per column (omms.kernels.records.COLUMNS).
    plant, law
        Slots for a plant object and a user's law (omms.engine); 0 for the analytic
        plant and a built-in law.

    Returns
    -------
    (State, LoopState, Status, int)
        The state after the last step, the loop's state, the run's status and the
        last sample written.
    """
    for k in range(k0, k1):
        x, st, code = step(k, x, st, run, out, plant, law)
        if code != Status.RUNNING:
            return x, st, code, k
    return x, st, Status.RUNNING, k1 - 1
