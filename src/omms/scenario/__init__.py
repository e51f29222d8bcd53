"""Scenarios: a typed, validated description of one run, read from TOML.

The schema, every table and key with its type, default, unit, check and source, is
docs/scenario.md, written from the fields themselves by omms.scenario.schema (``python -m
omms.scenario.schema --write docs/scenario.md``; tests/test_scenario_schema.py holds the two
together). Every table and key is optional; missing values take the defaults, the paper's
Section 5.1 values where it gives them.

Built-in scenarios live in ``omms/scenario/builtins/*.toml``; :func:`load` takes a
built-in name or a file path, then ``--set``-style overrides.
"""
from __future__ import annotations

import hashlib

import dataclasses
import functools
import importlib.resources
import os
import tomllib
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np
import tomli_w

from ..config import ConfigError, count, from_dict, nonnegative, one_of, param, positive, to_dict
from ..model.actuators import ActuatorSpec
from ..model.hierarchy import HierarchySpec
from ..sensors import SensorSpec
from ..model.controllers import ControllerSpec
from ..model.disturbance import DisturbanceSpec
from ..model.params import ArmParams, PlatformParams, RobotParams
from ..model.path import Path, PathSpec
from ..model.kinds import Plant
from ..twin.model import TwinSpec, mass_budget

__all__ = ["InitialState", "NominalRobot", "ModelSpec", "SimSpec", "Scenario", "builtin_names",
           "load", "loads", "dumps", "parse_override", "apply_overrides"]


@dataclass(frozen=True)
class InitialState:
    """Initial posture (Table 2): the end-effector pose and the joint angles; all at rest."""

    X_E: float = param(0.395, "m", "Table 2")
    Y_E: float = param(0.395, "m", "Table 2")
    Phi_E_deg: float = param(5.0, "deg", "Table 2")
    theta_deg: tuple[float, float, float] = param((45.0, 90.0, -45.0), "deg",
                                                  "Section 3.2: the desired posture")


@dataclass(frozen=True)
class NominalRobot:
    """What the controller believes the robot is, before the factors of :class:`ModelSpec`.

    The keys and the defaults (Table 1) of the true plant's ``robot.platform`` and
    ``robot.arm``; no ``coupled``: what the controller knows of the coupling is
    ``controller.coupling``.
    """

    platform: PlatformParams = PlatformParams()
    arm: ArmParams = ArmParams()


@dataclass(frozen=True)
class ModelSpec:
    """The controller's model of the robot: its own nominal robot and factors on it.

    Nothing here is taken from the true plant (``Scenario.robot``): a change of the
    truth leaves the model where the scenario put it (docs/model.md). The factors scale
    ``robot`` (the nominal robot), so that a mismatch can be stated relative to it.
    """

    mass_factor: float = param(1.0, "", "the model's m / model.robot.platform.m", positive)
    inertia_factor: float = param(1.0, "", "the model's I / model.robot.platform.I", positive)
    alpha_factor: float = param(1.0, "", "the model's alpha / the nominal effective alpha",
                                positive)
    beta_factor: float = param(1.0, "", "the model's beta / the nominal effective beta",
                               nonnegative)
    link_mass_factor: float = param(1.0, "", "the model's m1, m2, m3 / the nominal ones",
                                    positive)
    robot: NominalRobot = NominalRobot()

    def resolved(self) -> RobotParams:
        """The :class:`RobotParams` the controller uses: ``robot`` with the factors applied.

        The motors as Table 1's coefficients (``motor_constants = "table"``): the nominal
        robot's effective alpha and beta (Eq. 11) times their factors. Never coupled (the
        controller's coupling is ``controller.coupling``).
        """
        tp = self.robot.platform
        pl = dataclasses.replace(tp, m=tp.m * self.mass_factor, I=tp.I * self.inertia_factor,
                                 alpha=tp.alpha_eff * self.alpha_factor,
                                 beta=tp.beta_eff * self.beta_factor, motor_constants="table")
        a = self.robot.arm
        arm = dataclasses.replace(a, m1=a.m1 * self.link_mass_factor,
                                  m2=a.m2 * self.link_mass_factor,
                                  m3=a.m3 * self.link_mass_factor)
        return RobotParams(pl, arm)


#: The largest seed a scenario file can hold (TOML integers are 64-bit signed).
SEED_MAX = 2 ** 63 - 1


def _seed(v) -> str | None:
    if v < 0:
        return "must be >= 0"
    return None if v <= SEED_MAX else f"must be at most 2^63 - 1 = {SEED_MAX} (TOML's integers)"


_seed.allowed = "0 to 2^63 - 1"  # type: ignore[attr-defined]


def _name(v) -> str | None:
    # The name is the default output folder runs/NAME: it must stay one folder inside runs/.
    if not v.strip():
        return "must not be empty"
    if v.strip() in (".", "..") or any(c in v for c in "/\\") or any(ord(c) < 32 for c in v):
        return f"must be a plain name (no '/', '\\', control characters, '.' or '..'), got {v!r}"
    if len(v) > 100:
        return "must be at most 100 characters"
    return None


_name.allowed = ("a plain folder name of 1-100 characters: "  # type: ignore[attr-defined]
                 "no `/`, `\\`, control characters, `.` or `..`")


def divides(step: float, period: float) -> bool:
    """Whether ``period`` is a whole number (>= 1) of ``step`` s, to 1e-9 relative."""
    n = round(period / step)
    return n >= 1 and abs(n * step - period) <= 1e-9 * period


@dataclass(frozen=True)
class SimSpec:
    """Sampled-data loop settings (Section 4.4: about 10 ms)."""

    dt_control: float = param(0.01, "s", "Section 4.4", positive)
    substeps: int = param(4, "", "RK4 steps per control period (2.5 ms)", count(1, 1000))
    duration: float = param(0.0, "s", "0 = the path's duration", nonnegative)
    # Loss of control (docs/reliability.md): the bound is far beyond any tracking the
    # paper's loops give (mm), about the arm's reach; the built-ins that degrade
    # (paper_unknown, realistic_unknown: up to 0.2 m) stay below it.
    lost_error: float = param(0.5, "m", "lost tracking: error bound (0 = never)", nonnegative)
    lost_time: float = param(2.0, "s", "lost tracking: how long beyond lost_error",
                             nonnegative)
    stop_on_lost: bool = param(True, "", "stop a run that lost tracking (false: no check, "
                               "the run goes on to its end)")


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one run; the same scenario and seed give the same numbers."""

    name: str = param("custom", "", "names the run's default folder runs/NAME", _name)
    description: str = param("", "", "")
    seed: int = param(0, "", "TOML's integers are 64-bit signed", _seed)
    engine: str = param("compiled", "", "omms.engine", one_of("reference", "compiled"))
    plant: str = param("analytic", "", "the true plant: Eqs. 12 and 18, or the MuJoCo twin",
                       one_of(*(p.value for p in Plant)))
    robot: RobotParams = RobotParams()
    model: ModelSpec = ModelSpec()
    disturbance: DisturbanceSpec = DisturbanceSpec()
    controller: ControllerSpec = ControllerSpec()
    actuators: ActuatorSpec = ActuatorSpec()
    sensors: SensorSpec = SensorSpec()
    hierarchy: HierarchySpec = HierarchySpec()
    twin: TwinSpec = TwinSpec()
    path: PathSpec = PathSpec()
    initial: InitialState = InitialState()
    sim: SimSpec = SimSpec()

    def __post_init__(self):
        # Whatever the plant: the twin's model may also be the robot of ``omms realtime
        # --robot twin`` (its build refuses it too, but only after a run folder was made).
        rr, r = self.twin.roller_radius, self.robot.platform.r
        if self.twin.wheel_model == "rollers" and not rr < r:
            raise ConfigError("twin.roller_radius", f"{rr:g} m must be less than the wheel "
                              f"radius robot.platform.r = {r:g} m (the rollers' axes sit at "
                              "r - roller_radius from the hub)")
        if self.plant == Plant.MUJOCO:
            # The twin's parts must leave the platform body a mass and a yaw inertia of
            # its own (omms.twin.model.build_mjcf): refused here, in one line, not when
            # the model is built.
            b = mass_budget(self.robot, self.twin, np.radians(self.controller.gains.theta_d_deg))
            if not b["body"] > 0.1 * self.robot.platform.m:
                raise ConfigError("twin.wheel_mass", f"the wheels and rollers ({b['wheels']:.3g} "
                                  f"kg) leave {b['body']:.3g} kg of robot.platform.m = "
                                  f"{self.robot.platform.m:g} kg for the platform body (at "
                                  "least 10 % needed)")
            if not b["body_yaw_inertia"] > 0.0:
                raise ConfigError("twin.wheel_mass", f"the wheels' yaw inertia "
                                  f"({b['wheel_yaw_inertia']:.3g} kg m^2) exceeds "
                                  f"robot.platform.I = {self.robot.platform.I:g} kg m^2")
        if self.plant == Plant.MUJOCO and self.robot.wheels.on:
            raise ConfigError("robot.wheels", "the slip model is the analytic plant's: the "
                              "twin's wheels roll and slip through their contacts (set its "
                              "magnitudes to 0 with plant = \"mujoco\")")
        if self.plant == Plant.MUJOCO and self.sim.dt_control / self.twin.timestep > 10_000:
            raise ConfigError("twin.timestep", f"{self.twin.timestep:g} s is more than 10,000 "
                              f"MuJoCo steps a control period ({self.sim.dt_control:g} s)")
        if self.plant == Plant.MUJOCO and not divides(self.twin.timestep, self.sim.dt_control):
            raise ConfigError("twin.timestep", f"{self.twin.timestep:g} s does not divide the "
                              f"control period sim.dt_control = {self.sim.dt_control:g} s "
                              "(the twin steps a whole number of times a period)")
        if self.plant == Plant.MUJOCO and self.hierarchy.enabled and divides(
                self.twin.timestep, self.sim.dt_control):
            steps = int(round(self.sim.dt_control / self.twin.timestep))
            if steps % self.hierarchy.slave_steps:
                # the slaves sample between MuJoCo steps (omms.twin.plant.TwinPlant)
                raise ConfigError("hierarchy.slave_steps", f"must divide the {steps} MuJoCo "
                                  f"steps of a control period (sim.dt_control / "
                                  f"twin.timestep) on the twin")
        if self.hierarchy.enabled and self.actuators.delay_steps:
            raise ConfigError("actuators.delay_steps", "a delay with hierarchy.enabled is not "
                              "modelled (the slaves would need the master's delayed set-points)")
        if self.controller.kind == "pid" and not self.hierarchy.enabled:
            raise ConfigError("controller.kind", "the PID baseline needs hierarchy.enabled = true "
                              "(its loops are the slaves)")

    @functools.cached_property
    def path_model(self) -> Path:
        """The path of ``path``, evaluated (built once per scenario)."""
        return Path(self.path)

    @property
    def model_robot(self) -> RobotParams:
        """The controller's model of the robot: ``model.robot`` with ``model``'s factors,
        whatever ``robot`` (the true plant) is."""
        return self.model.resolved()

    @property
    def controller_theta_d(self) -> np.ndarray:
        """The controller's desired posture, rad."""
        return np.radians(self.controller.gains.theta_d_deg)

    @property
    def theta0(self) -> np.ndarray:
        """Initial joint angles, rad."""
        return np.radians(self.initial.theta_deg)


def _builtin_dir():
    return importlib.resources.files("omms.scenario") / "builtins"


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(p.name[:-5] for p in _builtin_dir().iterdir() if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """TOML text of built-in scenario ``name``."""
    f = _builtin_dir() / f"{name}.toml"
    if not f.is_file():
        raise ConfigError("scenario", f"no built-in scenario {name!r} "
                          f"(built-ins: {', '.join(builtin_names())})")
    return f.read_text()


def _build(data: dict) -> Scenario:
    """The Scenario of ``data``, validated, with a law file's path made absolute.

    ``controller.law = "FILE.py:CLASS"`` is a path from the current folder; the resolved
    scenario (``omms show``, a run's ``scenario.toml``) holds it absolute, so that a rerun
    from another folder finds the same file.
    """
    model = data.get("model")
    if isinstance(model, dict) and "arm_dynamics" in model:
        # Its "same" followed the true plant; a file that has it (every scenario.toml
        # written before) must now say what the controller believes: refused, not guessed.
        raise ConfigError("model.arm_dynamics", "no longer a key: the controller's model is "
                          "[model.robot] (its arm dynamics model.robot.arm.dynamics), never "
                          "derived from [robot] (docs/model.md)")
    s = from_dict(Scenario, data)
    src, sep, cls = s.controller.law.rpartition(":")
    if sep and (src.endswith(".py") or "/" in src) and not os.path.isabs(src):
        law = f"{os.path.abspath(src)}:{cls}"
        s = dataclasses.replace(s, controller=dataclasses.replace(s.controller, law=law))
    return s


def loads(text: str, source: str = "<string>") -> Scenario:
    """Scenario from TOML text; raises :class:`ConfigError` on any bad value."""
    return _build(_read_with_base(text, source, ()))


def load(name_or_path: str, overrides: Iterable[str] | Mapping[str, Any] | str = ()
         ) -> Scenario:
    """Scenario from a built-in name or a TOML file, with overrides applied.

    Parameters
    ----------
    name_or_path : str
        A built-in's name (``omms scenarios``) or a TOML file: a regular file that exists, or
        a name ending in ``.toml``. A folder named like a built-in does not hide it.
    overrides : str, iterable of str, or mapping
        ``"seed=2"``, ``["seed=2", "sim.duration=10"]`` (the CLI's ``--set``: values in TOML
        syntax), or ``{"seed": 2, "controller.gains.K": [2.0, 2.0, 2.0]}`` (Python values).

    Raises
    ------
    ConfigError
        One line naming the field and the reason, for any bad name, key or value.
    """
    if not isinstance(name_or_path, str):
        raise ConfigError("scenario", f"expected a built-in name or a TOML file's path, got "
                          f"{type(name_or_path).__name__} {name_or_path!r}")
    if os.path.isfile(name_or_path) or name_or_path.endswith(".toml") or (
            os.path.exists(name_or_path) and name_or_path not in builtin_names()):
        text = _read_text(name_or_path, "scenario")
    else:
        text = builtin_text(name_or_path)
    data = _read_with_base(text, name_or_path, ())
    if isinstance(overrides, str):
        overrides = (overrides,)
    if isinstance(overrides, Mapping):
        for key, value in overrides.items():
            if not isinstance(key, str) or not key:
                raise ConfigError("overrides", f"a key is a dotted name, got {key!r}")
            _set_nested(data, key, list(value) if isinstance(value, tuple) else value)
    else:
        for item in overrides:
            if not isinstance(item, str):
                raise ConfigError("overrides", f"expected 'KEY=VALUE' strings or a mapping, "
                                  f"got {type(item).__name__} {item!r}")
            key, value = parse_override(item)
            _set_nested(data, key, value)
    return _build(data)


def _read_text(path: str, field: str) -> str:
    """A scenario file's text; unreadable or non-UTF-8 files are a ConfigError."""
    try:
        with open(path, "rb") as fh:
            return fh.read().decode("utf-8")
    except OSError as exc:
        raise ConfigError(field, f"cannot read {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(field, f"{path} is not UTF-8 text") from None


def _read_with_base(text: str, source: str, seen: tuple) -> dict:
    """TOML data of a scenario, merged over its ``base`` (a built-in name or a file)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, f"not valid TOML ({exc})") from None
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ConfigError("base", f"expected a scenario name or file, got {base!r}")
    if not base.endswith(".toml") and (os.sep in base or base.startswith(".")):
        raise ConfigError("base", f"{base!r} is neither a built-in scenario name nor a "
                          ".toml file")
    if base.endswith(".toml"):
        key = base if os.path.isabs(base) else os.path.join(os.path.dirname(source), base)
        key = os.path.abspath(key)
    else:
        key = base
    here = os.path.abspath(source) if source.endswith(".toml") else source
    if key in seen or key == here:
        raise ConfigError("base", f"scenario {base!r} is its own base")
    if base.endswith(".toml"):
        btext = _read_text(key, "base")
    else:
        btext = builtin_text(base)
    merged = _read_with_base(btext, key, seen + (here,))
    merged.pop("name", None)
    merged.pop("description", None)
    _merge(merged, data)
    return merged


def _merge(into: dict, over: dict) -> None:
    for key, val in over.items():
        if isinstance(val, dict) and isinstance(into.get(key), dict):
            _merge(into[key], val)
        else:
            into[key] = val


def parse_override(item: str) -> tuple[str, Any]:
    """Split ``"a.b=value"``; the value is read as TOML (so ``[1, 2, 3]``, ``true``,
    ``"text"``), and a bare word that is not TOML is taken as a string."""
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError("--set", f"expected KEY=VALUE, got {item!r}")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key, value


def _set_nested(data: dict, dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise ConfigError(".".join(parts[:i + 1]), "is not a table")
        node = nxt
    node[parts[-1]] = value


def apply_overrides(scenario: Scenario, overrides: Iterable[str]) -> Scenario:
    """A copy of ``scenario`` with ``KEY=VALUE`` overrides applied and validated."""
    data = to_dict(scenario)
    for item in overrides:
        key, value = parse_override(item)
        _set_nested(data, key, value)
    return _build(data)


def _model_comment(scenario: Scenario) -> list[str]:
    """Comment lines above ``[model]``: the model the controller uses, in absolute values."""
    m = scenario.model_robot
    pl, a = m.platform, m.arm
    return ["# [model]: the controller's belief, its own (never derived from [robot]): "
            "[model.robot]",
            "# times the factors. The values it uses (alpha, beta: the motors' effective "
            "ones, Eq. 11):",
            f"#   platform: m = {pl.m:.10g} kg, I = {pl.I:.10g} kg m^2, alpha = "
            f"{pl.alpha:.10g} N/V, beta = {pl.beta:.10g} kg/s, L = {pl.L:.10g} m, "
            f"r = {pl.r:.10g} m",
            f"#   arm: L1, L2, L3 = {a.L1:.10g}, {a.L2:.10g}, {a.L3:.10g} m; m1, m2, m3 = "
            f"{a.m1:.10g}, {a.m2:.10g}, {a.m3:.10g} kg; dynamics = \"{a.dynamics}\""]


def dumps(scenario: Scenario) -> str:
    """The fully resolved scenario as TOML; ``loads(dumps(s)) == s``.

    ``[model]`` holds the factors and the nominal robot they scale (``[model.robot]``),
    as a scenario file states them: reading it back applies the factors once. Comments
    say which table is the true plant and which the controller's belief, and give the
    model's values after the factors.
    """
    lines = tomli_w.dumps(to_dict(scenario)).split("\n")
    i = lines.index("[robot]")
    lines[i:i] = ["# [robot]: the true plant, what the simulation moves (the controller "
                  "sees it only through its sensors)."]
    i = lines.index("[model]")
    lines[i:i] = _model_comment(scenario)
    return "\n".join(lines)


def scenario_id(scenario) -> str:
    """sha256 of the resolved scenario's TOML (:func:`dumps`): equal ids give the same run."""
    return hashlib.sha256(dumps(scenario).encode()).hexdigest()
