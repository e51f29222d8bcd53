"""Wheel slip on the analytic plant (omms.model.wheels, ``[robot.wheels]``; issue 13, item 3).

- Zero slip is Eq. 6 bit for bit: no built-in turns the model on; the plant with the model
  on but every magnitude 0 integrates the same wheel angles as Eq. 6's; the slip never
  moves the robot (the motion is Eqs. 12 and 18's, only the wheel angles change).
- With slip, a steady drive's wheel angles follow the model's closed form (an independent
  numpy implementation of omms.model.wheels' formula, with the ripple integrated exactly).
- The odometry of ``examples/realistic_slip.toml`` drifts by the size docs/model.md states
  (5 seeds, 30 s), where ``realistic`` stays within micrometres.
- The same seed gives the same wheels and the same run, bit for bit.
- Bad values: one line naming the field.
"""
import math
import os

import numpy as np
import pytest

import omms
from omms import engine
from omms.sim import odometry, pack
from omms.model import wheels
from omms import scenario as sc
from omms.cli import main
from omms.config import ConfigError
from omms.kernels import plant as plant_py
from omms.kernels.records import NO_SLIP, Friction, Input, Plant, State, WheelSlip

EXAMPLE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                       "examples", "realistic_slip.toml")
K = engine.get("compiled")


def _plant(s, slip=NO_SLIP):
    return Plant(pack.robot_record(s.robot), pack.disturbance_record(s.disturbance), slip)


def _drive(p, x, inputs, h=2.5e-3, n_sub=4, T=0.01):
    """The compiled RK4 over ``len(inputs)`` control periods; the states after each."""
    out = []
    for k, u in enumerate(inputs):
        x = K.plant.rk4(k * T, x, u, p, h, n_sub)
        out.append(x)
    return out


def _inputs(n, seed=0):
    """Voltages and torques that translate and turn the robot, with friction samples."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    return [Input((3.0 + np.sin(tk), -2.0 + np.cos(0.7 * tk), 1.5), (0.1, -0.05, 0.02),
                  tuple(rng.standard_normal(3)), tuple(rng.standard_normal(3))) for tk in t]


# --------------------------------------------------------------------------- zero slip


@pytest.mark.parametrize("name", sc.builtin_names())
def test_no_builtin_turns_the_slip_on(name):
    s = sc.load(name)
    assert not s.robot.wheels.on
    assert wheels.record(s) == NO_SLIP


def test_zero_magnitudes_integrate_eq6_bit_for_bit():
    """The slip branch with every magnitude 0 is Eq. 6's arithmetic: the same wheel angles,
    bit for bit, over 500 periods of a drive that translates and turns (slip friction)."""
    s = sc.load("realistic")
    x0 = pack.initial_state(s)
    r = s.robot.platform.r
    zero = WheelSlip(True, (r, r, r), 0.0, 6.0, (0.3, 1.0, 2.0), (0.0, 0.0, 0.0),
                     (0.0, 0.0, 0.0))
    u = _inputs(500)
    eq6 = _drive(_plant(s), x0, u)
    on = _drive(_plant(s, zero), x0, u)
    assert [tuple(x) for x in on] == [tuple(x) for x in eq6]
    assert abs(eq6[-1].wheel1) > 1.0            # the wheels did turn
    # Today's wheel rates: the state derivative's wheel part is Eq. 6, Eqs. 5-6 verbatim.
    x = eq6[-1]
    d = K.plant.rhs(5.0, x, u[-1], _plant(s))
    S, C = K.platform.wheel_directions(x.Phi_C)
    assert (d.wheel1, d.wheel2, d.wheel3) == K.platform.wheel_speeds(
        S, C, (x.dX_C, x.dY_C, x.dPhi_C), s.robot.platform.L, r)


def test_slip_moves_the_wheels_not_the_robot():
    s = sc.load(EXAMPLE)
    x0 = pack.initial_state(s)
    u = _inputs(300)
    eq6 = _drive(_plant(s), x0, u)
    slip = _drive(_plant(s, wheels.record(s)), x0, u)
    assert [tuple(x)[:12] for x in slip] == [tuple(x)[:12] for x in eq6]
    dw = np.array(tuple(slip[-1])[12:]) - np.array(tuple(eq6[-1])[12:])
    assert np.all(np.abs(dw) > 1e-6)            # rad, each wheel differs


def test_compiled_slip_equals_plain_python():
    """The slip branch compiled (numba) and run as plain Python give the same states."""
    s = sc.load(EXAMPLE)
    p = _plant(s, wheels.record(s))
    x0 = pack.initial_state(s)
    u = _inputs(50)
    compiled = _drive(p, x0, u)
    x = x0
    for k, uk in enumerate(u):
        x = plant_py.rk4(k * 0.01, x, uk, p, 2.5e-3, 4)
        np.testing.assert_allclose(tuple(x), tuple(compiled[k]), rtol=1e-13, atol=1e-15)


# --------------------------------------------------------------------------- closed form


def _closed_form_rates(x, u, p, fM_max, v_slip):
    """``g_i`` (m/s), the numerator of omms.model.wheels' law, from the paper's geometry: Eqs. 2-6
    for the ground speeds, the contact velocity along each axle, Eq. 11 and coulomb
    friction for the drive force; written here from the equations, not the kernels."""
    a = 2.0 * np.pi * np.arange(3) / 3.0 + x.Phi_C
    v = -np.sin(a) * x.dX_C + np.cos(a) * x.dY_C + p.robot.L * x.dPhi_C
    ax = np.cos(a) * x.dX_C + np.sin(a) * x.dY_C
    F = p.robot.alpha * np.array(u.u) - p.robot.beta * v - fM_max * np.tanh(v / v_slip)
    w = p.wheels
    return v + np.abs(v) * np.array(w.compliance) * F + np.array(w.axial) * ax


@pytest.mark.parametrize("ripple", [0.0, 0.01])
def test_steady_drive_wheel_angles_follow_the_closed_form(ripple):
    """Constant voltages on coulomb friction (axial forces on): once the body twist is
    steady, each wheel's ground speed, drive force and axial speed are constant, so
    ``r_i (psi + rho/n sin(n psi + phi))`` grows as ``g_i t`` exactly (the ripple term
    integrates the law's denominator)."""
    s = sc.load("realistic", ["disturbance.friction=coulomb", "disturbance.axial=true",
                              "disturbance.tau_amplitude=[0, 0, 0]"])
    r = s.robot.platform.r
    slip = WheelSlip(True, (r * 1.01, r * 0.995, r * 1.003), ripple, 6.0, (0.3, 1.1, 2.0),
                     (0.1 / 31.0, 0.1 / 31.0, 0.1 / 31.0), (0.01, -0.02, 0.005))
    p = _plant(s, slip)
    assert p.disturbance.friction == Friction.COULOMB and p.disturbance.axial
    u = Input((2.0, -1.0, 1.5), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    x = State(0.4, 0.4, 0.1, 0.7, 1.5, -0.7, *([0.0] * 9))
    x = _drive(p, x, [u] * 200)[-1]              # 2 s: 250 time constants (8 ms)
    x0, x1 = x, _drive(p, x, [u] * 300)[-1]     # then 3 s of steady drive
    g0 = _closed_form_rates(x0, u, p, s.disturbance.fM_max, s.disturbance.slip_velocity)
    g1 = _closed_form_rates(x1, u, p, s.disturbance.fM_max, s.disturbance.slip_velocity)
    np.testing.assert_allclose(g1, g0, rtol=1e-12)   # steady: the same in the body frame
    psi0 = np.array([x0.wheel1, x0.wheel2, x0.wheel3])
    psi1 = np.array([x1.wheel1, x1.wheel2, x1.wheel3])
    n, ph, rr = slip.rollers, np.array(slip.phase), np.array(slip.radius)

    def travel(psi):
        return rr * (psi + ripple / n * np.sin(n * psi + ph))
    # RK4's own error on the turning robot: 3e-8 relative (h = 2.5 ms).
    np.testing.assert_allclose(travel(psi1) - travel(psi0), g0 * 3.0, rtol=1e-6)
    # The slip shows: Eq. 6 alone (v / r over the 3 s) is far off.
    a = 2.0 * np.pi * np.arange(3) / 3.0 + x0.Phi_C
    v = -np.sin(a) * x0.dX_C + np.cos(a) * x0.dY_C + p.robot.L * x0.dPhi_C
    assert np.all(np.abs((psi1 - psi0) - v * 3.0 / r) > 1e-3 * np.abs(v * 3.0 / r))


# --------------------------------------------------------------------------- drift


#: The drift of examples/realistic_slip.toml's odometry over 30 s, mm, 5 seeds: the largest
#: distance the dead reckoning of the true wheel angles reaches from the true platform
#: position (docs/model.md, "Wheel slip", measured 0.84 mean, 0.64-1.01). The test allows
#: 40 % either way, so that a retuned `realistic` loop does not fail it while a model ten
#: times too weak or too strong does.
DRIFT_30S_MM = {"mean": 0.84, "min": 0.64, "max": 1.01}


def _rotated(xy, angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]], axis=1)


def test_odometry_drift_over_seeds_has_the_stated_size():
    drift, heading = [], []
    for seed in range(5):
        tr = odometry.track(sc.load(EXAMPLE, [f"seed={seed}"]), 30.0)
        assert tr.status == "completed"
        pos, head = tr.drift("dead_reckoned")
        drift.append(pos.max() * 1e3)
        heading.append(np.degrees(np.abs(head).max()))
        # The controller's odometry is that dead reckoning, up to the encoders' counts
        # (0.04 mrad) and turned by its start heading's error (a placement error,
        # omms.sensors.calibration): it integrates the same wheel turns.
        delta = tr.estimate[0, 2] - tr.true[0, 2]
        moved = _rotated(tr.dead_reckoned[:, :2] - tr.dead_reckoned[0, :2], delta)
        assert np.max(np.abs(tr.estimate[:, :2] - tr.estimate[0, :2] - moved)) < 2e-5
        np.testing.assert_allclose(tr.estimate[:, 2] - delta, tr.dead_reckoned[:, 2],
                                   atol=1e-4)
    drift = np.array(drift)
    assert drift.mean() == pytest.approx(DRIFT_30S_MM["mean"], rel=0.4)
    assert DRIFT_30S_MM["min"] * 0.6 < drift.min() and drift.max() < DRIFT_30S_MM["max"] * 1.4
    assert 0.02 < np.mean(heading) < 0.2          # deg
    # Without slip the same loop's wheels roll as Eq. 6: the dead reckoning stays within
    # micrometres of the truth.
    tr = odometry.track(sc.load("realistic"), 30.0)
    assert tr.drift("dead_reckoned")[0].max() < 1e-5


# --------------------------------------------------------------------------- seeds


def test_the_same_seed_gives_the_same_wheels_and_run():
    a, b = sc.load(EXAMPLE, ["seed=4"]), sc.load(EXAMPLE, ["seed=4"])
    assert wheels.record(a) == wheels.record(b)
    ra, rb = omms.simulate(a, duration=3.0), omms.simulate(b, duration=3.0)
    assert np.array_equal(ra.data, rb.data, equal_nan=True)
    other = wheels.record(sc.load(EXAMPLE, ["seed=5"]))
    assert other.radius != wheels.record(a).radius and other.axial != wheels.record(a).axial
    # One magnitude does not change another's draw.
    c = wheels.record(sc.load(EXAMPLE, ["seed=4", "robot.wheels.axial_creep_sd=0.004"]))
    assert c.radius == wheels.record(a).radius and c.phase == wheels.record(a).phase
    np.testing.assert_allclose(c.axial, 2.0 * np.array(wheels.record(a).axial), rtol=1e-15)


def test_the_draws_have_their_stated_spread():
    spec = wheels.WheelSpec(radius_error=0.001, radius_error_sd=0.002, axial_creep_sd=0.005)
    d = [wheels.draw(spec, 0.04, seed) for seed in range(400)]
    rel = np.array([x.radius for x in d]).ravel() / 0.04 - 1.0
    assert rel.mean() == pytest.approx(0.001, abs=3e-4)
    assert rel.std() == pytest.approx(0.002, rel=0.1)
    assert np.array([x.axial for x in d]).std() == pytest.approx(0.005, rel=0.1)
    ph = np.array([x.phase for x in d]).ravel()
    assert ph.min() >= 0.0 and ph.max() < 2.0 * math.pi


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("sets, field", [
    (["robot.wheels.creep=2"], "robot.wheels.creep"),
    (["robot.wheels.radius_error=-0.5"], "robot.wheels.radius_error"),
    (["robot.wheels.rollers=0"], "robot.wheels.rollers"),
    (["robot.wheels.creep=0.05", "robot.arm.g=0"], "robot.wheels.creep"),
    (["robot.wheels.creep=0.05", "plant=\"mujoco\""], "robot.wheels"),
])
def test_bad_values_name_their_field(sets, field, capsys, tmp_path):
    with pytest.raises(ConfigError) as exc:
        sc.load("realistic", sets)
    assert exc.value.path == field
    args = ["run", "realistic", "--out", str(tmp_path), "--quiet"]
    for item in sets:
        args += ["--set", item]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"omms: error: {field}: ")


def test_the_scenario_round_trips_with_its_wheels():
    s = sc.load(EXAMPLE)
    assert s.robot.wheels.on and s.name == "realistic_slip"
    assert sc.loads(sc.dumps(s)) == s
    assert "[robot.wheels]" in sc.dumps(s)
