"""The kinds omms names, one declaration each: the plant a run is on, how a run ended.

Both are ``str`` enums, so that a scenario's ``plant = "mujoco"`` (TOML) and the code's
``Plant.MUJOCO`` are the same value (``scenario.plant == Plant.MUJOCO``), and a run's status
sentence begins with its :class:`RunStatus` (``RunStatus.of(result.status)``).
"""
from __future__ import annotations

import enum

__all__ = ["Plant", "RunStatus"]


class Plant(str, enum.Enum):
    """The true plant of a run (``plant = ...``, omms.sim.plants)."""
    ANALYTIC = "analytic"     # Eqs. 12 and 18 (or the coupled robot), RK4 in the kernels
    MUJOCO = "mujoco"         # the MuJoCo twin (omms.twin)

    def __str__(self) -> str:
        return self.value


class RunStatus(str, enum.Enum):
    """How a run ended: the head of its status sentence (``"completed"``, ``"stopped at t =
    1.250 s: lost tracking ..."``, ``"interrupted at t = ..."``), and of a batch row's."""
    COMPLETED = "completed"
    STOPPED = "stopped"           # a stated reason: lost tracking, diverged, singular ...
    LOST_TRACKING = "lost tracking"
    LOST_REAL_TIME = "lost real time"
    INTERRUPTED = "interrupted"   # Ctrl-C, SIGTERM, SIGHUP
    FAILED = "failed"             # a batch or tuning run that raised (its row says why)

    def __str__(self) -> str:
        return self.value

    @classmethod
    def of(cls, status: str) -> "RunStatus":
        """The kind of a status sentence (STOPPED for any other stated reason)."""
        for kind in (cls.COMPLETED, cls.INTERRUPTED, cls.LOST_TRACKING, cls.LOST_REAL_TIME,
                     cls.FAILED):
            if status == kind.value or status.startswith(kind.value + " ") \
                    or status.startswith(kind.value + ":"):
                return kind
        return cls.STOPPED
