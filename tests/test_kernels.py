"""The plant's RK4 kernel (omms.kernels.plant.rk4): its order of accuracy, and the compiled
kernel against the same source run as plain Python."""
import math

import numpy as np
import pytest

import omms
from omms import engine
from omms.sim import pack
from omms.kernels import plant
from omms.kernels.records import Friction, Input, Plant, State


def _plant(scenario, friction=True):
    return Plant(pack.robot_record(scenario.robot),
                 pack.disturbance_record(scenario.disturbance, friction=friction))


def _random_state(rng):
    return State(*(rng.uniform(-1.0, 1.0, 15) * np.array([0.5, 0.5, math.pi, 2, 2, 2,
                                                           0.2, 0.2, 0.5, 1, 1, 1, 5, 5, 5])))


def _random_input(rng):
    return Input(tuple(rng.uniform(-24.0, 24.0, 3)), tuple(rng.uniform(-0.5, 0.5, 3)),
                 tuple(rng.standard_normal(3)), tuple(rng.standard_normal(3)))


@pytest.mark.parametrize("name, sets", [
    ("paper", []),
    ("paper", ["robot.coupled=true"]),
    ("paper_printed", []),
], ids=["paper", "coupled", "printed"])
def test_compiled_rk4_equals_plain_python(name, sets):
    """Oracle: the kernel's source run as plain Python; the compiled kernel (numba) must give
    the same State, for random states and inputs and every friction model of Eq. 14."""
    rk4_compiled = engine.get("compiled").plant.rk4
    s = omms.load(name, sets)
    base = _plant(s)
    rng = np.random.default_rng(3)
    for code in Friction:
        p = base._replace(disturbance=base.disturbance._replace(friction=int(code)))
        for _ in range(4):
            t, x, u = rng.uniform(0.0, 20.0), _random_state(rng), _random_input(rng)
            a = plant.rk4(t, x, u, p, 0.0025, 4)
            b = rk4_compiled(t, x, u, p, 0.0025, 4)
            assert type(b) is State
            np.testing.assert_allclose(np.array(b), np.array(a), rtol=1e-12, atol=1e-12,
                                       err_msg=f"friction {code.name}")
            # and the step did something
            assert np.max(np.abs(np.array(a) - np.array(x))) > 1e-3


def _fine_rk4(t0, x0, u, p, T, n):
    """Classical RK4 written out here on arrays, with plant.rhs as f(t, x)."""
    def f(t, x):
        return np.array(plant.rhs(t, State(*x), u, p))
    x, h = np.array(x0, dtype=float), T / n
    for k in range(n):
        t = t0 + k * h
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_rk4_global_error_falls_as_h4():
    """Oracle: RK4 is fourth order; over 1 s of smooth motion (no friction, the arm disturbance
    of Section 5.1 at a small amplitude, so that the time argument matters) the global error
    against a 5120-step solution from an RK4 written here falls 16-fold per halving of h."""
    s = omms.load("paper")
    p = _plant(s, friction=False)
    p = p._replace(disturbance=p.disturbance._replace(tau_amplitude=(0.005, 0.003, 0.002)))
    x0 = pack.initial_state(s)._replace(dX_C=0.05, dY_C=-0.03, dPhi_C=0.2, dtheta1=0.3,
                                        dtheta2=-0.4, dtheta3=0.5)
    u = Input((6.0, -4.0, 2.0), (0.004, -0.002, 0.001), (0.0,) * 3, (0.0,) * 3)
    t0, T = 0.7, 1.0
    ref = _fine_rk4(t0, x0, u, p, T, 5120)
    assert np.max(np.abs(ref - np.array(x0))) > 0.5  # the motion is not trivial
    errors = []
    for n in (40, 80, 160, 320):
        errors.append(np.max(np.abs(np.array(plant.rk4(t0, x0, u, p, T / n, n)) - ref)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.2), f"observed orders {orders}"
