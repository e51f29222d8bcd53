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
