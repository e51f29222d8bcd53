"""The built-in law a run names: one entry point for the control tick."""
from __future__ import annotations

from .. import kernel
from ..records import Kind
from .baselines import pid_law
from .paper import paper_law

__all__ = ["control"]


@kernel(inline=True)
def control(law, t: float, y, ref, kin, st, ctl):
    """The built-in law of ``ctl.options.kind`` at time ``t`` (s).

    Returns ``(Command, Setpoints, PaperState, PaperLog)``. ``law`` is the place of
    a user's law object (omms.engine runs a Python law through this same slot); a
    built-in ignores it and ``t`` (its laws need no clock).
    """
    if ctl.options.kind == Kind.PID:
        return pid_law(y, ref, kin, st, ctl)
    return paper_law(y, ref, kin, st, ctl)
