"""Every built-in scenario against its golden time series (tests/golden, written at 043d4f2;
``realistic`` and ``experiment_hardware`` rewritten in issue 19, below).

The golden files hold decimated rows of each built-in's run (the whole path on the
analytic plant, the first 20 s on the MuJoCo twin), its status and its metrics and
claims. A redesign must reproduce them: every column within 1e-12 of its own scale
(the largest magnitude it reaches in the stored rows), NaN where they are NaN.

Issue 19 (the control system, part 2) made the slaves' model compute what the slave firmware
computes, to the bit: each wheel's set-point ramped on its own (its rate and slope as the
master sends them in SETPOINT) instead of the platform's ramped and mapped onto the wheels at
each sample, and the period's mean command as the sum of the samples over their number
instead of a sum of each divided by it. The same mathematics, other roundings; the control
system's lockstep run then gives ``omms run``'s numbers bit for bit. Every built-in with the
hierarchy off is unchanged to the bit, ``baseline_pid`` moved by 7e-16 of a column's scale
(within this test's 1e-12). Two were rewritten: ``experiment_hardware`` moved by up to
7.9e-10 (e5) over its 20 s and its metrics by up to 4.9e-9 (relative); ``realistic``
(and ``realistic_ideal_calibration``, whose series is the same) agreed to 1e-12 until 5 s, 1e-10 until
15 s and 1e-8 until 85 s, and by 125 s an encoder or ADC code had come out the other side of
its boundary and the runs went apart by a count: its sliding-mode signals differ by up to
48 % of their scale at a row (eta2), the errors' maxima after the transient by up to 0.7 %
(e4 0.819 -> 0.813 mm), settling times of the chattering signals by up to 13 %, every claim's
verdict the same. The loop amplifies a change of the last bit about tenfold every 10-20 s
(what makes this test a test of bit-identity for it).

They were written before runs were stopped on a loss of tracking (``sim.stop_on_lost``,
issue 11), so they are run with that check off; tests/test_lost_tracking.py shows that with
it on a run is the same numbers up to its stop. Here: which built-ins lose tracking at all.
"""
import json
import math
import os

import numpy as np
import pytest

import omms
from omms import analysis, scenario as sc
from omms.sim.simulation import lost_tracking

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "golden")
RTOL = 1e-12


def _golden(name):
    with np.load(os.path.join(HERE, f"{name}.npz")) as z:
        return {k: z[k] for k in z.files}


def _duration(scenario):
    return None if scenario.plant == "analytic" else 20.0


def _close(a, b, scale):
    both_nan = np.isnan(a) & np.isnan(b)
    same = (a == b) | both_nan
    return same | (np.abs(a - b) <= RTOL * scale)


def _compare_numbers(got, want, path=""):
    """Nested metrics/claims: numbers within RTOL relative, everything else equal."""
    if isinstance(want, dict):
        assert set(got) == set(want), path
        for k in want:
            _compare_numbers(got[k], want[k], f"{path}.{k}")
    elif isinstance(want, list):
        assert len(got) == len(want), path
        for i, (g, w) in enumerate(zip(got, want)):
            _compare_numbers(g, w, f"{path}[{i}]")
    elif isinstance(want, float) and not isinstance(want, bool):
        if math.isnan(want):
            assert math.isnan(got), path
        else:
            assert got == pytest.approx(want, rel=RTOL, abs=1e-300), path
    else:
        assert got == want, path


#: The calibration assumptions before issue 13 (omms.sensors.calibration): the robot starts
#: exactly where it believes, its potentiometers ideal. Issue 13 turned placement and pot
#: errors on in `realistic` and the built-ins based on it; the golden runs are with these
#: (a no-op for the others), which the built-in `realistic_ideal_calibration` keeps: its
#: golden file is `realistic`'s, and tests/test_calibration.py shows it is `realistic`
#: with just these values.
BEFORE_ISSUE_13 = ("sensors.calibration.start_sd_mm=0.0",
                   "sensors.calibration.start_heading_sd_deg=0.0",
                   "sensors.calibration.pot_offset_sd_deg=0.0",
                   "sensors.calibration.joints='pots'", "sensors.joint.linearity=0.0")


#: Metrics analysis.metrics has gained since the golden files were written.
ADDED_METRICS = {f"e{i}_meas" for i in range(1, 7)}


def load_golden_scenario(name):
    """Built-in ``name`` as its golden run was made (no loss-of-tracking stop, issue 11;
    the calibration of before issue 13; on the twin, the six-roller wheel it had before
    issue 13 gave it twelve rollers that roll smoothly: omms.twin.model.ROLLERS6)."""
    from omms.twin.model import ROLLERS6_OVERRIDES
    s = sc.load(name, ["sim.stop_on_lost=false", *BEFORE_ISSUE_13])
    if s.plant == "mujoco":
        s = sc.load(name, ["sim.stop_on_lost=false", *BEFORE_ISSUE_13, *ROLLERS6_OVERRIDES])
    return s


#: The built-ins whose loop is unstable (their golden runs diverge): they lose tracking by
#: the default rules; no other built-in may.
UNSTABLE = {"experiment", "realistic_delay", "realistic_table_motors"}


@pytest.mark.parametrize("name", sc.builtin_names())
def test_builtin_reproduces_its_golden_time_series(name):
    g = _golden(name)
    s = load_golden_scenario(name)
    if s.plant == "mujoco":
        pytest.importorskip("mujoco")
    r = omms.simulate(s, duration=_duration(s))
    assert r.status == str(g["status"])
    assert r.t.size == int(g["n"])
    rows = g["rows"]
    for j, col in enumerate(g["columns"]):
        want = g["data"][:, j]
        got = np.asarray(r[str(col)])[rows]
        finite = want[np.isfinite(want)]
        scale = float(np.max(np.abs(finite))) if finite.size else 0.0
        ok = _close(got, want, scale)
        assert ok.all(), (f"{col}: {np.count_nonzero(~ok)} rows differ, worst "
                          f"{np.nanmax(np.abs(got - want)):.3e} against scale {scale:.3e}")
    summary = json.loads(str(g["summary"]))
    got = json.loads(json.dumps(analysis.metrics(r)))
    # Metrics added since the golden files were written (issue 13: the measured errors).
    assert set(got) - set(summary["metrics"]) <= ADDED_METRICS
    _compare_numbers({k: got[k] for k in summary["metrics"]}, summary["metrics"], "metrics")
    _compare_numbers(json.loads(json.dumps(analysis.claims(r))), summary["claims"], "claims")
    k, why = lost_tracking(r)
    assert (k >= 0) == (name in UNSTABLE), (k, why)
