"""The plants a scenario can run on (``plant = ...``), behind one interface.

============  ==============================================================
name          plant
============  ==============================================================
analytic      Eqs. 12 and 18 (or the coupled robot, ``robot.coupled``),
              integrated by RK4 inside the compiled loop (omms.kernels.plant)
mujoco        the MuJoCo twin (omms.twin.plant.TwinPlant): the loop's
              ``plant`` slot steps it between the ticks
============  ==============================================================

A backend says whether the plant's wheel friction is the formula of Eq. 14
(``friction_formula``) and opens the plant object that stands in the loop's
``plant`` slot (``None``: the analytic plant, which lives in the kernels).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..model.kinds import Plant

__all__ = ["Backend", "PLANTS", "backend"]


@dataclass(frozen=True)
class Backend:
    """One plant: its name, whether its friction is Eq. 14's formula, and how to open it."""

    name: str
    friction_formula: bool
    open: Callable      # (scenario, x0: State) -> plant object or None


def _open_analytic(scenario, x0):
    return None


def _open_twin(scenario, x0):
    from ..twin.plant import TwinPlant
    return TwinPlant(scenario, x0)


PLANTS = {Plant.ANALYTIC: Backend("analytic", True, _open_analytic),
          Plant.MUJOCO: Backend("mujoco", False, _open_twin)}


def backend(name: str) -> Backend:
    """The Backend of the plant ``name`` (a :class:`omms.model.kinds.Plant` or its value)."""
    return PLANTS[Plant(name)]
