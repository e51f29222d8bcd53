"""The tuple forms of the compiled hot path against the layouts they stand for."""
import numpy as np

from omms import plant, scenario as sc


def test_tuple_converters_list_every_entry():
    """Oracle: the name tuples; compiled code cannot build a tuple in a loop, so the
    converters list the entries one by one and must follow the layouts."""
    for names, conv in ((plant.PARAM_NAMES, plant.params_t), (plant.STATE_NAMES, plant.state_t),
                        (plant.INPUT_NAMES, plant.input_t)):
        a = np.arange(len(names), dtype=float) + 0.5
        assert conv(a) == tuple(a)


def test_rk4_on_tuples_equals_rk4_step():
    """Oracle: plant.rk4_step (arrays) and rk4_t (tuples) give the same bits."""
    rng = np.random.default_rng(3)
    x = rng.normal(size=plant.NX) * 0.1
    u = rng.normal(size=12)
    s = sc.load("paper")
    p = plant.pack_params(s.robot, s.disturbance)
    a = plant.rk4_step(0.3, x, u, p, 0.0025, 4)
    b = plant.rk4_t(0.3, plant.state_t(x), plant.input_t(u), plant.params_t(p), 0.0025, 4)
    assert tuple(a) == b
