"""TuneSpec (omms.tune.spec): a study described, checked whole when it is made; tune(spec)."""
import dataclasses
import pathlib
import sys

import pytest

from omms import scenario as sc
from omms.config import ConfigError
from omms.tune import Objective, TuneProgress, TuneSpec

SCEN = "realistic_ideal_sensors"
Q = "controller.gains.Q=loguniform(10,100)"


@pytest.fixture(scope="module")
def base():
    return sc.load(SCEN)


def _spec(scen, tmp_path, **over):
    fields = {"base": scen, "trials": 2, "out_dir": str(tmp_path / "study"), "vary": (Q,)}
    return TuneSpec(**(fields | over))


def test_a_valid_spec_is_filled_in_and_frozen(base, tmp_path):
    spec = _spec(base, tmp_path, vary=Q, seeds=2, duration=0,
                 out_dir=pathlib.Path(tmp_path / "s"))
    assert spec.vary == (Q,)                         # one string is one item
    assert [p.name for p in spec.space] == ["controller.gains.Q"]
    assert spec.holdout == 5                         # max(2 K, 5)
    assert spec.duration is None                     # 0: the scenario's own
    assert spec.out_dir == str(tmp_path / "s")
    assert spec.tuning_seeds == [base.seed, base.seed + 1]
    assert spec.holdout_seeds == list(range(base.seed + 2, base.seed + 7))
    assert _spec(base, tmp_path, seeds=4).holdout == 8
    assert _spec(base, tmp_path, holdout=0).holdout_seeds == []
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.trials = 3
    with pytest.raises(TypeError):                   # keyword-only
        TuneSpec(base, 2, str(tmp_path), (Q,))


def test_a_spec_needs_no_optuna(base, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "optuna", None)
    assert _spec(base, tmp_path).trials == 2


@pytest.mark.parametrize("over, field, reason", [
    ({"trials": 0}, "--trials", "must be >= 1 (got 0)"),
    ({"trials": "3"}, "--trials", "must be a whole number >= 1 (got '3')"),
    ({"trials": True}, "--trials", "whole number"),
    ({"trials": 2.5}, "--trials", "whole number"),
    ({"seeds": 0}, "--seeds", "must be >= 1"),
    ({"holdout": -1}, "--holdout", "must be >= 0 (got -1)"),
    ({"workers": 0}, "--workers", "must be >= 1"),
    ({"workers": 1.5}, "--workers", "whole number"),
    ({"duration": float("nan")}, "--duration", "finite time"),
    ({"duration": -1.0}, "--duration", "finite time >= 0"),
    ({"duration": "long"}, "--duration", "must be a number"),
    ({"duration": 5.0}, "--duration", "before the objective's window"),
    ({"connect_timeout": 0}, "--connect-timeout", "> 0"),
    ({"connect_timeout": None}, "--connect-timeout", "must be a number"),
    ({"sampler": "grid"}, "--sampler", "tpe or cmaes"),
    ({"scheduler": 8786}, "--scheduler", "an address"),
    ({"prune": "yes"}, "--prune", "true or false"),
    ({"prune": True, "objective": Objective("quantile_ratio")}, "--prune", "worst_ratio only"),
    ({"objective": "worst_ratio"}, "--objective", "expected an omms.tune.Objective"),
    ({"objective": Objective(bounds=("theta1",))}, "--bounds", "MuJoCo twin"),
    ({"out_dir": 3.5}, "--out", "folder's path"),
    ({"base": "paper"}, "scenario", "expected a Scenario"),
    ({"vary": ()}, "--vary", "at least one"),
    ({"vary": (Q, 3)}, "--vary", "KEY=SPEC strings"),
    ({"vary": ("controller.gains.Q=uniform(5,5)",)}, "--vary controller.gains.Q", "a < b"),
    ({"vary": ("controller.gains.Q=values(1,2)",)}, "--vary controller.gains.Q",
     "nothing to search"),
    ({"vary": ("seed=uniform(1,2)",)}, "--vary seed", "--seeds"),
    ({"vary": ("controller.gains.nope=uniform(1,2)",)}, "controller.gains.nope", "unknown key"),
    ({"vary": ("controller.gains.Q=uniform(-5,10)",)}, "--vary controller.gains.Q", "refused"),
])
def test_a_bad_field_is_one_line_naming_it(base, tmp_path, over, field, reason):
    with pytest.raises(ConfigError) as info:
        _spec(base, tmp_path, **over)
    err = info.value
    assert err.path == field and str(err).startswith(f"{field}: "), str(err)
    assert reason in err.reason and "\n" not in str(err)
    assert not (tmp_path / "study").exists()


def test_the_chattering_weight_needs_actuator_limits(tmp_path):
    paper = sc.load("paper")
    with pytest.raises(ConfigError, match="^--chattering-weight: .*no actuator limits"):
        _spec(paper, tmp_path, duration=11.0)
    assert _spec(paper, tmp_path, duration=11.0,
                 objective=Objective(chattering_weight=0.0)).objective.chattering_weight == 0


def test_tune_of_a_spec_reports_typed_progress(base, tmp_path):
    pytest.importorskip("optuna")
    from omms.tune import tune
    seen = []
    spec = _spec(base, tmp_path, trials=2, seeds=1, holdout=0, workers=1, duration=2.0,
                 objective=Objective(transient=1.0))
    res = tune(spec, progress=seen.append, notify=lambda m: None)
    assert [type(p) for p in seen] == [TuneProgress, TuneProgress]
    assert [(p.done, p.total) for p in seen] == [(1, 2), (2, 2)]
    assert seen[-1].best == res.best_value and seen[-1].best_trial == res.best_trial
    assert res.trials_run == 2 and res.validation is None
    with pytest.raises(TypeError):
        tune(spec, 3)                                # the study is the spec, whole
