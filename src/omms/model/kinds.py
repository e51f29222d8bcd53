"""The kinds a scenario names, one declaration each: the plant a run is on.

:class:`Plant` is a ``str`` enum, so that a scenario's ``plant = "mujoco"`` (TOML) and the
code's ``Plant.MUJOCO`` are the same value: ``scenario.plant == Plant.MUJOCO``.
"""
from __future__ import annotations

import enum

__all__ = ["Plant"]


class Plant(str, enum.Enum):
    """The true plant of a run (``plant = ...``, omms.sim.plants)."""
    ANALYTIC = "analytic"     # Eqs. 12 and 18 (or the coupled robot), RK4 in the kernels
    MUJOCO = "mujoco"         # the MuJoCo twin (omms.twin)

    def __str__(self) -> str:
        return self.value
