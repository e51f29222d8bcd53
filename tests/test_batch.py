"""Batch runs: variant expansion, equality with single runs, resumption, Dask; the integrity
of the folder (inputs checked first, failed runs as rows, damaged tables repaired, the lock).
"""
import csv
import math
import os
import time

import numpy as np
import pytest

import omms
from omms import analysis, batch, scenario as sc
from omms.config import ConfigError

DUR = 12.0  # past the 10 s transient, so that the after-transient metrics are compared
VARY = ["controller.gains.K[0]=uniform(1.5, 2.0)", "disturbance.friction=choice('binary', 'random')",
        "controller.gains.Q=grid(15, 25, 2)"]


def _strip(rows):
    """Rows without wall times, NaN made comparable."""
    def fix(v):
        return "nan" if isinstance(v, float) and np.isnan(v) else v
    return [{k: fix(v) for k, v in r.items() if k != "wall_time_s"} for r in rows]


def test_expand_is_deterministic_and_independent_of_batch_size():
    base = sc.load("paper", ["seed=10"])
    a = batch.expand(base, 5, VARY)
    b = batch.expand(base, 3, VARY)
    assert [x[2] for x in a[:3]] == [x[2] for x in b]
    assert [x[1].seed for x in a] == [10, 11, 12, 13, 14]
    assert [x[2]["controller.gains.Q"] for x in a] == [15.0, 25.0, 15.0, 25.0, 15.0]
    s0 = a[0][1]
    assert s0.controller.gains.K[0] == a[0][2]["controller.gains.K[0]"]
    assert s0.controller.gains.K[1:] == base.controller.gains.K[1:]
    assert s0.controller.gains.Q == (15.0, 15.0, 15.0)
    assert 1.5 <= s0.controller.gains.K[0] < 2.0


@pytest.mark.parametrize("item, msg", [
    ("controller.gains.K", "expected KEY=SPEC"),
    ("controller.gains.K=gauss(1,2)", "SPEC must be"),
    ("controller.gains.K=uniform(1)", "takes 2 arguments"),
    ("controller.gains.K=grid(1, 2, 0.5)", "whole n"),
    ("controller.gains.nope=uniform(1, 2)", "unknown key"),
    ("controller.gains.K[5]=uniform(1, 2)", "index out of range"),
    ("robot.platform.m=uniform(-2, -1)", "must be >= 0.01 kg"),
    ("controller.gains.K=normal(1, -1)", "sigma >= 0"),
    ("controller.gains.K=uniform('a', 'b')", "takes numbers"),
    ("controller.gains.K=grid(0, 1, 'a')", "takes numbers"),
    ("path.segments=values(1)", "is a table"),
])
def test_bad_vary_specs(item, msg):
    with pytest.raises(ConfigError, match=msg.replace("(", r"\(")):
        batch.expand(sc.load("paper"), 2, [item])


def test_batch_rows_equal_single_runs(tmp_path):
    base = sc.load("paper")
    rows = batch.run_batch(base, 3, str(tmp_path), VARY, workers=1, duration=DUR)
    assert [r["run"] for r in rows] == [0, 1, 2]
    for (i, scen, drawn), row in zip(batch.expand(base, 3, VARY), rows):
        res = omms.simulate(scen, duration=DUR)
        m = batch.flat_metrics(analysis.metrics(res))
        assert row["seed"] == scen.seed
        for key, val in drawn.items():
            assert row[key] == val
        for key in ("e1_max_after_transient", "e3_max", "u1_rms_after_transient",
                    "e4_rms_after_transient", "min_abs_detJ_m2", "fd1_max"):
            assert math.isfinite(m[key])
            assert row[key] == pytest.approx(m[key], rel=1e-15)


def test_local_processes_equal_in_process_and_resume(tmp_path):
    base = sc.load("paper")
    one = batch.run_batch(base, 4, str(tmp_path / "one"), VARY, workers=1, duration=DUR)
    two = batch.run_batch(base, 4, str(tmp_path / "two"), VARY, workers=2, duration=DUR)
    assert _strip(one) == _strip(two)
    # Kill half-way: keep the header and two finished rows, then rerun the same batch.
    table = tmp_path / "two" / "runs.csv"
    lines = table.read_text().splitlines(keepends=True)
    table.write_text("".join(lines[:3]))
    seen = []
    again = batch.run_batch(base, 4, str(tmp_path / "two"), VARY, workers=2, duration=DUR,
                            progress=lambda d, t: seen.append(d))
    assert seen[0] == 2 and seen[-1] == 4
    assert _strip(again) == _strip(one)
    with open(table) as fh:
        assert len(list(csv.DictReader(fh))) == 4


def test_a_different_batch_in_the_same_folder_is_refused(tmp_path):
    base = sc.load("paper")
    batch.run_batch(base, 1, str(tmp_path), [], workers=1, duration=0.1)
    with pytest.raises(ConfigError, match="different batch"):
        batch.run_batch(base, 1, str(tmp_path), ["controller.gains.Q=values(20)"], workers=1,
                        duration=0.1)
    # A bad spec is refused before the folder is touched, so the corrected call still works.
    with pytest.raises(ConfigError, match="sigma"):
        batch.run_batch(base, 1, str(tmp_path / "new"), ["controller.gains.Q=normal(1, -1)"])
    assert not (tmp_path / "new").exists()


def test_dask_cluster_gives_the_same_table(tmp_path):
    distributed = pytest.importorskip("distributed")
    base = sc.load("paper")
    local = batch.run_batch(base, 3, str(tmp_path / "local"), VARY, workers=1, duration=DUR)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = batch.run_batch(base, 3, str(tmp_path / "dask"), VARY,
                                 scheduler=cluster.scheduler_address, duration=DUR)
        # A run that raises on a Dask worker is a failed row too; the batch goes on.
        picky, _ = _law_scenario(tmp_path, PICKY, "Picky")
        failing = batch.run_batch(picky, 2, str(tmp_path / "picky"),
                                  ["controller.gains.Q=values(15, 25)"],
                                  scheduler=cluster.scheduler_address, duration=0.5)
    assert _strip(remote) == _strip(local)
    assert [r["status"] for r in failing] == ["completed", "failed"]
    assert "RuntimeError: Q = 25 is too high" in failing[1]["reason"]


def test_cli_batch(tmp_path, capsys):
    from omms.cli import main
    out = tmp_path / "b"
    assert main(["batch", "--runs", "2", "--duration", "0.5", "--vary",
                 "controller.gains.K=uniform(1, 2)", "--out", str(out), "--workers", "1",
                 "--quiet"]) == 0
    rows = batch.read_table(str(out / "runs.csv"))
    assert len(rows) == 2 and rows[0]["status"] == "completed"
    assert main(["batch", "--runs", "2", "--vary", "controller.gains.K=oops", "--out",
                 str(tmp_path / "c")]) == 2
    assert "SPEC must be" in capsys.readouterr().err


# --- batch integrity (issue 11) ---------------------------------------------------------

def _table_text(path):
    with open(path, encoding="utf-8") as fh:
        return fh.read()


@pytest.mark.parametrize("extra, msg", [
    (["--duration", "-5"], "--duration: must be a finite time >= 0 s"),
    (["--duration", "nan"], "--duration: must be a finite time"),
    (["--duration", "1e9"], "sim.duration: 1e+09 s at 0.01 s is 1e+11 control steps"),
    (["--duration", "0.001"], "sim.duration: 0.001 s is shorter than one control period"),
    (["--set", "sim.dt_control=5", "--duration", "2"],
     "shorter than one control period (5 s) (run 0)"),
    (["--vary", "sim.dt_control=values(0.01, 5)", "--duration", "2"],
     "(run 1: sim.dt_control = 5)"),
    (["--runs", "-1"], "--runs: must be >= 1 (got -1)"),
    (["--workers", "0"], "--workers: must be >= 1"),
    (["--connect-timeout", "0"], "--connect-timeout: must be"),
    (["--vary", "seed=values(1, 2)"], "--vary seed: cannot be varied"),
    (["--vary", "controller.gains.Q=values(1)", "--vary", "controller.gains.Q=values(2)"],
     "given twice"),
])
def test_bad_batch_inputs_refused_before_anything_is_written(tmp_path, capsys, extra, msg):
    from omms.cli import main
    out = tmp_path / "b"
    argv = ["batch", "--runs", "2", "--workers", "2", "--quiet", "--out", str(out)]
    assert main(argv + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("omms: error: ") and msg in err[0], err
    assert not out.exists()            # no batch.toml to refuse the corrected rerun


def test_corrected_rerun_after_a_refused_batch(tmp_path, capsys):
    from omms.cli import main
    out = tmp_path / "b"
    argv = ["batch", "--runs", "2", "--workers", "2", "--quiet", "--out", str(out)]
    assert main(argv + ["--set", "sim.dt_control=5", "--duration", "2"]) == 2
    assert main(argv + ["--duration", "0.5"]) == 0
    assert [r["status"] for r in batch.read_table(str(out / "runs.csv"))] == ["completed"] * 2


PICKY = """
from omms.sim.laws import PaperLaw

class Picky(PaperLaw):
    def reset(self, model, dt):
        if model.controller.gains.Q[0] > 20:
            raise RuntimeError(f"Q = {model.controller.gains.Q[0]:g} is too high, says the law")
        super().reset(model, dt)
"""


def _law_scenario(tmp_path, text, cls):
    law = tmp_path / "law.py"
    law.write_text(text)
    return sc.load("paper", [f'controller.law="{law}:{cls}"']), law


def test_a_run_that_raises_in_a_worker_becomes_a_failed_row(tmp_path):
    base, law = _law_scenario(tmp_path, PICKY, "Picky")
    vary = ["controller.gains.Q=values(15, 25)"]
    said = []
    rows = batch.run_batch(base, 3, str(tmp_path / "b"), vary, workers=2, duration=0.5,
                           notify=said.append)
    assert [r["status"] for r in rows] == ["completed", "failed", "completed"]
    assert rows[1]["reason"] == ("controller.law: Picky.reset raised RuntimeError: Q = 25 is too "
                                 "high, says the law")
    assert rows[1]["e1_max"] == "" and math.isfinite(rows[0]["e1_max"])
    assert rows[0]["reason"] == "" and rows[1]["seed"] == base.seed + 1
    # A rerun tries the failed run again (it fails again) and keeps the others.
    said.clear()
    again = batch.run_batch(base, 3, str(tmp_path / "b"), vary, workers=2, duration=0.5,
                            notify=said.append)
    assert any("1 failed run tried again" in m for m in said)
    assert any("resuming: 2 of 3 runs" in m for m in said)
    assert _strip(again)[1] == _strip(rows)[1] and _strip(again)[0] == _strip(rows)[0]
    # Corrected (the law file, not the batch), the rerun completes the table.
    law.write_text(PICKY.replace("> 20", "> 1e9"))
    fixed = batch.run_batch(base, 3, str(tmp_path / "b"), vary, workers=2, duration=0.5,
                            notify=said.append)
    assert [r["status"] for r in fixed] == ["completed"] * 3
    assert _strip([fixed[0], fixed[2]]) == _strip([rows[0], rows[2]])


def test_a_failed_first_row_then_completed_rows_widen_the_table(tmp_path):
    """The metric columns come with the first completed run, even after a failed one."""
    base, _ = _law_scenario(tmp_path, PICKY, "Picky")
    path = tmp_path / "b" / "runs.csv"
    rows = batch.run_batch(base, 2, str(tmp_path / "b"), ["controller.gains.Q=values(25, 15)"],
                           workers=1, duration=0.5, notify=lambda m: None)
    assert [r["status"] for r in rows] == ["failed", "completed"]
    header, cells, damaged = batch.parse_table(_table_text(path))
    assert damaged == 0 and len(cells) == 2 and "e1_max" in header
    assert header[:7] == ["run", "seed", "controller.gains.Q", "status", "reason",
                          "wall_time_s", "claims_holding"]
    assert _table_text(path).count("run,seed") == 1


KILLER = """
import os, signal
from omms.sim.laws import PaperLaw

class Killer(PaperLaw):
    def reset(self, model, dt):
        if model.controller.gains.Q[0] > 20:
            os.kill(os.getpid(), signal.SIGKILL)      # the worker dies, for real
        super().reset(model, dt)
"""


def test_a_run_that_kills_its_worker_is_recorded_failed_and_the_others_complete(tmp_path):
    base, _ = _law_scenario(tmp_path, KILLER, "Killer")
    said = []
    rows = batch.run_batch(base, 4, str(tmp_path / "b"),
                           ["controller.gains.Q=values(15, 15, 25, 15)"], workers=2, duration=0.5,
                           notify=said.append)
    assert [r["status"] for r in rows] == ["completed", "completed", "failed", "completed"]
    assert "worker process died 2 times" in rows[2]["reason"]
    died = [m for m in said if m.startswith("a worker process died while")]
    assert len(died) == 2
    assert "2" in died[0] and "again, one at a time" in died[0]
    assert died[1].startswith("a worker process died while run 2 was running")
    assert "run 2 recorded as failed" in died[1]


@pytest.fixture(scope="module")
def small_reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("small")
    base = sc.load("paper")
    rows = batch.run_batch(base, 4, str(out), VARY, workers=1, duration=0.5, notify=lambda m: None)
    return base, out, _strip(rows)


def _damage(text, how):
    lines = text.splitlines(keepends=True)
    if how == "torn":             # a kill or a full disk in the middle of the last row
        return "".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2], 1, 3
    if how == "truncated":        # cut by hand, its newline kept
        return "".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 3] + "\n", 1, 3
    if how == "interleaved":      # two writers of an older version: two headers, a run twice
        return "".join([lines[0], lines[1], lines[0], lines[2], lines[1], lines[3]]), 2, 3
    raise ValueError(how)


def _old_read(path):
    """The run ids as the version before this one read them (read_table and run_batch)."""
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            vals = {}
            for k, v in r.items():
                try:
                    vals[k] = float(v)
                except ValueError:
                    vals[k] = v
            rows.append(vals)
    return {int(r["run"]) for r in rows}


@pytest.mark.parametrize("how", ["torn", "truncated", "interleaved"])
def test_a_damaged_table_is_repaired_and_resumed(tmp_path, small_reference, how):
    base, ref_dir, ref = small_reference
    out = tmp_path / "b"
    out.mkdir()
    (out / "batch.toml").write_bytes((ref_dir / "batch.toml").read_bytes())
    text, dropped, kept = _damage(_table_text(ref_dir / "runs.csv"), how)
    (out / "runs.csv").write_text(text)
    with pytest.raises((TypeError, ValueError)):   # what the older version's reader met
        _old_read(out / "runs.csv")
    said = []
    rows = batch.run_batch(base, 4, str(out), VARY, workers=1, duration=0.5, notify=said.append)
    assert _strip(rows) == ref
    assert f"dropped {dropped} damaged row{'s' if dropped > 1 else ''}" in " ".join(said)
    assert f"resuming: {kept} of 4 runs" in " ".join(said)
    header, cells, damaged = batch.parse_table(_table_text(out / "runs.csv"))
    assert damaged == 0 and len(cells) == 4
    assert _table_text(out / "runs.csv").count("run,seed") == 1
    assert not list(out.glob(".*.tmp"))


def test_a_table_of_the_older_version_is_resumed(tmp_path, small_reference):
    """A runs.csv without the reason column (before this version): its rows kept."""
    base, ref_dir, ref = small_reference
    out = tmp_path / "b"
    out.mkdir()
    (out / "batch.toml").write_bytes((ref_dir / "batch.toml").read_bytes())
    with open(ref_dir / "runs.csv", newline="") as fh:
        old = [r for r in csv.DictReader(fh)][:3]
    with open(out / "runs.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, [k for k in old[0] if k != "reason"], extrasaction="ignore")
        w.writeheader()
        w.writerows(old)
    said = []
    rows = batch.run_batch(base, 4, str(out), VARY, workers=1, duration=0.5, notify=said.append)
    assert _strip(rows) == ref
    assert "resuming: 3 of 4 runs" in " ".join(said) and "dropped" not in " ".join(said)


def test_a_folder_held_by_another_batch_is_refused(tmp_path):
    import fcntl
    out = tmp_path / "b"
    out.mkdir()
    with open(out / "batch.lock", "w") as holder:
        fcntl.flock(holder, fcntl.LOCK_EX)
        holder.write(f"{os.getpid()}\n")
        holder.flush()
        with pytest.raises(ConfigError, match=f"another batch \\(pid {os.getpid()}\\) is writing"):
            batch.run_batch(sc.load("paper"), 1, str(out), [], workers=1, duration=0.1)
        assert sorted(p.name for p in out.iterdir()) == ["batch.lock"]
    # Released (its holder ended), the same batch runs.
    rows = batch.run_batch(sc.load("paper"), 1, str(out), [], workers=1, duration=0.1,
                           notify=lambda m: None)
    assert [r["status"] for r in rows] == ["completed"]


def test_choice_and_values_take_bare_words_and_quoted_strings():
    assert batch.parse_vary("disturbance.friction=choice(random, binary)").args == \
        ("random", "binary")
    assert batch.parse_vary("disturbance.friction=choice('random',\"binary\")").args == \
        ("random", "binary")
    assert batch.parse_vary("x=values(1, -2.5e-3, true, False, 'a,b', \"it's\", my-law.v2)").args \
        == (1, -2.5e-3, True, False, "a,b", "it's", "my-law.v2")
    for bad in ("x=choice(1abc)", "x=choice(two words)", "x=values(1,,2)", "x=values([1, 2])"):
        with pytest.raises(ConfigError):
            batch.parse_vary(bad)
    runs = batch.expand(sc.load("paper"), 6, ["disturbance.friction=choice(random, binary)"])
    assert {s.disturbance.friction for _, s, _ in runs} <= {"random", "binary"}
    assert all(s.disturbance.friction == d["disturbance.friction"] for _, s, d in runs)


def test_batch_help_documents_its_arguments(capsys):
    from omms.cli import main
    with pytest.raises(SystemExit):
        main(["batch", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "built-in scenario name or TOML file" in out and "no progress bar" in out
    assert "choice(random,binary)" in out and "--connect-timeout" in out
    assert "Exit status: 0" in out


def _closed_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("timeout", [0.5, 2.0])
def test_scheduler_that_does_not_answer_is_one_line_within_the_timeout(tmp_path, capsys, timeout):
    pytest.importorskip("distributed")
    from omms.cli import main
    out = tmp_path / "b"
    addr = f"tcp://127.0.0.1:{_closed_port()}"
    t0 = time.perf_counter()
    rc = main(["batch", "--runs", "2", "--duration", "0.5", "--scheduler", addr,
               "--connect-timeout", str(timeout), "--out", str(out), "--quiet"])
    took = time.perf_counter() - t0
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"omms: error: --scheduler: cannot connect to "
                                               f"'{addr}' within {timeout:g} s")
    assert timeout * 0.8 <= took < timeout + 5.0      # the timeout governs, not 10 s or 30 s
    assert not out.exists()


def test_malformed_scheduler_address_is_one_line(tmp_path, capsys):
    pytest.importorskip("distributed")
    from omms.cli import main
    out = tmp_path / "b"
    assert main(["batch", "--runs", "2", "--scheduler", "not_an_address", "--out", str(out),
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("omms: error: --scheduler: 'not_an_address' is not a scheduler")
    assert not out.exists()


def test_a_folder_whose_record_or_table_belong_elsewhere_is_refused(tmp_path, small_reference):
    base, ref_dir, _ = small_reference
    out = tmp_path / "b"
    out.mkdir()
    # A batch.toml cut short (e.g. by a kill of a version that wrote it in place).
    (out / "batch.toml").write_bytes((ref_dir / "batch.toml").read_bytes()[:100])
    with pytest.raises(ConfigError, match="batch.toml: cannot be read"):
        batch.run_batch(base, 4, str(out), VARY, workers=1, duration=0.5)
    # No batch.toml, and a table of other variants: not resumed as if it were this batch's.
    (out / "batch.toml").unlink()
    (out / "runs.csv").write_bytes((ref_dir / "runs.csv").read_bytes())
    with pytest.raises(ConfigError, match="runs.csv: was written by another batch"):
        batch.run_batch(base, 4, str(out), VARY[:1], workers=1, duration=0.5)
    assert not (out / "batch.toml").exists()
    assert (out / "runs.csv").read_bytes() == (ref_dir / "runs.csv").read_bytes()
