"""Leak guard: the controller sees the plant only through its sensors, and the true
disturbance only in "known" mode.

The truth is poisoned: the loop is handed the plant's State with its pose, velocities and
joint rates (``POISONED``) replaced by NaN. Only three readers get the real State back
(:class:`Truth`): what the sensor hardware reads of the plant
(``omms.kernels.sensing.raw_readings``: the encoders count the joint and wheel angles, the
touch sensor touches the rail with the true robot), the true friction of Eq. 14
(``omms.kernels.tick.disturbance_vector``, for the log and the paper's "known" mode) and the
log's true columns (``omms.kernels.tick.write_row``); the plant integrates the truth. The
rest -- the processing of the readings, the laws, the observer, the slaves at the tick and
between the ticks -- gets the poisoned copy: one read of a poisoned value and the commands
turn NaN. So on every built-in whose controller claims to know only its sensors
(``sensors.mode = "hardware"``, read from the scenarios) a whole run must give the same
numbers, bit for bit, poisoned or not.

Then the disturbance itself: the true ``f_d`` and ``tau_1d`` the tick computes are made NaN.
The commands stay bit-identical where ``controller.disturbance`` is "unknown" or "observer";
in "known" mode the very first command is NaN.

The reference engine runs (plain Python): the loop calls the kernels through their modules'
globals, which monkeypatch wraps; the compiled engine is the same source
(tests/test_engine.py). The MuJoCo twin is poisoned where it hands the loop its state
(``TwinPlant.state``), the analytic plant by a plant object in the loop's ``plant`` slot
around the loop's own ``advance`` (omms.engine).
"""
import functools
import math

import numpy as np
import pytest

import omms
from omms import engine, scenario as sc
from omms.sim import plants
from omms.kernels import loop, sensing, tick

#: The State fields no controller may read with hardware sensors: it estimates them.
POISONED = ("X_C", "Y_C", "Phi_C", "dX_C", "dY_C", "dPhi_C", "dtheta1", "dtheta2", "dtheta3")
COMMANDS = ("u1", "u2", "u3", "tau1", "tau2", "tau3")
NAN3 = (math.nan,) * 3
#: Simulated s: the leak guard (the observer and the odometry well under way, the slaves
#: and the touch sensor working), the disturbance check (a few dozen ticks).
LEAK_DURATION = 2.0
DISTURBANCE_DURATION = 0.5

BUILTINS = sc.builtin_names()
HARDWARE = [n for n in BUILTINS if sc.load(n).sensors.mode == "hardware"]


def _scenario(name):
    s = sc.load(name, ["engine=reference"])
    if s.plant == "mujoco":
        pytest.importorskip("mujoco")
    return s


@functools.lru_cache(maxsize=None)
def _clean(name, duration):
    """The run as omms makes it (cached: both checks compare with it)."""
    return omms.simulate(_scenario(name), duration=duration)


def _commands(r):
    return np.column_stack([r[c] for c in COMMANDS])


class Truth:
    """The plant's true State and the poisoned copy the loop holds."""

    def __init__(self):
        self.true = self.shown = None

    def show(self, x):
        """The copy of the true State ``x`` the loop is given (and ``x`` kept as the truth)."""
        self.true, self.shown = x, poison(x)
        return self.shown

    def read(self, x):
        """What a reader of the real plant gets for the loop's ``x``: the truth."""
        return self.true if x is self.shown else x


def poison(x):
    return x._replace(**{f: math.nan for f in POISONED})


class AnalyticPlant:
    """The analytic plant in the loop's ``plant`` slot: the loop's own ``advance`` on the
    truth, the poisoned State handed back."""

    def __init__(self, scenario, x0, truth):
        self._advance = engine.get(scenario.engine).loop.advance
        self._truth = truth
        truth.show(x0)

    def state(self):
        return self._truth.shown

    def advance(self, k, x, cmd, st, run):
        assert x is self._truth.shown        # the loop holds nothing but the poisoned copy
        x_new, st, code = self._advance(0, k, self._truth.true, cmd, st, run)
        return self._truth.show(x_new), st, code


def _twin_plant(scenario, x0, truth):
    from omms.twin.plant import TwinPlant

    class PoisonedTwin(TwinPlant):
        def state(self):
            return truth.show(super().state())
    return PoisonedTwin(scenario, x0)


def _poisoned_run(m, s, duration):
    """``s`` run with the truth poisoned (``m`` a monkeypatch context)."""
    truth = Truth()
    opens = {"analytic": AnalyticPlant, "mujoco": _twin_plant}
    for name, b in plants.PLANTS.items():
        m.setitem(plants.PLANTS, name, plants.Backend(
            b.name, b.friction_formula, lambda scen, x0, f=opens[name]: f(scen, x0, truth)))
    raw, dist, row, sub = (sensing.raw_readings, tick.disturbance_vector, tick.write_row,
                           loop.substep)
    m.setattr(sensing, "raw_readings", lambda k, x, sn, true: raw(k, truth.read(x), sn, true))
    m.setattr(tick, "disturbance_vector", lambda x, *a: dist(truth.read(x), *a))
    m.setattr(tick, "write_row", lambda out, k, t, x, *a: row(out, k, t, truth.read(x), *a))
    # The slaves between the ticks, inside the analytic advance (the twin's read its state()).
    m.setattr(loop, "substep", lambda j, x, *a: sub(j, poison(x), *a))
    r = omms.simulate(s, duration=duration)
    assert truth.shown is not None and math.isnan(truth.shown.dX_C)   # the plant was ours
    return r


def test_the_leak_guard_covers_the_hardware_builtins():
    assert {"realistic", "experiment_hardware"} <= set(HARDWARE)


@pytest.mark.parametrize("name", HARDWARE)
def test_a_poisoned_truth_leaves_every_command_bit_identical(name, monkeypatch):
    s = _scenario(name)
    clean = _clean(name, LEAK_DURATION)
    with monkeypatch.context() as m:
        r = _poisoned_run(m, s, LEAK_DURATION)
    assert clean.completed and r.status == clean.status
    assert np.array_equal(_commands(r), _commands(clean))
    assert np.array_equal(r.data, clean.data, equal_nan=True)      # and so every column


def test_the_poison_is_seen_where_the_truth_is_read(monkeypatch):
    """The guard's own check: with ideal sensors the controller reads the poisoned State
    (as it may), and the first command is NaN."""
    s = sc.load("realistic", ["engine=reference", "sensors.mode=ideal", "hierarchy.enabled=false"])
    with monkeypatch.context() as m:
        r = _poisoned_run(m, s, DISTURBANCE_DURATION)
    assert "non-finite control command" in r.status
    assert not np.any(np.isfinite(_commands(r)[0]))


@pytest.mark.parametrize("name", BUILTINS)
def test_the_true_disturbance_reaches_the_controller_only_when_known(name, monkeypatch):
    s = _scenario(name)
    clean = _clean(name, DISTURBANCE_DURATION)
    with monkeypatch.context() as m:
        m.setattr(tick, "disturbance_vector", lambda *a: NAN3)
        m.setattr(tick, "arm_disturbance", lambda *a: NAN3)
        r = omms.simulate(s, duration=DISTURBANCE_DURATION)
    assert np.all(np.isfinite(_commands(clean)))
    if s.controller.disturbance == "known":
        assert "non-finite control command" in r.status
        assert not np.all(np.isfinite(_commands(r)[0]))
    else:
        assert r.status == clean.status
        assert np.array_equal(_commands(r), _commands(clean))
