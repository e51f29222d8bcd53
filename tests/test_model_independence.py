"""The controller's model is its own (docs/model.md): ``[model.robot]`` times the factors.

A change of the true plant (``robot.*``, by a file, ``--set`` or ``omms batch --vary``) never
moves what the controller believes; ``model.robot.*`` moves only that. Every built-in still
resolves to the model it had when the model was the truth times the factors.
"""
import contextlib
import dataclasses
import io

import numpy as np
import pytest

import omms
from omms import batch, scenario as sc
from omms.sim import pack
from omms.cli import main
from omms.config import ConfigError, _type_hints, to_dict
from omms.model.params import RobotParams

COMMANDS = ("u1", "u2", "u3", "tau1", "tau2", "tau3")


def _old_model(s) -> RobotParams:
    """The model as omms built it before [model.robot]: the TRUE plant times the factors
    (``model.arm_dynamics = "same"``, which every built-in had: the plant's dynamics)."""
    tp, a, f = s.robot.platform, s.robot.arm, s.model
    pl = dataclasses.replace(tp, m=tp.m * f.mass_factor, I=tp.I * f.inertia_factor,
                             alpha=tp.alpha_eff * f.alpha_factor,
                             beta=tp.beta_eff * f.beta_factor, motor_constants="table")
    arm = dataclasses.replace(a, m1=a.m1 * f.link_mass_factor, m2=a.m2 * f.link_mass_factor,
                              m3=a.m3 * f.link_mass_factor)
    return RobotParams(pl, arm)


def _flat(d, path=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flat(v, f"{path}{k}.")
        else:
            yield f"{path}{k}", v


@pytest.mark.parametrize("name", sc.builtin_names())
def test_every_builtin_resolves_to_the_model_it_had(name):
    s = sc.load(name)
    got, want = dict(_flat(to_dict(s.model_robot))), dict(_flat(to_dict(_old_model(s))))
    assert got.keys() == want.keys()
    for key in want:      # equal, not close: the same float operations on the same numbers
        assert got[key] == want[key], (name, key, got[key], want[key])
    assert pack.robot_record(s.model_robot) == pack.robot_record(_old_model(s))


def _robot_leaves(rec, path="robot"):
    """(key, another valid value) for every leaf of the true plant's record ``rec``."""
    hints = _type_hints(type(rec))
    for f in dataclasses.fields(rec):
        tp, key, now = hints[f.name], f"{path}.{f.name}", getattr(rec, f.name)
        if dataclasses.is_dataclass(tp):
            yield from _robot_leaves(now, key)
        elif tp is bool:
            yield key, not now
        elif tp is str:
            yield key, next(c for c in f.metadata["check"].choices if c != now)
        elif tp is int:
            yield key, now + 1
        else:
            # 30 % more, or a small value where the field is 0 (the wheels' slip: off)
            yield key, now * 1.3 if now else 0.001


@pytest.mark.parametrize("base", ["paper", "realistic"])
def test_no_true_parameter_moves_the_model(base):
    ref = sc.load(base)
    leaves = list(_robot_leaves(ref.robot))
    assert len(leaves) >= 20          # every platform, arm and motor field, and 'coupled'
    for key, value in leaves:
        text = f'"{value}"' if isinstance(value, str) else str(value).lower()
        s = sc.load(base, [f"{key}={text}"])
        assert s.robot != ref.robot, key                    # the override took
        assert s.model_robot == ref.model_robot, key        # the belief did not move
        assert pack.controller_record(s) == pack.controller_record(ref), key


def test_a_heavier_plant_leaves_the_model_mass_and_changes_the_commands():
    base = sc.load("realistic")
    s = sc.load("realistic", ["robot.platform.m=12.35"])
    assert s.model.mass_factor != 1.0
    assert s.model_robot.platform.m == s.model.robot.platform.m * s.model.mass_factor
    assert s.model_robot.platform.m == base.model_robot.platform.m
    assert s.model_robot.platform.m != 12.35 * s.model.mass_factor   # the old leak
    # A model that followed the truth is a different controller: other commands.
    follows = sc.load("realistic", ["robot.platform.m=12.35", "model.robot.platform.m=12.35"])
    assert follows.model_robot.platform.m == 12.35 * s.model.mass_factor
    a = omms.simulate(s, duration=1.0)
    b = omms.simulate(follows, duration=1.0)
    assert a.completed and b.completed
    assert not np.array_equal(np.column_stack([a[c] for c in COMMANDS]),
                              np.column_stack([b[c] for c in COMMANDS]))


def test_a_model_override_moves_only_the_model():
    base = sc.load("realistic")
    s = sc.load("realistic", ["model.robot.platform.m=12.35", "model.robot.arm.L1=0.2"])
    assert s.robot == base.robot
    assert s.model_robot.platform.m == 12.35 * s.model.mass_factor
    assert s.model_robot.arm.L1 == 0.2 and s.robot.arm.L1 == base.robot.arm.L1


def test_a_batch_over_a_true_link_mass_has_two_plants_and_one_model():
    base = sc.load("realistic")
    runs = batch.expand(base, 2, ["robot.arm.m1=values(0.9, 1.1)"])
    plants = [s.robot for _i, s, _d in runs]
    models = [s.model_robot for _i, s, _d in runs]
    assert [p.arm.m1 for p in plants] == [0.9, 1.1]
    assert models[0] == models[1] == base.model_robot
    assert models[0].arm.m1 == base.model.robot.arm.m1 * base.model.link_mass_factor


def _show(args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["show", *args])
    return code, out.getvalue(), err.getvalue()


def test_show_labels_the_plant_and_the_belief_and_reads_back_once():
    sets = ["robot.platform.m=12.35"]
    s = sc.load("realistic", sets)
    code, text, _ = _show(["realistic", "--set", sets[0]])
    assert code == 0
    lines = text.splitlines()
    robot, model = lines.index("[robot]"), lines.index("[model]")
    assert lines[robot - 1].startswith("# [robot]: the true plant")
    assert any(ln.startswith("# [model]: the controller's belief") for ln in lines[robot:model])
    m = s.model_robot.platform
    assert f"#   platform: m = {m.m:.10g} kg, I = {m.I:.10g} kg m^2" in text
    assert "[model.robot.platform]" in lines and "[model.robot.arm]" in lines
    # What it prints reads back as the same scenario: the factors applied once.
    back = sc.loads(text)
    assert back == s and back.model_robot == s.model_robot


def test_a_runs_scenario_toml_says_what_the_controller_believed_and_reruns(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", "realistic", "--set", "robot.platform.m=12.35", "--duration", "0.5",
                 "--out", str(a), "--quiet", "--no-figures"]) == 0
    saved = sc.load(str(a / "scenario.toml"))
    assert saved.robot.platform.m == 12.35
    assert saved.model_robot == sc.load("realistic").model_robot
    assert main(["run", str(a / "scenario.toml"), "--out", str(b), "--quiet",
                 "--no-figures"]) == 0
    assert (b / "timeseries.csv").read_bytes() == (a / "timeseries.csv").read_bytes()


@pytest.mark.parametrize("override, field", [
    ("model.arm_dynamics=printed", "model.arm_dynamics"),      # the rule that followed the plant
    ("model.robot.coupled=true", "model.robot.coupled"),       # that is controller.coupling
])
def test_keys_that_would_tie_the_model_to_the_plant_are_refused(override, field):
    with pytest.raises(ConfigError) as exc:
        sc.load("paper", [override])
    assert exc.value.path == field
    code, _, err = _show(["paper", "--set", override])
    assert code == 2 and err.count("\n") == 1 and err.startswith(f"omms: error: {field}: ")
