"""The compiled engine against the reference engine: same source, same numbers."""
import numpy as np
import pytest

import omms
from omms import engine, scenario as sc
from omms.config import ConfigError

VARIANTS = [[], ["disturbance.friction=random", "seed=5"], ["disturbance.friction=coulomb",
            "disturbance.axial=true"], ['controller.disturbance="unknown"'],
            ["controller.switching=sign", "controller.theta_dd_d=zero",
             "controller.omega_dot=difference", "controller.phi_dot_E=measured"],
            ["model.mass_factor=1.3", "model.robot.arm.dynamics=printed"],
            ["controller.disturbance=observer", "disturbance.friction=slip", "disturbance.axial=true",
             "robot.platform.motor_constants=physical",
             "model.robot.platform.motor_constants=physical", "actuators.wheel_voltage_limit=3",
             "actuators.delay_steps=1"],
            ["sensors.mode=hardware", "hierarchy.enabled=true", "controller.disturbance=observer"],
            ["controller.coupling=model", "controller.disturbance=observer",
             "robot.platform.motor_constants=physical",
             "model.robot.platform.motor_constants=physical", "robot.coupled=true"],
            ["sensors.mode=hardware", "sensors.tracking=touch", "controller.disturbance=observer"]]


def _pair(name, sets, duration):
    a = omms.simulate(sc.load(name, sets + ["engine=reference"]), duration=duration)
    b = omms.simulate(sc.load(name, sets + ["engine=compiled"]), duration=duration)
    return a, b


@pytest.mark.parametrize("name", sc.builtin_names())
def test_engines_agree_on_every_builtin(name):
    a, b = _pair(name, [], 4.0)
    assert a.status == b.status
    # Every built-in completes, except the paper's loop on the twin (docs/twin.md).
    assert a.completed or name == "experiment"
    np.testing.assert_allclose(b.data, a.data, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("sets", VARIANTS[1:], ids=lambda s: ",".join(s))
def test_engines_agree_on_variants(sets):
    a, b = _pair("paper", sets, 2.0)
    assert a.status == b.status
    np.testing.assert_allclose(b.data, a.data, rtol=1e-9, atol=1e-12)


def test_engines_agree_when_the_run_stops_early():
    for sets in (["initial.theta_deg=[45, 0, -45]"], ["sim.dt_control=0.5", "sim.substeps=1"]):
        a, b = _pair("paper", sets, 200.0)
        assert not a.completed and a.status == b.status
        assert a.data.shape == b.data.shape


def test_unknown_engine_is_a_config_error():
    with pytest.raises(ConfigError, match="engine"):
        sc.load("paper", ["engine=fortran"])
    with pytest.raises(ConfigError, match="engine"):
        engine.get("fortran")


def test_the_python_path_of_each_slot():
    """Oracle: the loop's call structure (run_chunk -> step -> tick -> decide -> control;
    step -> advance), and the master's tick on the same way to the law (master_tick ->
    decide -> control)."""
    law = {"run_chunk", "step", "tick", "decide", "master_tick"}
    assert engine.python_path({"advance"}) == {"run_chunk", "step"}
    assert engine.python_path({"control"}) == law
    assert engine.python_path({"advance", "control"}) == law
    assert engine.python_path(set()) == set()
