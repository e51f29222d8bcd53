"""The vary-spec language (omms.batch.vary) on its own: parsing, drawing, applying, expanding."""
import numpy as np
import pytest

from omms import scenario as sc
from omms.batch import vary
from omms.config import ConfigError


@pytest.fixture(scope="module")
def paper():
    return sc.load("paper")


@pytest.mark.parametrize("item, key, index, kind, args", [
    ("controller.gains.Q=uniform(1, 2)", "controller.gains.Q", None, "uniform", (1, 2)),
    ("controller.gains.K[2]=loguniform(0.1,10)", "controller.gains.K", 2, "loguniform",
     (0.1, 10)),
    ("robot.platform.m = normal(10, 0.5)", "robot.platform.m", None, "normal", (10, 0.5)),
    ("x=lognormal(0, 1)", "x", None, "lognormal", (0, 1)),
    ("disturbance.friction=choice(random, 'binary')", "disturbance.friction", None, "choice",
     ("random", "binary")),
    ("x=grid(0, 1, 3)", "x", None, "grid", (0, 1, 3)),
    ("x=values(1, true, 'a b', bare-word.v2,)", "x", None, "values",
     (1, True, "a b", "bare-word.v2")),
])
def test_parse_vary_reads_each_kind(item, key, index, kind, args):
    spec = vary.parse_vary(item)
    assert (spec.key, spec.index, spec.kind, spec.args) == (key, index, kind, args)
    assert spec.column == (key if index is None else f"{key}[{index}]")
    assert spec.fixed == (kind in vary.FIXED)
    assert vary.parse_vary(str(spec)) == spec        # str() is KEY=SPEC again


@pytest.mark.parametrize("item, where, reason", [
    ("nokey", "--vary", "expected KEY=SPEC"),
    ("=uniform(1, 2)", "--vary", "expected KEY=SPEC"),
    ("seed=values(1, 2)", "--vary seed", "cannot be varied"),
    ("x=gauss(1, 2)", "--vary x", "SPEC must be"),
    ("x=uniform(1)", "--vary x", "uniform takes 2 arguments, got 1"),
    ("x=choice()", "--vary x", "choice needs at least one value"),
    ("x=uniform(2, 1)", "--vary x", "uniform(a, b) needs a <= b"),
    ("x=loguniform(0, 1)", "--vary x", "loguniform(a, b) needs a > 0"),
    ("x=normal(0, -1)", "--vary x", "sigma >= 0"),
    ("x=grid(0, 1, 2.5)", "--vary x", "whole n >= 1"),
    ("x=uniform(true, 2)", "--vary x", "takes numbers"),
    ("x=values(None)", "--vary x", "numbers, strings or booleans"),
    ("x=values(1,,2)", "--vary x", "cannot read the arguments"),
    ("x=choice(two words)", "--vary x", "cannot read the arguments"),
])
def test_parse_vary_refuses_in_one_line_naming_the_item(item, where, reason):
    with pytest.raises(ConfigError) as info:
        vary.parse_vary(item)
    assert info.value.path == where and reason in info.value.reason
    assert "\n" not in str(info.value)


def test_a_constant_range_is_a_batch_s_but_not_a_search_s():
    assert vary.parse_vary("x=uniform(2, 2)").args == (2, 2)
    with pytest.raises(ConfigError, match=r"needs a < b \(got 2, 2\)"):
        vary.parse_vary("x=uniform(2, 2)", constant_range=False)
    with pytest.raises(ConfigError, match=r"uniform\(a, b\) needs a < b$"):
        vary.parse_vary("x=uniform(3, 2)", constant_range=False)


def test_parse_specs_keeps_specs_and_refuses_a_column_twice():
    given = vary.parse_vary("a.b=uniform(0, 1)")
    specs = vary.parse_specs([given, "a.b[1]=values(1)"])
    assert specs[0] is given and specs[1].column == "a.b[1]"
    with pytest.raises(ConfigError, match="given twice"):
        vary.parse_specs(["a.b=values(1)", "a.b = values(2)"])


def test_draws_are_from_the_documented_generator():
    """The value of KEY j in run i comes from default_rng([base seed, i, j])."""
    spec = vary.parse_vary("x=uniform(1, 2)")
    for seed, i, j in ((0, 0, 0), (7, 3, 1)):
        want = float(np.random.default_rng([seed, i, j]).uniform(1, 2))
        assert spec.draw(np.random.default_rng([seed, i, j])) == want
    lo = vary.parse_vary("x=loguniform(1, 1000)")
    rng = np.random.default_rng(0)
    draws = [lo.draw(rng) for _ in range(300)]
    assert 1 <= min(draws) and max(draws) < 1000
    ch = vary.parse_vary("x=choice(a, b, c)")
    assert {ch.draw(rng) for _ in range(100)} == {"a", "b", "c"}
    assert vary.parse_vary("x=grid(0, 1, 3)").fixed_values() == [0.0, 0.5, 1.0]


def test_override_gives_the_set_item(paper):
    def item(text, value):
        return vary.override(paper, vary.parse_vary(text), value)
    assert item("controller.gains.Q=uniform(1, 2)", 15) == "controller.gains.Q=[15, 15, 15]"
    k = list(paper.controller.gains.K)
    k[1] = 2.5
    assert item("controller.gains.K[1]=uniform(1, 2)", 2.5) == \
        f"controller.gains.K=[{', '.join(repr(float(v)) for v in k)}]"
    assert item("disturbance.friction=choice(a, b)", "binary") == \
        'disturbance.friction="binary"'
    assert item("robot.platform.m=uniform(1, 2)", np.float64(9.5)) == "robot.platform.m=9.5"
    for text, reason in (("controller.gains.nope=uniform(1, 2)", "unknown key"),
                         ("controller.gains.K[9]=uniform(1, 2)", "index out of range"),
                         ("robot.platform.m[0]=uniform(1, 2)", "is not a vector"),
                         ("path.segments=values(1)", "is a table")):
        with pytest.raises(ConfigError, match=reason):
            item(text, 1)


def test_expand_makes_variants_and_the_grid_is_a_product(paper):
    base = sc.load("paper", ["seed=5"])
    runs = vary.expand(base, 5, ["controller.gains.Q=grid(10, 20, 2)",
                                 "disturbance.friction=values(random, binary)",
                                 "controller.gains.K[0]=uniform(1.5, 2)"])
    assert all(isinstance(r, vary.Variant) for r in runs)
    assert [r.run for r in runs] == [0, 1, 2, 3, 4]
    assert [r.scenario.seed for r in runs] == [5, 6, 7, 8, 9]
    # grid x values: a Cartesian product enumerated in order, run i takes entry i mod 4.
    assert [(r.drawn["controller.gains.Q"], r.drawn["disturbance.friction"]) for r in runs] == \
        [(10.0, "random"), (10.0, "binary"), (20.0, "random"), (20.0, "binary"),
         (10.0, "random")]
    for r in runs:
        assert type(r.drawn["controller.gains.Q"]) is float      # not a numpy scalar
        assert r.scenario.controller.gains.Q == (r.drawn["controller.gains.Q"],) * 3
        assert r.scenario.disturbance.friction == r.drawn["disturbance.friction"]
        assert r.scenario.controller.gains.K[0] == r.drawn["controller.gains.K[0]"]
        assert r.scenario.controller.gains.K[1:] == base.controller.gains.K[1:]
    # The random draw of run i is that of the documented generator (KEY position 2).
    want = float(np.random.default_rng([5, 3, 2]).uniform(1.5, 2))
    assert runs[3].drawn["controller.gains.K[0]"] == want
    # Nothing varied: the base scenario, seeds apart.
    plain = vary.expand(paper, 2)
    assert [r.drawn for r in plain] == [{}, {}]
    assert plain[1].scenario == sc.load("paper", [f"seed={paper.seed + 1}"])


def test_expand_refuses_a_value_the_scenario_refuses(paper):
    with pytest.raises(ConfigError, match="robot.platform.m"):
        vary.expand(paper, 2, ["robot.platform.m=values(10, -1)"])
