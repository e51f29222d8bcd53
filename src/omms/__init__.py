"""omms: modelling, simulation and control of a three-wheeled omnidirectional mobile manipulator.

Reference implementation of "Tracking control of a three-wheeled omnidirectional
mobile manipulator system with disturbance and friction" (KC + ISMC for the
arm, DSMC for the platform).  SI units throughout; see docs/paper-notes.md.
"""
from .scenario import Scenario, load
from .sim.simulation import SimulationResult, simulate
from .io.runio import load_run

from ._version import __version__
__all__ = ["Scenario", "load", "simulate", "SimulationResult", "load_run", "__version__"]


def _register_envs() -> None:
    # omms/Paper-v0 and omms/PaperTwin-v0 (omms.envs), when the gym extra is installed.
    import importlib.util
    if importlib.util.find_spec("gymnasium") is not None:
        from . import envs
        envs.register()


_register_envs()
