"""Switching functions of the sliding-mode laws: sign (Eqs. 26, 40) and sat (Eq. 46)."""
from __future__ import annotations

from .. import kernel
from ..records import Switching

__all__ = ["sat", "switch"]


@kernel
def sat(s: float, delta: float) -> float:
    """Saturation function of Eq. 46: ``s/delta`` clipped to [-1, 1] (``delta`` the boundary layer)."""
    v = s / delta
    if v > 1.0:
        return 1.0
    if v < -1.0:
        return -1.0
    return v


@kernel
def switch(s: float, delta: float, mode: int) -> float:
    """The switching term of a sliding surface value ``s`` for the Switching ``mode``.

    ``SIGN``: ``sign(s)`` (Eqs. 26, 40); ``NONE``: 0 (computed torque); ``SAT``:
    :func:`sat` (Eqs. 44-46).
    """
    if mode == Switching.SIGN:
        return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    if mode == Switching.NONE:
        return 0.0
    return sat(s, delta)
