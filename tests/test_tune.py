"""omms tune: a small study end to end, resume after a kill, Dask, and one-line errors."""
import contextlib
import csv
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

optuna = pytest.importorskip("optuna")

from omms.cli import main  # noqa: E402

SCEN = "realistic_ideal_sensors"
# Short runs: the objective's window starts at 1 s (--transient) of 2 s runs.
SMALL = ["--duration", "2", "--transient", "1",
         "--vary", "controller.gains.Q=loguniform(10,100)",
         "--vary", "controller.gains.K[0]=uniform(2,6)"]
ENV = {**os.environ, "MPLBACKEND": "Agg"}


def _tune(args, capsys=None):
    code = main(["tune", SCEN, *args])
    return code, (capsys.readouterr() if capsys else None)


def _trials(out):
    study = optuna.load_study(study_name=SCEN, storage=f"sqlite:///{out}/study.db")
    return study.get_trials(deepcopy=False)


def test_small_study_end_to_end(tmp_path, capsys):
    out = tmp_path / "study"
    code, cap = _tune(["--trials", "3", "--seeds", "2", "--workers", "2", "--out", str(out),
                       *SMALL], capsys)
    assert code == 0, cap.err
    assert cap.out.strip() == str(out / "best.toml")
    for f in ("best.toml", "study.db", "trials.csv", "tune.toml", "validation.json",
              "validation.md", "summary.json", "figures/history.png"):
        assert (out / f).is_file(), f
    # Fewer than 5 complete trials: the importance plot is skipped, and it says so.
    assert not (out / "figures/importance.png").exists()
    assert "importance: skipped" in cap.err
    assert "trial 3/3" in cap.err and "runs/s" in cap.err        # the progress line
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert [r["number"] for r in rows] == ["0", "1", "2"]
    assert all(r["state"] == "COMPLETE" for r in rows)
    assert all(10 <= float(r["controller.gains.Q"]) <= 100 for r in rows)
    assert all(2 <= float(r["controller.gains.K[0]"]) <= 6 for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    best = min(rows, key=lambda r: float(r["objective"]))
    assert summary["best"]["trial"] == int(best["number"])
    assert summary["best"]["value"] == pytest.approx(float(best["objective"]))
    # The objective is the worst ratio plus the stated penalties (saturation, chattering).
    ratio = max(float(best[f"e{i}_ratio"]) for i in range(1, 7))
    penalty = 0.5 * float(best["saturation"]) + 0.05 * float(best["chattering"])
    assert ratio < float(best["objective"]) <= ratio + penalty + 1e-12
    # Held-out validation: the default H = max(2K, 5) = 5 seeds after the two tuning ones.
    val = json.loads((out / "validation.json").read_text())
    assert val["trial"] == summary["best"]["trial"]
    assert val["holdout"]["seeds"] == [2, 3, 4, 5, 6]
    assert val["tuning"]["seeds"] == [0, 1]
    assert set(val["bounds_held"]) == {"e1", "e2", "e3", "e4", "e5", "e6"}
    assert val["holdout"]["failed_runs"] == 0 and val["holdout"]["objective"] < 1e3
    assert "held-out seeds 2..6" in (out / "validation.md").read_text()
    assert "held out (seeds 2..6)" in cap.err and "(untuned " in cap.err
    # Before and after: the scenario's own gains on the same held-out seeds.
    un = val["untuned_holdout"]
    assert un["seeds"] == [2, 3, 4, 5, 6] and un["failed_runs"] == 0
    assert set(un["ratios"]) == set(val["holdout"]["ratios"])
    assert un["ratios"] != val["holdout"]["ratios"]         # other gains, other errors
    # best.toml carries the best gains and runs with omms run.
    import tomllib
    best_toml = tomllib.loads((out / "best.toml").read_text())
    gains = best_toml["controller"]["gains"]
    assert gains["Q"] == [pytest.approx(float(best["controller.gains.Q"]))] * 3
    assert gains["K"][0] == pytest.approx(float(best["controller.gains.K[0]"]))
    assert best_toml["name"] == f"{SCEN}_tuned"
    run = subprocess.run([sys.executable, "-m", "omms.cli", "run", str(out / "best.toml"),
                          "--duration", "1", "--no-figures", "--quiet",
                          "--out", str(tmp_path / "run")], env=ENV, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    # A finished study rerun runs no trial (and reuses its validation).
    code, cap = _tune(["--trials", "3", "--seeds", "2", "--workers", "2", "--out", str(out),
                       *SMALL], capsys)
    assert code == 0
    assert "none to run" in cap.err and "already" in cap.err
    assert json.loads((out / "summary.json").read_text())["trials"]["run_now"] == 0
    assert len(_trials(out)) == 3
    # Another study into the same folder is refused in one line.
    code, cap = _tune(["--trials", "3", "--seeds", "3", "--out", str(out), *SMALL], capsys)
    assert code == 2 and "holds a different study" in cap.err and "seeds" in cap.err


def test_resume_after_kill(tmp_path):
    out = tmp_path / "study"
    n = 5
    cmd = [sys.executable, "-m", "omms.cli", "tune", SCEN, "--trials", str(n), "--seeds", "2",
           "--workers", "1", "--holdout", "0", "--quiet", "--out", str(out), "--duration", "20",
           "--transient", "1", "--vary", "controller.gains.Q=loguniform(10,100)"]
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        done = running = []
        # Kill it once a trial has completed and the next one is running (its two 20 s
        # runs take a second or more: the polls, 0.1 s apart, see it).
        # The table read straight with sqlite3: optuna's load_study is too slow a poll.
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            if (out / "study.db").exists():
                try:
                    with contextlib.closing(sqlite3.connect(out / "study.db")) as db:
                        states = [s for (s,) in db.execute("SELECT state FROM trials")]
                except sqlite3.Error:  # the database is still being created
                    continue
                done = [s for s in states if s == "COMPLETE"]
                running = [s for s in states if s == "RUNNING"]
                if done and running:
                    break
        assert done and running, "no trial completed and another started before the deadline"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    before = {t.number: (t.state.name, t.value) for t in _trials(out)}
    assert 1 <= len(before) < n
    res = subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    after = _trials(out)
    assert len(after) == n
    assert [t.number for t in after] == list(range(n))
    assert all(t.state.name in ("COMPLETE", "FAIL") for t in after)
    # No trial lost: every complete one before the kill is still there, unchanged, and
    # the one the kill left running is marked FAIL (it counts toward the total).
    for t in after:
        if t.number in before and before[t.number][0] == "COMPLETE":
            assert (t.state.name, t.value) == before[t.number]
        elif t.number in before:
            assert t.state.name == "FAIL"
    assert "RUNNING" in {s for s, _ in before.values()}
    assert "left running by a killed process marked FAIL" in res.stderr
    assert sum(t.state.name == "FAIL" for t in after) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"]["run_now"] == n - len(before)
    assert not (out / "validation.json").exists()        # --holdout 0


def test_two_processes_share_one_study(tmp_path):
    """Two tuners on one study run its trials between them: the total is --trials."""
    out = tmp_path / "study"
    cmd = [sys.executable, "-m", "omms.cli", "tune", SCEN, "--trials", "1", "--seeds", "1",
           "--workers", "1", "--holdout", "2", "--quiet", "--out", str(out), "--duration", "3",
           "--transient", "1", "--vary", "controller.gains.Q=loguniform(10,100)"]
    assert subprocess.run(cmd, env=ENV, capture_output=True, timeout=120).returncode == 0
    cmd[cmd.index("--trials") + 1] = "8"
    procs = [subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], "\n---\n".join(errs)
    ran = [int(e.split(" trials run now")[0].rsplit(" ", 1)[1]) for e in errs]
    # Counting and asking are one step under the study's claim lock: together they run
    # the 7 missing trials, none lost, none twice (CI once saw 8 before the lock).
    assert sum(ran) == 7, errs
    trials = _trials(out)
    assert [t.number for t in trials] == list(range(1 + sum(ran)))
    assert all(t.state.name == "COMPLETE" for t in trials)
    assert 2 <= len({t.user_attrs["owner"] for t in trials}) <= 3
    assert len(list(csv.DictReader(open(out / "trials.csv")))) == len(trials)


def test_dask_cluster_same_study(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    args = ["--trials", "2", "--seeds", "2", "--holdout", "0", "--quiet", *SMALL]
    code, cap = _tune([*args, "--workers", "1", "--out", str(tmp_path / "local")], capsys)
    assert code == 0, cap.err
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        code, cap = _tune([*args, "--scheduler", cluster.scheduler_address,
                           "--out", str(tmp_path / "dask")], capsys)
    assert code == 0, cap.err
    assert "Dask scheduler" in cap.err
    local = [(t.params, t.value) for t in _trials(tmp_path / "local")]
    remote = [(t.params, t.value) for t in _trials(tmp_path / "dask")]
    # The same sampler seed asks the same gains; the same runs give the same objective.
    assert remote == local
    assert (tmp_path / "dask" / "best.toml").is_file()


@pytest.mark.parametrize("args, field, reason", [
    (["--vary", "controller.gains.Q=uniform(5,1)"], "--vary controller.gains.Q", "a < b"),
    (["--vary", "controller.gains.Q=uniform(5,5)"], "--vary controller.gains.Q", "a < b"),
    (["--vary", "controller.gains.Q=loguniform(0,10)"], "--vary controller.gains.Q", "a > 0"),
    (["--vary", "controller.gains.Q=loguniform(-1,10)"], "--vary controller.gains.Q", "a > 0"),
    (["--vary", "controller.gains.Q=40"], "--vary controller.gains.Q", "nothing to search"),
    (["--vary", "controller.gains.Q=values(20,40)"], "--vary controller.gains.Q",
     "nothing to search"),
    (["--vary", "controller.gains.Q=normal(40,5)"], "--vary controller.gains.Q",
     "nothing to search"),
    (["--vary", "seed=values(1,2,3)"], "--vary seed", "--seeds"),
    (["--vary", "controller.gains.nope=uniform(1,2)"], "controller.gains.nope", "unknown key"),
    (["--vary", "controller.gains.Q=uniform(-5,10)"], "--vary controller.gains.Q", "refused"),
    ([], "--vary", "at least one"),
    (["--vary", "controller.gains.Q=uniform(1,2)", "--objective", "best"], "--objective",
     "worst_ratio, quantile_ratio"),
    (["--vary", "controller.gains.Q=uniform(1,2)", "--sampler", "grid"], "--sampler",
     "tpe or cmaes"),
    (["--vary", "controller.gains.Q=uniform(1,2)", "--seeds", "0"], "--seeds", ">= 1"),
    (["--vary", "controller.gains.Q=uniform(1,2)", "--duration", "5", "--transient", "10"],
     "--duration", "before the objective's window"),
    (["--vary", "controller.gains.Q=uniform(1,2)", "--chattering-weight", "-1"],
     "--chattering-weight", ">= 0"),
    (["--vary", "controller.gains.Q=uniform(1,2)", "--bounds", "e3,e7"], "--bounds",
     "some of e1, e2"),
    (["--vary", "controller.gains.Q=uniform(1,2)", "--bounds", ","], "--bounds", "got none"),
    (["--vary", "controller.gains.Q=uniform(1,2)", "--bounds", "e1,theta2"], "--bounds",
     "for a scenario on the MuJoCo twin"),
    (["--vary", "controller.gains.Q=uniform(1,2)", "--prune", "--objective",
      "quantile_ratio"], "--prune", "worst_ratio only"),
])
def test_bad_inputs_one_line(tmp_path, capsys, args, field, reason):
    out = tmp_path / "study"
    code = main(["tune", SCEN, "--trials", "2", "--out", str(out), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"omms: error: {field}: ") and err.count("\n") == 1, err
    assert reason in err and "Traceback" not in err
    assert not out.exists()                 # refused before anything is written


def test_without_optuna_one_line(tmp_path):
    code = ("import sys; sys.modules['optuna'] = None; from omms.cli import main; "
            f"sys.exit(main(['tune', '{SCEN}', '--trials', '1', '--vary', "
            f"'controller.gains.Q=uniform(1,2)', '--out', r'{tmp_path / 's'}']))")
    res = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr == ("omms: error: tune: needs optuna: pip install -e '.[tune]' in the "
                          "omms folder, or pip install 'optuna>=3.5' 'cmaes>=0.10'\n")


def test_batch_draws_loguniform():
    """loguniform(a, b) is batch's too: draws within [a, b), spread evenly in log."""
    import numpy as np
    from omms import batch
    from omms import scenario as sc
    runs = batch.expand(sc.load("paper"), 400, ["controller.gains.Q=loguniform(1,1000)"])
    q = np.array([d["controller.gains.Q"] for _, _, d in runs])
    assert q.min() >= 1 and q.max() < 1000
    # A third of the draws in each decade (uniform would put 90 % in the last one).
    counts = np.histogram(np.log10(q), bins=[0, 1, 2, 3])[0]
    assert all(90 <= c <= 180 for c in counts), counts
    with pytest.raises(batch.ConfigError, match="needs a > 0"):
        batch.parse_vary("controller.gains.Q=loguniform(0,10)")


def test_objective_definitions():
    """J per run and the two aggregates, as docs/tuning.md states them."""
    from omms.tune import FAILURE, Objective, aggregate, run_value
    row = {"status": "completed", "e1_ratio": 0.5, "e2_ratio": 1.2, "e3_ratio": 0.1,
           "e4_ratio": 0.9, "e5_ratio": 0.3, "e6_ratio": 0.2, "saturation": 0.1,
           "chattering": 2.0}
    ob = Objective(saturation_weight=0.5, chattering_weight=0.05)
    assert run_value(row, ob) == pytest.approx(1.2 + 0.05 + 0.1)
    assert run_value({**row, "status": "stopped at t = 3.2 s: lost tracking"}, ob) == FAILURE
    assert run_value({**row, "e4_ratio": float("nan")}, ob) == FAILURE
    assert run_value({**row, "e1_ratio": 5e3}, ob) == FAILURE          # clipped
    # --bounds: the worst of the named ones only (e2's 1.2 left out: e4's 0.9 counts);
    # a non-finite error elsewhere still fails the run.
    ob4 = Objective(saturation_weight=0.5, chattering_weight=0.05, bounds=("e4", "e3"))
    assert ob4.bounds == ("e3", "e4")
    assert run_value(row, ob4) == pytest.approx(0.9 + 0.05 + 0.1)
    assert run_value({**row, "e1_ratio": float("nan")}, ob4) == FAILURE
    # A penalty of weight 0 is left out: an undefined chattering index (no actuator
    # limits) does not fail the run then, and does with a weight.
    nan_chat = {**row, "chattering": float("nan")}
    assert run_value(nan_chat, Objective(chattering_weight=0.0)) == pytest.approx(1.2 + 0.05)
    assert run_value(nan_chat, Objective()) == FAILURE

    vals = [1.0, 2.0, 3.0, 4.0, 5.0]
    assert aggregate(vals, Objective("worst_ratio")) == 5.0
    assert aggregate(vals, Objective("quantile_ratio")) == pytest.approx(4.2)
    assert aggregate([*vals, FAILURE], Objective("quantile_ratio")) == FAILURE


def test_a_scenario_without_actuator_limits_tunes_without_the_chattering_penalty(tmp_path,
                                                                                 capsys):
    """``paper`` has no actuator limits (0): its chattering index is undefined, so the
    default weight is refused in one line, and weight 0 tunes it (found by the HTML
    page's tests: every trial of ``paper`` scored 1000)."""
    args = ["tune", "paper", "--trials", "1", "--seeds", "1", "--holdout", "0",
            "--duration", "11", "--transient", "10", "--workers", "1", "--quiet",
            "--vary", "controller.gains.Q=loguniform(10,100)"]
    code = main([*args, "--out", str(tmp_path / "a")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("omms: error: --chattering-weight: ")
    assert "no actuator limits" in err and err.count("\n") == 1
    code = main([*args, "--chattering-weight", "0", "--out", str(tmp_path / "b")])
    assert code == 0, capsys.readouterr().err
    rows = list(csv.DictReader(open(tmp_path / "b" / "trials.csv")))
    assert rows[0]["state"] == "COMPLETE" and float(rows[0]["objective"]) < 1e3


def test_joint_angle_bounds_on_the_twin_against_the_analytic_plant():
    """On the twin a run's row carries Section 5.2's other three bounds: max |theta_i -
    theta_i,sim| after the transient, theta_i,sim from the same scenario and seed on the
    analytic plant; on the analytic plant (where the run is the simulation) it does not."""
    import dataclasses

    import numpy as np
    pytest.importorskip("mujoco")
    import omms
    from omms import scenario as sc
    from omms.tune import FAILURE, Objective, run_metrics, run_value
    twin = sc.load("experiment_realistic")
    row = run_metrics(twin, 0, {}, 3.0, transient=1.0)
    assert row["status"] == "completed"
    a = omms.simulate(twin, duration=3.0)
    b = omms.simulate(dataclasses.replace(twin, plant="analytic"), duration=3.0)
    late = a.t >= 1.0
    for i, bound_deg in zip((1, 2, 3), (2.1, 1.7, 1.8)):
        want = float(np.max(np.abs(a[f"theta{i}"] - b[f"theta{i}"])[late]))
        assert want > 0                       # the twin is not the analytic plant
        assert row[f"theta{i}_max"] == pytest.approx(want, rel=1e-9)
        assert row[f"theta{i}_ratio"] == pytest.approx(want / np.radians(bound_deg), rel=1e-9)
    # --bounds with a joint angle judges it; on the analytic plant a row has none.
    ob = Objective(bounds=("theta2",), saturation_weight=0.0, chattering_weight=0.0)
    assert run_value(row, ob) == pytest.approx(row["theta2_ratio"])
    flat = run_metrics(sc.load("realistic_ideal_sensors"), 1, {}, 3.0, transient=1.0)
    assert not any(k.startswith("theta") for k in flat)
    assert run_value(flat, ob) == FAILURE


def test_a_study_on_the_twin_validates_all_nine_bounds(tmp_path, capsys):
    """--bounds with the joint angles on the twin: the trials table, validation.json and
    validation.md carry all nine of Section 5.2's bounds."""
    pytest.importorskip("mujoco")
    out = tmp_path / "twin"
    nine = "e1,e2,e3,e4,e5,e6,theta1,theta2,theta3"
    code = main(["tune", "experiment_realistic", "--trials", "1", "--seeds", "1",
                 "--holdout", "1", "--duration", "3", "--transient", "1", "--workers", "1",
                 "--vary", "controller.gains.Q=loguniform(10,100)", "--bounds", nine,
                 "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    val = json.loads((out / "validation.json").read_text())
    assert set(val["bounds_held"]) == set(nine.split(","))
    for part in ("tuning", "holdout", "untuned_holdout"):
        assert all(val[part]["ratios"][f"theta{i}"] > 0 for i in (1, 2, 3)), part
    md = (out / "validation.md").read_text()
    assert "| worst theta3 / bound |" in md and "analytic plant on the same seed" in md
    row = next(csv.DictReader(open(out / "trials.csv")))
    assert float(row["theta1_ratio"]) == pytest.approx(val["tuning"]["ratios"]["theta1"])


def test_a_run_stops_where_a_ratio_passes_the_threshold():
    """simulate's ``stop`` with the pruning rule: the run ends at the first row after the
    transient where a bound's ratio passes the threshold, the same numbers up to there."""
    import numpy as np
    import omms
    from omms import scenario as sc
    from omms.tune import BOUNDS, StopAbove, run_metrics
    s = sc.load("realistic_ideal_sensors")
    full = omms.simulate(s, duration=3.0)
    ratio = np.max([np.abs(full[name]) / (b / k) for name, b, k, _u in BOUNDS], axis=0)
    late = full.t >= 1.0
    thr = 0.5 * float(ratio[late].max())
    want = int(np.flatnonzero(late & (ratio > thr))[0])
    rule = StopAbove(thr, ("e1", "e2", "e3", "e4", "e5", "e6"), 1.0)
    cut = omms.simulate(s, duration=3.0, stop=rule)
    assert cut.status.startswith(f"stopped at t = {full.t[want]:.3f} s: pruned")
    assert len(cut.t) == want + 1
    assert np.array_equal(cut.data, full.data[:want + 1])
    assert rule.ratio == pytest.approx(float(ratio[want]), rel=1e-12)
    row = run_metrics(s, 0, {}, 3.0, transient=1.0, stop_above=thr,
                      bounds=("e1", "e2", "e3", "e4", "e5", "e6"))
    assert row["pruned"] and row["lower_bound"] == rule.ratio
    # A threshold above every ratio never stops it.
    assert omms.simulate(s, duration=3.0, stop=StopAbove(1e9, ("e1",), 1.0)).status \
        == full.status


def test_pruning_is_exact_for_the_worst_ratio(tmp_path, capsys):
    """--prune: every PRUNED trial, rerun on all its seeds without a stop, is worse than
    its lower bound says and than the best trial; the best is a complete trial."""
    import dataclasses

    from omms import scenario as sc
    from omms.tune import Objective, aggregate, parse_space, run_metrics, run_value, scenario_of
    out = tmp_path / "pruned"
    code, cap = _tune(["--trials", "8", "--seeds", "2", "--workers", "1", "--holdout", "0",
                       "--prune", "--out", str(out), *SMALL], capsys)
    assert code == 0, cap.err
    assert "pruned" in cap.err                           # the progress line counts them
    trials = _trials(out)
    TS = optuna.trial.TrialState
    pruned = [t for t in trials if t.state == TS.PRUNED]
    done = [t for t in trials if t.state == TS.COMPLETE]
    assert pruned and done and len(pruned) + len(done) == 8
    best = min(t.value for t in done)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["best"]["value"] == best
    assert summary["pruning"]["prune"] and summary["pruning"]["pruned_now"] == len(pruned)
    base = sc.load(SCEN)
    space = parse_space(SMALL[4:][1::2])
    ob = Objective(transient=1.0)
    for t in pruned:
        lb = t.user_attrs["lower_bound"]
        assert lb > best and t.intermediate_values[max(t.intermediate_values)] == lb
        scen = scenario_of(base, space, t.params)
        full = aggregate([run_value(run_metrics(dataclasses.replace(scen, seed=j), 0, {},
                                                2.0, transient=1.0), ob) for j in (0, 1)], ob)
        assert full >= lb > best
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert {r["state"] for r in rows} == {"COMPLETE", "PRUNED"}
    assert all((r["lower_bound"] != "") == (r["state"] == "PRUNED") for r in rows)
