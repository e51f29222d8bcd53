"""A run's and a batch's result files (issue 12): strict JSON, the path the claims are
measured on, and the batch's summary.json / summary.md."""
import csv
import json
import math

import numpy as np
import pytest

from omms import batch, report, scenario as sc
from omms.batch.summary import SMALLER_IS_WORSE


def _strict(text):
    """``json.loads`` that refuses NaN, Infinity and -Infinity (as jq, JSON.parse, Go do)."""
    def refuse(c):
        raise ValueError(f"not strict JSON: {c}")
    return json.loads(text, parse_constant=refuse)


def _runs_csv(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# --- 1. strict JSON ---------------------------------------------------------------------

def test_a_short_runs_summary_is_strict_json_with_null_for_undefined_metrics(tmp_path):
    # 0.2 s is inside the 10 s transient: every "after the transient" metric is NaN.
    scen = sc.load("paper", ["sim.duration=0.2"])
    summary = report.write_run(scen, str(tmp_path / "r"), figures=False)
    assert math.isnan(summary["metrics"]["e1"]["max_after_transient"])   # in memory: NaN
    text = (tmp_path / "r" / "summary.json").read_text()
    got = _strict(text)
    assert got["metrics"]["e1"]["max_after_transient"] is None
    assert got["metrics"]["e1"]["max"] == summary["metrics"]["e1"]["max"]   # finite kept
    w1 = next(c for c in got["claims"] if c["id"] == "w1_line")
    assert w1["measured"] is None          # no sample inside a line segment after 10 s


def test_json_safe_replaces_every_non_finite_float():
    obj = {"a": float("nan"), "b": [1.5, float("inf"), (np.float32("nan"), -np.inf)],
           "c": {"d": np.float64(2.0), "e": np.int64(3), "f": np.bool_(True), "g": "NaN"}}
    got = _strict(report.json_text(obj))
    assert got == {"a": None, "b": [1.5, None, [None, None]],
                   "c": {"d": 2.0, "e": 3, "f": True, "g": "NaN"}}


# --- 2. the path the claims are measured on --------------------------------------------

def test_claims_of_the_papers_path_name_section_5_1(tmp_path):
    scen = sc.load("paper", ["sim.duration=0.2"])
    summary = report.write_run(scen, str(tmp_path / "r"), figures=False)
    first = (tmp_path / "r" / "claims.md").read_text().splitlines()[0]
    assert first == f"# Claims of Section 5.1: scenario 'paper', seed {scen.seed}"
    assert summary["claims_of"] == "Section 5.1"


def test_claims_of_another_path_name_that_path(tmp_path):
    scen = sc.load("paper", ["sim.duration=0.2", "path.speed=0.02"])
    summary = report.write_run(scen, str(tmp_path / "r"), figures=False)
    text = (tmp_path / "r" / "claims.md").read_text()
    first = text.splitlines()[0]
    assert first == ("# Claims of path: line 0.3 m, arc r 0.3 m 90 deg, line 0.3 m, arc r 0.3 m "
                     f"180 deg, line 0.3 m at 0.02 m/s: scenario 'paper', seed {scen.seed}")
    assert "not Section 5.1's" in text
    assert summary["claims_of"] == first[len("# Claims of "):first.index(": scenario")]
    assert _strict((tmp_path / "r" / "summary.json").read_text())["claims_of"] == \
        summary["claims_of"]


def test_a_path_from_a_scenario_file_is_named_by_its_segments_and_start(tmp_path):
    f = tmp_path / "square.toml"
    f.write_text('base = "paper"\nname = "turn"\n[path]\nX0 = 0.0\nspeed = 0.015\n'
                 '[[path.segments]]\nkind = "line"\nlength = 0.5\n'
                 '[[path.segments]]\nkind = "arc"\nradius = 0.25\nangle_deg = -45.0\n')
    scen = sc.load(str(f))
    assert not report.is_paper_path(scen.path)
    assert report.claims_of(scen) == ("path: line 0.5 m, arc r 0.25 m -45 deg at 0.015 m/s "
                                      "from (0 m, 0.4 m) heading 0 deg")
    assert report.is_paper_path(sc.load("realistic").path)


# --- 3. the batch's summary ------------------------------------------------------------

def _batch(tmp_path, name, overrides, n=4):
    out = tmp_path / name
    rows = batch.run_batch(sc.load("paper", overrides), n, str(out), workers=1, duration=0.2,
                           notify=lambda m: None)
    return out, rows


def test_a_batch_summary_matches_its_table(tmp_path):
    out, rows = _batch(tmp_path, "paper", [])
    table = _runs_csv(out / "runs.csv")
    s = _strict((out / "summary.json").read_text())
    assert s["counts"] == {"runs": 4, "rows": len(table), "completed": 4, "stopped_early": 0,
                           "failed": 0, "missing": 0}
    assert s["statuses"] == {"completed": len(table)}
    base = set(batch.base_columns([]))
    metric_cols = [c for c in table[0] if c not in base]
    assert set(s["metrics"]) == set(metric_cols)
    varied = 0
    for c in metric_cols:
        x = np.array([float(r[c]) for r in table])
        x = x[np.isfinite(x)]
        got = s["metrics"][c]
        assert got["n"] == x.size
        if x.size == 0:
            assert got["median"] is None and got["worst"] is None
            continue
        varied += np.ptp(x) > 0
        assert got["median"] == np.median(x)
        assert (got["p10"], got["p90"]) == tuple(np.percentile(x, [10, 90]))
        worst = x.min() if c in SMALLER_IS_WORSE else x.max()
        assert got["worst"] == worst
        assert float(table[got["worst_run"]][c]) == worst
    assert varied > 0          # the friction is drawn per seed: the runs differ
    held = [int(r["claims_holding"]) for r in table]
    assert s["claims_holding"]["distribution"] == {str(k): held.count(k) for k in set(held)}
    assert s["identical"] is False and s["note"] is None
    md = (out / "summary.md").read_text()
    assert "| metric | n | median | p10 | p90 | worst | worst run |" in md
    assert "gave the same metrics" not in md


def test_a_seed_sweep_that_draws_nothing_that_matters_says_so_once(tmp_path):
    out, rows = _batch(tmp_path, "nofriction", ["disturbance.friction=none"], n=3)
    table = _runs_csv(out / "runs.csv")
    # First, that it is so: the rows differ only in run, seed and wall time.
    strip = [{k: v for k, v in r.items() if k not in ("run", "seed", "wall_time_s")}
             for r in table]
    assert all(r == strip[0] for r in strip)
    s = _strict((out / "summary.json").read_text())
    assert s["identical"] is True
    note = ("all 3 runs gave the same metrics: the scenario draws nothing random that "
            "matters")
    assert s["note"] == note
    md = (out / "summary.md").read_text()
    assert md.count(note) == 1
    assert "| metric | value |" in md and "| worst run |" not in md
    assert f"| e1_max | {float(table[0]['e1_max']):.4g} |" in md


def test_cli_batch_keeps_its_exit_status_and_summarises_a_failed_run(tmp_path, capsys):
    from omms.cli import main
    law = tmp_path / "law.py"
    law.write_text("from omms.sim.laws import PaperLaw\n\nclass Picky(PaperLaw):\n"
                   "    def reset(self, model, dt):\n"
                   "        if model.controller.gains.Q[0] > 20:\n"
                   "            raise RuntimeError('Q too high')\n"
                   "        super().reset(model, dt)\n")
    out = tmp_path / "b"
    args = ["batch", "--runs", "4", "--duration", "0.2", "--workers", "1", "--quiet",
            "--set", f'controller.law="{law}:Picky"', "--set", "disturbance.friction=none",
            "--vary", "controller.gains.Q=values(15, 25)", "--vary", "sim.lost_time=values(2, 3)",
            "--out", str(out)]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert f"summary: {out}/summary.md" in err
    table = _runs_csv(out / "runs.csv")
    done = [r for r in table if r["status"] == "completed"]
    assert len(done) == 2 and {r["controller.gains.Q"] for r in done} == {"15"}
    s = _strict((out / "summary.json").read_text())
    assert s["counts"] == {"runs": 4, "rows": 4, "completed": 2, "stopped_early": 0,
                           "failed": 2, "missing": 0}
    assert s["statuses"] == {"completed": 2, "failed": 2}
    assert s["metrics"]["e1_max"]["n"] == 2        # the failed runs' empty cells left out
    # The completed runs have Q = 15, no friction, and lost_time 2 and 3 s (which a 0.2 s
    # run cannot reach): the same metrics, said with the varied column that differed named,
    # on the terminal too.
    assert {r["sim.lost_time"] for r in done} == {"2", "3"}
    assert s["note"] == ("all 2 completed runs gave the same metrics: the scenario draws "
                         "nothing random that matters (nor do the values drawn for "
                         "sim.lost_time)")
    assert s["note"] in err
    assert "| failed | 2 |" in (out / "summary.md").read_text()


def test_a_summary_that_cannot_be_written_stops_the_batch_and_a_rerun_writes_it(tmp_path):
    """A full disk simulated by a file size limit (RLIMIT_FSIZE, in a subprocess): runs.csv
    (about 4 kB) fits under it, summary.json (about 26 kB) does not."""
    import os
    import subprocess
    import sys
    out = tmp_path / "b"
    code = ("import resource, signal, sys\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (15000, 15000))\n"
            "from omms.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n")
    args = ["batch", "--runs", "2", "--duration", "0.2", "--workers", "1", "--quiet",
            "--out", str(out)]
    p = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                       env=os.environ, timeout=120)
    assert p.returncode == 1, p.stderr
    assert "cannot write summary.json/summary.md" in p.stderr and "Traceback" not in p.stderr
    assert len(_runs_csv(out / "runs.csv")) == 2
    assert not (out / "summary.json").exists() and not list(out.glob(".*.tmp"))
    from omms.cli import main
    assert main(args) == 0
    assert _strict((out / "summary.json").read_text())["counts"]["completed"] == 2


# --- 4. Section 5.2's table, measured and true ------------------------------------------

def test_a_run_with_sensors_reports_section_5_2_measured_and_true(tmp_path):
    from omms.sim import experiment
    scen = sc.load("realistic", ["sim.duration=15"])
    summary = report.write_run(scen, str(tmp_path / "r"), figures=False)
    rows = summary["section_5_2"]
    assert [r["signal"] for r in rows] == ["e1", "e2", "e3", "e4", "e5", "e6"]
    # Against the columns read back from the CSV, computed here directly.
    data = np.genfromtxt(tmp_path / "r" / "timeseries.csv", delimiter=",", names=True)
    late = data["t"] >= 10.0
    for r, (name, bound, scale, _unit) in zip(rows, experiment.PAPER_BOUNDS):
        assert r["paper"] == bound
        assert r["measured"] == pytest.approx(scale * np.abs(data[name + "_meas"][late]).max(),
                                              abs=1e-4)
        assert r["true"] == pytest.approx(scale * np.abs(data[name][late]).max(), abs=1e-4)
        assert r["holds"] == (r["measured"] <= bound) and r["holds_true"] == (r["true"] <= bound)
    # The sensors do not see all of the error: the two readings differ.
    assert any(abs(r["measured"] - r["true"]) > 0.05 for r in rows)
    text = (tmp_path / "r" / "claims.md").read_text()
    assert "## Section 5.2's bounds" in text and "| e1 | 0.7 |" in text


def test_a_run_with_ideal_sensors_has_no_measured_table(tmp_path):
    summary = report.write_run(sc.load("paper", ["sim.duration=12"]), str(tmp_path / "r"),
                               figures=False)
    assert "section_5_2" not in summary
    assert "Section 5.2's bounds" not in (tmp_path / "r" / "claims.md").read_text()
