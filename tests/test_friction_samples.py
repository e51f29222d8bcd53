"""The friction samples of omms.model.disturbance: their statistics against closed forms, and the
compiled Ornstein-Uhlenbeck recursion against the numpy one it replaced, bit for bit."""
import math

import numpy as np
import pytest

from omms import engine
from omms.model.disturbance import DisturbanceSpec, draw_friction_samples


def _numpy_recursion(xi, a, g):
    """The recursion as omms wrote it before the kernel (c29e7be): row by row in numpy."""
    out = np.empty_like(xi)
    out[0] = xi[0]
    for k in range(1, len(xi)):
        out[k] = a * out[k - 1] + g * xi[k]
    return out


@pytest.mark.parametrize("eng", ["compiled", "reference"])
def test_the_kernel_is_the_numpy_recursion_bit_for_bit(eng):
    xi = np.random.default_rng(11).standard_normal((5001, 6))
    a = math.exp(-0.01 / 0.5)
    g = math.sqrt(1.0 - a * a)
    f = engine.get(eng).plant.ou_filter
    got = f(xi, a, g, np.empty_like(xi))
    assert np.array_equal(got, _numpy_recursion(xi, a, g))


def test_slip_samples_have_unit_variance_and_the_stated_correlation():
    """An OU process of correlation time tau sampled every T: variance 1, lag-k
    correlation exp(-k T / tau). With tau = 0.05 s and T = 0.01 s over 200,000 samples
    the estimates' standard errors are about 0.01; the bounds are 5 of them."""
    spec = DisturbanceSpec(friction="slip", correlation_time=0.05)
    T = 0.01
    n = 200_000
    s = draw_friction_samples(spec, n, np.random.default_rng(3), T,
                              ou_filter=engine.get("compiled").plant.ou_filter)
    assert s.shape == (n, 6)
    for j in range(6):
        c = s[:, j]
        assert c.var() == pytest.approx(1.0, abs=0.05)
        for lag in (1, 5):
            r = np.corrcoef(c[:-lag], c[lag:])[0, 1]
            assert r == pytest.approx(math.exp(-lag * T / spec.correlation_time), abs=0.02)


def test_the_same_generator_gives_the_same_samples_on_both_engines():
    spec = DisturbanceSpec(friction="slip")
    a = draw_friction_samples(spec, 3000, np.random.default_rng(5), 0.01,
                              ou_filter=engine.get("compiled").plant.ou_filter)
    b = draw_friction_samples(spec, 3000, np.random.default_rng(5), 0.01)
    assert np.array_equal(a, b)
    assert b[0].tolist() == np.random.default_rng(5).standard_normal(6).tolist()


def test_random_and_binary_samples_stay_in_their_bounds():
    rng = np.random.default_rng(2)
    u = draw_friction_samples(DisturbanceSpec(friction="random"), 10_000, rng)
    assert u.min() >= -1.0 and u.max() <= 1.0 and abs(u.mean()) < 0.02
    b = draw_friction_samples(DisturbanceSpec(friction="binary"), 10_000, rng)
    assert set(np.unique(b)) == {-1.0, 1.0}
    z = draw_friction_samples(DisturbanceSpec(friction="coulomb"), 10, rng)
    assert not z.any()
