"""Scenario schema: built-ins, round trips, overrides and validation errors."""
import pytest

from omms import scenario as sc
from omms.config import ConfigError


def test_builtins_load_and_have_descriptions():
    names = sc.builtin_names()
    assert {"paper", "paper_printed"} <= set(names)
    for name in names:
        s = sc.load(name)
        assert s.name == name
        assert s.description


def test_paper_defaults_are_the_papers_values():
    s = sc.load("paper")
    assert s.robot.platform.m == 9.5 and s.robot.platform.I == 0.19
    assert s.robot.platform.alpha == 0.087 and s.robot.platform.beta == 11.4
    assert s.controller.gains.K == (1.7, 1.7, 1.7)
    assert s.controller.gains.k == (0.4, 1.5, 0.4)
    assert s.controller.gains.delta == 0.1
    assert s.controller.disturbance == "known"
    assert (s.initial.X_E, s.initial.Y_E, s.initial.Phi_E_deg) == (0.395, 0.395, 5.0)
    assert sc.load("paper_printed").robot.arm.dynamics == "printed"


@pytest.mark.parametrize("name", ["paper", "paper_printed"])
def test_dumps_loads_round_trip(name):
    s = sc.load(name)
    assert sc.loads(sc.dumps(s)) == s


def test_overrides_apply_and_validate():
    s = sc.load("paper", ["seed=7", "controller.gains.K=[1, 2, 3]", "disturbance.friction=random",
                          'controller.disturbance="unknown"'])
    assert s.seed == 7
    assert s.controller.gains.K == (1.0, 2.0, 3.0)
    assert s.disturbance.friction == "random"
    assert s.controller.disturbance == "unknown"
    assert sc.apply_overrides(sc.load("paper"), ["seed=7"]).seed == 7


def test_model_is_separate_from_plant():
    s = sc.load("paper", ["model.mass_factor=1.2", "model.robot.arm.dynamics=printed"])
    assert s.model_robot.platform.m == pytest.approx(1.2 * s.robot.platform.m)
    assert s.model_robot.arm.dynamics == "printed" and s.robot.arm.dynamics == "derived"


@pytest.mark.parametrize("override, field, reason", [
    ("foo=1", "foo", "unknown key"),
    ("robot.arm.m1=-1", "robot.arm.m1", "must be >= 0.001"),
    ("robot.platform.m=0", "robot.platform.m", "must be >= 0.01"),
    ("robot.platform.r=1e-308", "robot.platform.r", "must be >= 0.001"),   # r^2 underflows
    ("controller.gains.delta=0", "controller.gains.delta", "must be > 0"),
    ("controller.gains.K=[1, 2]", "controller.gains.K", "expected 3 values"),
    ("controller.gains.K=fast", "controller.gains.K", "expected a list"),
    ('seed="one"', "seed", "expected an integer"),
    ("seed=-1", "seed", "must be >= 0"),
    ("sim.dt_control=0", "sim.dt_control", "must be > 0"),
    ("disturbance.friction=sticky", "disturbance.friction", "must be one of"),
    ("robot.platform.mass=3", "robot.platform.mass", "unknown key"),
    ("controller.gains.theta_d_deg=[45, 0, -45]", "controller.gains.theta_d_deg", "singular"),
    ("robot.arm=3", "robot.arm", "expected a table"),
    ("novalue", "--set", "expected KEY=VALUE"),
])
def test_bad_values_name_the_field(override, field, reason):
    with pytest.raises(ConfigError) as exc:
        sc.load("paper", [override])
    assert exc.value.path == field
    assert reason in exc.value.reason
    assert "\n" not in str(exc.value)


def test_bad_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        sc.load(str(bad))
    seg = tmp_path / "seg.toml"
    seg.write_text('[[path.segments]]\nkind = "line"\nlength = 0.0\n')
    with pytest.raises(ConfigError) as exc:
        sc.load(str(seg))
    assert exc.value.path == "path.segments[0].length"
    with pytest.raises(ConfigError, match="cannot read"):
        sc.load(str(tmp_path / "missing.toml"))
    with pytest.raises(ConfigError, match="no built-in scenario"):
        sc.load("no_such_scenario")


def test_nested_relative_bases_and_bad_files(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.toml").write_text('base = "sub/b.toml"\nname = "a"\n')
    (tmp_path / "sub" / "b.toml").write_text('base = "c.toml"\nseed = 3\n')
    (tmp_path / "sub" / "c.toml").write_text('seed = 9\n[controller]\ndisturbance = "unknown"\n')
    s = sc.load(str(tmp_path / "a.toml"))
    assert (s.name, s.seed, s.controller.disturbance) == ("a", 3, "unknown")
    bad = tmp_path / "bin.toml"
    bad.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="not UTF-8"):
        sc.load(str(bad))


@pytest.mark.parametrize("override, field, reason", [
    ("sim.duration=1e12", "sim.duration", "at most"),
    ("sim.dt_control=1e9", "sim.duration", "shorter than one control period"),
    ("path.segments={kind='line'}", "path.segments", "expected a list of tables"),
    ("model.robot.arm.dynamics=printed", None, None),
])
def test_run_length_and_cross_field_checks(override, field, reason):
    from omms.sim.simulation import run_steps
    if field is None:
        with pytest.raises(ConfigError, match="L1 = L2 = L3") as exc:
            sc.load("paper", [override, "model.robot.arm.L1=0.2"])
        assert exc.value.path == "model.robot.arm.dynamics"
        return
    with pytest.raises(ConfigError) as exc:
        run_steps(sc.load("paper", [override]))
    assert exc.value.path == field and reason in exc.value.reason


def test_custom_path_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('name = "square"\n[path]\nspeed = 0.02\n'
                 '[[path.segments]]\nkind = "line"\nlength = 0.5\n'
                 '[[path.segments]]\nkind = "arc"\nradius = 0.4\nangle_deg = -90\n')
    s = sc.load(str(f))
    assert s.path.speed == 0.02 and len(s.path.segments) == 2
    assert s.path.segments[1].angle_deg == -90.0


def test_base_inherits_and_overrides(tmp_path):
    s = sc.load("baseline_ct")
    r = sc.load("realistic_ideal_sensors")
    assert s.controller.switching == "none" and s.name == "baseline_ct"
    assert s.controller.gains == r.controller.gains and s.robot == r.robot
    f = tmp_path / "mine.toml"
    f.write_text('base = "realistic_ideal_sensors"\nname = "mine"\n[controller.gains]\nK = [2.0, 2.0, 2.0]\n')
    m = sc.load(str(f))
    assert m.controller.gains.K == (2.0, 2.0, 2.0)
    assert m.controller.gains.Q == r.controller.gains.Q
    assert m.description == ""  # not inherited
    loop = tmp_path / "loop.toml"
    loop.write_text('base = "loop.toml"\n')
    with pytest.raises(ConfigError, match="its own base"):
        sc.load(str(loop))


# --------------------------------------------------------------------------- where users start


def test_simulate_takes_a_name_a_seed_and_overrides():
    import omms
    a = omms.simulate("paper", duration=0.5)
    b = omms.simulate(sc.load("paper"), duration=0.5)
    assert a.scenario == b.scenario and (a.data == b.data).all()
    c = omms.simulate("paper", duration=0.5, seed=2)
    assert c.scenario.seed == 2 and c.scenario == sc.load("paper", "seed=2")
    d = omms.simulate("paper", duration=0.5, overrides={"controller.gains.K": [2.0, 2.0, 2.0]})
    assert d.scenario.controller.gains.K == (2.0, 2.0, 2.0)
    assert not (d["e1"] == a["e1"]).all()


def test_load_takes_one_override_string_or_a_mapping():
    assert sc.load("paper", "seed=2").seed == 2                  # not 's', 'e', 'e', 'd' ...
    assert sc.load("paper", ["seed=2", "sim.duration=5"]).sim.duration == 5.0
    s = sc.load("paper", {"seed": 3, "sensors.mode": "hardware"})
    assert (s.seed, s.sensors.mode) == (3, "hardware")


@pytest.mark.parametrize("call,field", [
    (lambda: sc.load("paper", [3]), "overrides"),
    (lambda: sc.load("paper", {"": 1}), "overrides"),
    (lambda: sc.load(7), "scenario"),
    (lambda: sc.load("paper", {"seed": -1}), "seed"),
    (lambda: __import__("omms").simulate(3.5), "scenario"),
    (lambda: __import__("omms").simulate("paper", seed="x"), "seed")])
def test_the_api_refuses_in_one_line_about_the_api(call, field):
    with pytest.raises(ConfigError) as e:
        call()
    assert e.value.path == field and "\n" not in str(e.value) and "--set" not in str(e.value)


def test_a_folder_named_like_a_builtin_does_not_hide_it(tmp_path, monkeypatch):
    import subprocess
    import sys
    (tmp_path / "paper").mkdir()                 # e.g. runs/paper, and omms run from runs/
    monkeypatch.chdir(tmp_path)
    assert sc.load("paper").name == "paper"
    for args in (["show", "paper"], ["scenarios"]):
        p = subprocess.run([sys.executable, "-m", "omms.cli", *args], capture_output=True,
                           text=True, timeout=120)
        assert p.returncode == 0, p.stderr
    # A file of that name is the file (a scenario the user wrote), not the built-in.
    (tmp_path / "mine").write_text('base = "paper"\nseed = 5\n')
    assert sc.load("mine").seed == 5
