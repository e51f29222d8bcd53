"""Loss of control is a stop with a reason, not "completed" (issue 11, defect 4).

The rules (omms.sim.simulation, ``sim.lost_error``, ``sim.lost_time``): the largest of |e1|,
|e2|, |e4|, |e5| above the bound at every sample for the stated time, or det J of the
other sign than at the start. Checked against an independent scan of the same run with
the check off, which also shows that the check changes no number before its stop.
"""
import json

import numpy as np
import pytest

import omms
from omms.cli import main

REPRO = ["controller.disturbance=unknown", "actuators.wheel_voltage_limit=24",
         "actuators.joint_torque_limit=[0.5,0.5,0.5]"]


def _first_streak_end(over: np.ndarray, need: int) -> int:
    """The first index at which ``over`` has been true for more than ``need`` samples."""
    run = 0
    for i, o in enumerate(over):
        run = run + 1 if o else 0
        if run > need:
            return i
    return -1


def test_singularity_crossing_stops_the_run_at_the_first_sign_change():
    on = omms.simulate(omms.load("paper", REPRO), duration=30.0)
    off = omms.simulate(omms.load("paper", REPRO + ["sim.stop_on_lost=false"]), duration=30.0)
    assert off.completed                       # without the check: "completed", e1 far off
    d = off["detJ"]
    flip = int(np.flatnonzero(np.sign(d) == -np.sign(d[0]))[0])
    assert on.status.startswith(f"lost tracking at t = {off.t[flip]:.3f} s")
    assert "det J changed sign" in on.status and on.stop_time == off.t[flip]
    assert on.stop_reason.startswith("lost tracking: the arm passed through its singularity")
    # The partial results are the same numbers, up to and with the stop's row.
    assert on.t.size == flip + 1
    assert np.array_equal(on.data, off.data[:flip + 1], equal_nan=True)


def test_error_bound_for_a_stated_time():
    # paper_unknown degrades to about 0.1 m (its description) without a sign change of det
    # J: with a bound of 0.05 m for 1 s it is lost where the errors first stayed above it.
    rules = ["sim.lost_error=0.05", "sim.lost_time=1.0"]
    on = omms.simulate(omms.load("paper_unknown", rules))
    off = omms.simulate(omms.load("paper_unknown", rules + ["sim.stop_on_lost=false"]))
    e = np.max(np.abs(np.c_[off["e1"], off["e2"], off["e4"], off["e5"]]), axis=1)
    k = _first_streak_end(e > 0.05, int(round(1.0 / off.scenario.sim.dt_control)))
    assert k > 0 and np.all(np.sign(off["detJ"]) == np.sign(off["detJ"][0]))
    assert on.t.size == k + 1 and on.stop_time == off.t[k]
    assert "above sim.lost_error = 0.05 m for 1 s" in on.status
    assert np.array_equal(on.data, off.data[:k + 1], equal_nan=True)
    # lost_error = 0 turns the error rule off (and the default 0.5 m is never reached).
    assert omms.simulate(omms.load("paper_unknown", ["sim.lost_error=0"]),
                         duration=60.0).completed


def test_cli_exit_1_keeps_the_partial_results_and_says_when(tmp_path, capsys):
    out = tmp_path / "lost"
    code = main(["run", *sum((["--set", o] for o in REPRO), []), "--duration", "30",
                 "--out", str(out), "--no-figures", "--quiet"])
    assert code == 1
    err = capsys.readouterr().err
    assert "omms: lost tracking at t = " in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].startswith("lost tracking at t = ")
    assert summary["stop_reason"].startswith("lost tracking: the arm passed through")
    assert summary["stop_time_s"] == pytest.approx(summary["duration_s"])
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert len(rows) - 1 == summary["steps"] and summary["steps"] < 3001
    t_last = float(rows[-1].split(",")[0])
    assert summary["status"].startswith(f"lost tracking at t = {t_last:.3f} s")


@pytest.mark.parametrize("key,value", [("sim.lost_error", "-1"), ("sim.lost_time", "-0.5"),
                                       ("sim.stop_on_lost", "1")])
def test_bad_rules_name_the_field(key, value):
    with pytest.raises(omms.config.ConfigError) as e:
        omms.load("paper", [f"{key}={value}"])
    assert e.value.path == key


def test_duration_means_the_same_in_the_library_and_the_cli():
    """0 (or None) is the path's duration, as sim.duration = 0 is in a file; NaN, inf and
    negative durations are one ConfigError naming ``duration``."""
    from omms.sim.simulation import run_steps
    s = omms.load("paper")
    assert run_steps(s, 0.0) == run_steps(s, None) == run_steps(s)
    assert run_steps(s, 0.0) == round(s.path_model.duration / s.sim.dt_control)
    for bad in (float("nan"), float("inf"), -1.0, "3"):
        with pytest.raises(omms.config.ConfigError) as e:
            run_steps(s, bad)
        assert e.value.path == "duration"
