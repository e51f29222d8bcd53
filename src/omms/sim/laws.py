"""Control laws in plain Python: the contract, the built-in laws through it, and loading one.

A law is a class with two methods (docs/controllers.md has a worked example):

``reset(self, model, dt)``
    Called once before the run. ``model`` is a :class:`Model`: the controller's own
    model of the robot and the scenario's ``[controller]`` settings; ``dt`` the
    control period (s).
``step(self, t, measurement, reference) -> command``
    Called at every control tick, ``t`` in s. ``measurement`` is what the sensor
    model gives the controller (a :class:`Measurement`), ``reference`` what the path
    gives (a :class:`Reference`). The command is the six actuator inputs
    ``(tau1, tau2, tau3, u1, u2, u3)``, joint torques in N m then wheel voltages in V:
    any sequence of six finite numbers in that order, or a :class:`Command` (named
    fields ``u``, ``tau``); with the slaves of Section 4.4 on
    (``hierarchy.enabled``) a :class:`SlaveCommand`, the feed-forward and the
    set-points the slaves track between the ticks.

A law may also set ``self.log`` to a :class:`PaperLog` at each step: its values
then fill those columns of the time series (NaN otherwise).

The scenario names a law as ``[controller] law = "FILE.py:CLASS"`` (a path from
the current folder) or ``"package.module:CLASS"``; :func:`load` builds it. The
loop is the same as for the built-in laws (omms.kernels.loop): the law runs in
Python, the sensors, actuators, slaves and plant as the engine has them.
"""
from __future__ import annotations

import importlib
import importlib.util
import math
import os
import sys
from typing import NamedTuple, Protocol

from .. import engine
from ..config import ConfigError
from ..model.controllers import ControllerSpec
from ..kernels.records import Command, Controller, Measurement, PaperLog, Reference, Robot, Setpoints
from .pack import gains_record, initial_law_state, options_record

__all__ = ["Law", "Model", "Command", "SlaveCommand", "Setpoints", "Measurement", "Reference",
           "PaperLog", "LawError", "PaperLaw", "PIDLaw", "load", "LawSlot"]

_NAN3 = (math.nan, math.nan, math.nan)
#: The PaperLog of a tick whose law logs nothing.
NAN_LOG = PaperLog(*([math.nan] * len(PaperLog._fields)))


class SlaveCommand(NamedTuple):
    """A command for the master/slave hierarchy (Section 4.4, ``hierarchy.enabled``)."""
    feedforward: Command  # V and N m, the slaves add their PI feedback to it
    setpoints: Setpoints  # the rates (and their slopes) the slaves track until the next tick


class Model(NamedTuple):
    """What a law is told at ``reset``: the controller's view of the robot and its settings."""
    robot: Robot                # the controller's own model of the robot (SI, Table 1)
    theta_d: tuple              # rad, the desired posture (Section 3.2)
    p_P: tuple                  # m, m, rad: the target point P in the platform frame (Eq. 33)
    controller: ControllerSpec  # the scenario's [controller] table (gains, options)
    slaves: bool                # hierarchy.enabled: step must return a SlaveCommand
    engine: str                 # the scenario's engine (omms.engine): "compiled" or "reference"


class Law(Protocol):
    """The contract of a control law (module docstring)."""

    def reset(self, model: Model, dt: float) -> None: ...

    def step(self, t: float, measurement: Measurement, reference: Reference): ...


class LawError(ConfigError):
    """A law that cannot be loaded, or whose command is not six finite numbers."""

    def __init__(self, reason: str):
        super().__init__("controller.law", reason)


def load(ref: str):
    """An instance of the law class named by ``ref`` (``FILE.py:CLASS`` or ``module:CLASS``).

    Raises LawError (one line) when the file, module or class is missing, or the class
    has no ``reset`` or ``step``.
    """
    src, _, name = ref.rpartition(":")
    if src.endswith(".py") or os.sep in src or "/" in src:
        path = os.path.abspath(src)
        if not os.path.isfile(path):
            raise LawError(f"no file {path}")
        mod_name = f"omms_user_law_{abs(hash(path))}"
        spec = importlib.util.spec_from_file_location(mod_name, path)
        module = importlib.util.module_from_spec(spec)
        try:
            sys.modules[mod_name] = module
            spec.loader.exec_module(module)
        except Exception as exc:  # the user's file failed to import: say where and why
            sys.modules.pop(mod_name, None)
            raise LawError(f"{src} failed to import: {type(exc).__name__}: {exc}") from None
    else:
        try:
            module = importlib.import_module(src)
        except ImportError as exc:
            raise LawError(f"cannot import module {src!r} ({exc})") from None
    cls = getattr(module, name, None)
    if cls is None or not isinstance(cls, type):
        raise LawError(f"{src} has no class {name!r}")
    for method in ("reset", "step"):
        if not callable(getattr(cls, method, None)):
            raise LawError(f"{name} has no method {method}(...)")
    try:
        return cls()
    except Exception as exc:
        raise LawError(f"{name}() failed: {type(exc).__name__}: {exc}") from None


def _six(value, who: str, t: float) -> Command:
    """A law's returned value as a Command, or LawError.

    A sequence is ``(tau1, tau2, tau3, u1, u2, u3)``: N m, then V.
    """
    if isinstance(value, Command):
        flat = (*value.tau, *value.u)
    else:
        try:
            flat = tuple(value)
        except TypeError:
            raise LawError(f"{who}.step returned {type(value).__name__} at t = {t:.3f} s; "
                           f"expected six numbers ({ORDER})") from None
    if len(flat) != 6:
        raise LawError(f"{who}.step returned {len(flat)} values at t = {t:.3f} s; expected six "
                       f"({ORDER})")
    try:
        flat = tuple(float(v) for v in flat)
    except (TypeError, ValueError):
        raise LawError(f"{who}.step returned a value that is not a number at t = {t:.3f} s") \
            from None
    if not all(math.isfinite(v) for v in flat):
        raise LawError(f"{who}.step returned a non-finite command at t = {t:.3f} s: "
                       f"{', '.join(f'{v:.4g}' for v in flat)}")
    return Command(flat[3:6], flat[0:3])


#: The order of a command given as six numbers.
ORDER = "tau1..tau3 N m, then u1..u3 V"


def _three(v, who: str, what: str, t: float) -> tuple:
    try:
        out = (float(v[0]), float(v[1]), float(v[2]))
    except (TypeError, ValueError, IndexError):
        raise LawError(f"{who}.step returned set-points whose {what} is not three numbers at "
                       f"t = {t:.3f} s") from None
    if not all(math.isfinite(x) for x in out):
        raise LawError(f"{who}.step returned non-finite set-points ({what}) at t = {t:.3f} s")
    return out


class LawSlot:
    """A law object in the loop's ``law`` slot (omms.engine): it stands for the built-in law.

    Calls ``law.reset`` on construction and ``law.step`` at every tick; checks and converts
    what it returns. An exception the law raises ends the run in one line (LawError) that
    names the law, the method and the time.
    """

    def __init__(self, law, scenario, run):
        self.law = law
        self.who = type(law).__name__
        ctl = run.controller
        self.slaves = bool(scenario.hierarchy.enabled)
        model = Model(ctl.model, ctl.gains.theta_d, ctl.p_P, scenario.controller, self.slaves,
                      scenario.engine)
        try:
            law.reset(model, float(run.T))
        except LawError:
            raise
        except Exception as exc:
            raise LawError(f"{self.who}.reset raised {type(exc).__name__}: {exc}") from None

    def control(self, t, y, ref, kin, st, ctl):
        """``(Command, Setpoints, PaperState, PaperLog)`` as the built-in ``control`` kernel."""
        who, t = self.who, float(t)
        try:
            out = self.law.step(t, y, ref)
        except LawError:
            raise
        except Exception as exc:
            raise LawError(f"{who}.step raised {type(exc).__name__} at t = {t:.3f} s: {exc}") \
                from None
        if isinstance(out, SlaveCommand):
            cmd = _six(out.feedforward, who, t)
            sp = out.setpoints
            setpoints = Setpoints(_three(sp.dtheta, who, "dtheta", t),
                                  _three(sp.ddtheta, who, "ddtheta", t),
                                  _three(sp.dq_WC, who, "dq_WC", t),
                                  _three(sp.ddq_WC, who, "ddq_WC", t))
        elif self.slaves:
            raise LawError(f"with hierarchy.enabled {who}.step must return an "
                           "omms.sim.laws.SlaveCommand (feed-forward and set-points)")
        else:
            cmd = _six(out, who, t)
            setpoints = Setpoints(_NAN3, _NAN3, _NAN3, _NAN3)
        log = getattr(self.law, "log", None)
        return cmd, setpoints, st, log if isinstance(log, PaperLog) else NAN_LOG


class _BuiltinLaw:
    """A built-in law kernel behind the contract; subclass it to wrap or change it.

    ``engine_name`` chooses the kernels' engine (omms.engine); by default the scenario's.
    """

    @staticmethod
    def kernel(K):
        """The law kernel of the engine's kernels ``K``."""
        return K.laws.paper.paper_law

    def __init__(self, engine_name: str | None = None):
        self.engine_name = engine_name

    def reset(self, model: Model, dt: float) -> None:
        K = engine.get(self.engine_name or model.engine)
        self._kinematics = K.endeffector.kinematics
        self._law = self.kernel(K)
        self._ctl = Controller(model.robot, gains_record(model.controller),
                               options_record(model.controller), float(dt), model.p_P)
        self.state = initial_law_state()
        self.slaves = model.slaves
        self.log = NAN_LOG

    def step(self, t: float, measurement: Measurement, reference: Reference):
        ctl, y, ref = self._ctl, measurement, reference
        m = ctl.model
        kin = self._kinematics(y.q_WC, y.dq_WC, y.theta, y.dtheta, ref.q_R, m.L1, m.L2, m.L3,
                               ctl.p_P)
        cmd, sp, self.state, self.log = self._law(y, ref, kin, self.state, ctl)
        return SlaveCommand(cmd, sp) if self.slaves else cmd


class PaperLaw(_BuiltinLaw):
    """The paper's law (KC + ISMC + DSMC, omms.kernels.laws.paper) through the contract.

    Its gains and options are the scenario's ``[controller]`` table; in the
    "disturbance known" mode it reads the true disturbance from the measurement, as the
    built-in does. It logs its sliding variables (``self.log``).
    """


class PIDLaw(_BuiltinLaw):
    """The PID baseline (omms.kernels.laws.baselines) through the contract (needs the slaves)."""

    @staticmethod
    def kernel(K):
        return K.laws.baselines.pid_law

