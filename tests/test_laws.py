"""Python control laws on the loop (omms.sim.laws): the contract, the built-ins through it, bad laws."""
import math
import os
import textwrap

import numpy as np
import pytest

import omms
from omms.sim import laws
from omms import scenario as sc
from omms.cli import main
from omms.config import ConfigError

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

CONSTANT_LAW = """
class Constant:
    '''Six fixed inputs; remembers what it was given.'''
    def reset(self, model, dt):
        self.dt, self.model, self.seen = dt, model, []

    def step(self, t, y, ref):
        self.seen.append((t, y, ref))
        return (0.01, -0.02, 0.03, 1.0, -2.0, 0.5)       # tau1..3 N m, u1..3 V
"""


def _law_file(tmp_path, body, name="my_law.py"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return path


def test_a_law_in_a_file_runs_on_the_analytic_plant_with_the_sensors_and_actuators(tmp_path,
                                                                                    monkeypatch):
    _law_file(tmp_path, CONSTANT_LAW)
    monkeypatch.chdir(tmp_path)          # a file path is relative to the current folder
    # (Open loop, the arm turns through its singularity: the loss-of-tracking stop is off.)
    s = sc.load("paper", ["controller.law=my_law.py:Constant",
                          "actuators.wheel_voltage_limit=0.8", "sim.stop_on_lost=false"])
    law = laws.load(s.controller.law)
    r = omms.simulate(s, duration=0.5, law=law)
    assert r.completed and r.t.size == 51
    # What it returned reached the plant through the limits, and was logged.
    assert np.all(r["u1"] == 0.8) and np.all(r["u2"] == -0.8) and np.all(r["u3"] == 0.5)
    assert np.all(r["tau3"] == 0.03) and np.all(r["nsat"] == 2)
    assert law.dt == 0.01 and law.model.robot.m == pytest.approx(9.5)
    # It saw the measurement (ideal sensors: the true state at the tick) and the path.
    t, y, ref = law.seen[10]
    assert t == pytest.approx(0.1)
    assert y.theta == (r["theta1"][10], r["theta2"][10], r["theta3"][10])
    assert ref.q_R == (r["X_R"][10], r["Y_R"][10], r["Phi_R"][10])
    assert y.u_applied == (0.8, -0.8, 0.5) and y.clipped == (True, True, False, False, False, False)
    # The paper's "known" mode hands the law the true disturbance, as the built-in gets it.
    assert y.f_d == (r["fd1"][10], r["fd2"][10], r["fd3"][10])
    # The paper's columns it does not log are NaN; the measured errors are there.
    assert np.all(np.isnan(r["Sv1"])) and np.all(np.isfinite(r["e1_meas"]))
    # ... and the claims on them are not assessed, rather than passed or failed (on a run
    # past the transient: a shorter one cannot assess any of them).
    from omms import analysis
    r = omms.simulate(s, duration=12.0, law=laws.load(s.controller.law))
    claims = {c["id"]: c for c in analysis.claims(r)}
    for cid in ("mu_range", "eta_average_range", "Sv_settling", "ev_settling", "S_settling"):
        assert claims[cid]["holds"] is None and claims[cid]["measured"] is None, cid
        assert "does not log" in claims[cid]["note"], cid
    assert claims["eo_settling"]["holds"] is not None


def test_known_disturbance_reaches_a_law_only_in_known_mode(tmp_path):
    seen = {}

    class Probe:
        def reset(self, model, dt):
            pass

        def step(self, t, y, ref):
            seen.setdefault(model_mode, []).append(y.f_d + y.tau_1d)
            return (0.0,) * 6
    for model_mode in ("known", "unknown", "observer"):
        omms.simulate(sc.load("paper", [f"controller.disturbance={model_mode}"]),
                      duration=0.2, law=Probe())
    assert np.all(np.isfinite(seen["known"])) and np.any(np.array(seen["known"]) != 0)
    assert np.all(np.isnan(seen["unknown"])) and np.all(np.isnan(seen["observer"]))


@pytest.mark.parametrize("name,duration", [("paper", 20.0), ("realistic", 20.0),
                                           ("paper_unknown", 20.0), ("baseline_ct", 10.0)])
def test_the_paper_law_through_the_contract_equals_the_builtin(name, duration):
    """Oracle: the built-in compiled loop; the same law as a Python object in the law slot."""
    s = sc.load(name)
    a = omms.simulate(s, duration=duration)
    b = omms.simulate(s, duration=duration, law=laws.PaperLaw())
    assert a.status == b.status == "completed"
    np.testing.assert_array_equal(a.data, b.data)


def test_the_pid_baseline_through_the_contract_equals_the_builtin():
    s = sc.load("baseline_pid")
    a = omms.simulate(s, duration=10.0)
    b = omms.simulate(s, duration=10.0, law=laws.PIDLaw())
    np.testing.assert_array_equal(a.data, b.data)


def test_a_subclass_of_a_builtin_changes_what_it_overrides():
    class Stiffer(laws.PaperLaw):
        def step(self, t, y, ref):
            cmd = super().step(t, y, ref)
            return laws.Command(cmd.u, tuple(1.5 * v for v in cmd.tau))
    s = sc.load("paper")
    a = omms.simulate(s, duration=2.0)
    b = omms.simulate(s, duration=2.0, law=Stiffer())
    assert b.completed
    np.testing.assert_array_equal(a["tau1"][0], b["tau1"][0] / 1.5)
    assert not np.array_equal(a["theta1"], b["theta1"])


def test_a_law_on_the_twin():
    pytest.importorskip("mujoco")
    s = sc.load("experiment_realistic")
    a = omms.simulate(s, duration=1.0)
    b = omms.simulate(s, duration=1.0, law=laws.PaperLaw())
    np.testing.assert_array_equal(a.data, b.data)


def test_a_law_file_on_the_twin(tmp_path, monkeypatch):
    pytest.importorskip("mujoco")
    _law_file(tmp_path, CONSTANT_LAW)
    monkeypatch.chdir(tmp_path)
    s = sc.load("experiment", ["controller.law=my_law.py:Constant"])
    r = omms.simulate(s, duration=0.3)
    assert r.completed and np.all(r["u1"] == 1.0) and np.all(r["tau2"] == -0.02)


def test_the_example_pd_law_runs_from_the_command_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "pd"
    rc = main(["run", "paper", "--set", "controller.law=examples/pd_law.py:PDLaw",
               "--duration", "20", "--out", str(out), "--no-figures", "--quiet"])
    assert rc == 0
    r = omms.simulate(sc.load(str(out / "scenario.toml")), duration=20.0)
    late = r.t >= 10.0
    # A PD law without the disturbance's knowledge: centimetre-level, not the paper's.
    assert np.abs(r["e1"][late]).max() < 0.02 and np.abs(r["e3"][late]).max() < 0.1


BAD = [
    ("nope.py:Law", "nope.py"),
    ("my_law.py:Missing", "has no class 'Missing'"),
    ("my_law.py:NoStep", "NoStep has no method step"),
    ("my_law.py:Broken", "Broken() failed: RuntimeError: no"),
    ("no_such_package.module:Law", "cannot import module 'no_such_package.module'"),
    ("my_law.py:Five", "Five.step returned 5 values at t = 0.000 s"),
    ("my_law.py:NotANumber", "a value that is not a number"),
    ("my_law.py:Infinite", "Infinite.step returned a non-finite command at t = 0.010 s"),
    ("my_law.py:Scalar", "Scalar.step returned float"),
    ("my_law.py:Raises", "Raises.step raised ZeroDivisionError at t = 0.000 s: division by zero"),
    ("my_law.py:BadReset", "BadReset.reset raised TypeError"),
]
BAD_LAWS = """
import math
class NoStep:
    def reset(self, model, dt): pass
class Broken:
    def __init__(self): raise RuntimeError("no")
    def reset(self, model, dt): pass
    def step(self, t, y, ref): pass
class Five:
    def reset(self, model, dt): pass
    def step(self, t, y, ref): return (0.0,) * 5
class NotANumber:
    def reset(self, model, dt): pass
    def step(self, t, y, ref): return ("a",) * 6
class Infinite:
    def reset(self, model, dt): pass
    def step(self, t, y, ref): return (0.0,) * 5 + ((math.inf if t > 0 else 0.0),)
class Scalar:
    def reset(self, model, dt): pass
    def step(self, t, y, ref): return 1.0
class Raises:
    def reset(self, model, dt): pass
    def step(self, t, y, ref): return 1 / 0
class BadReset:
    def reset(self): pass
    def step(self, t, y, ref): return (0.0,) * 6
"""


@pytest.mark.parametrize("ref,message", BAD, ids=[b[0] for b in BAD])
def test_a_bad_law_is_one_line_naming_the_field(tmp_path, monkeypatch, capsys, ref, message):
    _law_file(tmp_path, BAD_LAWS)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="controller.law") as exc:
        omms.simulate(sc.load("paper", [f"controller.law={ref}"]), duration=0.5)
    assert message in str(exc.value)
    rc = main(["run", "paper", "--set", f"controller.law={ref}", "--duration", "0.5",
               "--out", str(tmp_path / "out"), "--no-figures", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[-1].startswith("omms: error: controller.law: ") and message in err[-1]


def test_a_law_that_fails_to_import_says_why(tmp_path, monkeypatch):
    _law_file(tmp_path, "import not_a_module\n", "broken.py")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="broken.py failed to import: ModuleNotFoundError"):
        laws.load("broken.py:Law")


def test_a_malformed_law_reference_is_refused_when_the_scenario_loads():
    for bad in ("just_a_name", "file.py:", ":Class", "file.py:not-an-identifier"):
        with pytest.raises(ConfigError, match="controller.law"):
            sc.load("paper", [f"controller.law={bad}"])


def test_non_finite_set_points_are_refused():
    nan3 = (math.nan,) * 3

    class BadSetpoints(laws.PaperLaw):
        def step(self, t, y, ref):
            cmd = super().step(t, y, ref)
            return laws.SlaveCommand(cmd.feedforward, cmd.setpoints._replace(ddq_WC=nan3))
    with pytest.raises(ConfigError, match="non-finite set-points .ddq_WC. at t = 0.000 s"):
        omms.simulate(sc.load("realistic"), duration=0.1, law=BadSetpoints())


def test_with_the_slaves_a_law_must_give_set_points(tmp_path):
    class OnlyCommand:
        def reset(self, model, dt):
            assert model.slaves

        def step(self, t, y, ref):
            return (0.0,) * 6
    with pytest.raises(ConfigError, match="must return an omms.sim.laws.SlaveCommand"):
        omms.simulate(sc.load("realistic"), duration=0.1, law=OnlyCommand())
