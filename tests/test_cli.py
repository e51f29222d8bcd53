"""The command line end to end, on shortened runs."""
import json
import os
import subprocess
import sys

import pytest

from omms import scenario as sc
from omms.cli import main
from omms.sim.simulation import COLUMNS

REQUIRED = ("t X_R Y_R Phi_R X_E Y_E Phi_E X_C Y_C Phi_C theta1 theta2 theta3 dtheta1 dtheta2 "
            "dtheta3 e1 e2 e3 e4 e5 e6 ev1 ev2 ev3 Sv1 Sv2 Sv3 S4 S5 S6 tau1 tau2 tau3 mu1 mu2 "
            "mu3 u1 u2 u3 eta1 eta2 eta3 w1 w2 w3 fd1 fd2 fd3 vE").split()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert main(["run", "--duration", "3", "--out", str(out), "--quiet"]) == 0
    return out


def test_run_writes_all_outputs(run_dir):
    assert set(REQUIRED) <= set(COLUMNS)
    header = (run_dir / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header == list(COLUMNS)
    rows = (run_dir / "timeseries.csv").read_text().splitlines()[1:]
    assert len(rows) == 301
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["scenario"] == "paper" and summary["status"] == "completed"
    assert summary["steps"] == 301
    for c in summary["claims"]:
        assert {"id", "text", "paper", "measured", "unit", "holds"} <= set(c)
    assert "e1" in summary["metrics"] and "settling_time_s" in summary["metrics"]["e1"]
    figs = sorted(p.name for p in (run_dir / "figures").iterdir())
    assert len(figs) >= 18 and figs == sorted(summary["figures"])


def test_scenario_toml_reruns_exactly(run_dir, tmp_path):
    again = tmp_path / "again"
    assert main(["run", str(run_dir / "scenario.toml"), "--out", str(again), "--quiet",
                 "--no-figures"]) == 0
    assert (again / "timeseries.csv").read_bytes() == (run_dir / "timeseries.csv").read_bytes()
    assert (again / "scenario.toml").read_text() == (run_dir / "scenario.toml").read_text()


def test_seed_override_changes_only_the_random_draws(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out, seed in ((a, 1), (b, 2)):
        assert main(["run", "--duration", "0.5", "--set", f"seed={seed}", "--out", str(out),
                     "--quiet", "--no-figures"]) == 0
    assert (a / "timeseries.csv").read_bytes() != (b / "timeseries.csv").read_bytes()
    assert sc.load(str(a / "scenario.toml")).seed == 1


@pytest.mark.parametrize("args, field", [
    (["run", "--set", "robot.arm.m2=-0.5"], "robot.arm.m2"),
    (["run", "--set", "controller.gains.delta=0"], "controller.gains.delta"),
    (["run", "--set", "bogus.key=1"], "bogus"),
    (["run", "nonexistent_builtin"], "scenario"),
    (["show", "nonexistent_builtin"], "scenario"),
])
def test_bad_input_is_one_line_and_exit_2(args, field, capsys, tmp_path):
    code = main(args + (["--out", str(tmp_path)] if args[0] == "run" else []))
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith(f"omms: error: {field}")


def test_console_script_lists_and_shows():
    out = subprocess.run([sys.executable, "-m", "omms.cli", "scenarios"], capture_output=True,
                         text=True, check=True).stdout
    assert "paper" in out and "paper_printed" in out
    shown = subprocess.run([sys.executable, "-m", "omms.cli", "show", "paper_printed"],
                           capture_output=True, text=True, check=True).stdout
    assert sc.loads(shown) == sc.load("paper_printed")
    bad = subprocess.run([sys.executable, "-m", "omms.cli", "run", "--set", "robot.platform.m=-1"],
                         capture_output=True, text=True)
    assert bad.returncode == 2
    assert bad.stderr.strip() == "omms: error: robot.platform.m: must be >= 0.01 kg"
    assert "Traceback" not in bad.stderr


# --------------------------------------------------------------------------- CLI polish


def test_version_and_python_m_omms():
    from importlib.metadata import version
    want = f"omms {version('omms')}"
    for cmd in ([sys.executable, "-m", "omms", "--version"], ["omms", "--version"]):
        p = subprocess.run(cmd, capture_output=True, text=True)
        assert p.returncode == 0 and p.stdout.strip() == want, (cmd, p.stdout, p.stderr)
    listed = subprocess.run([sys.executable, "-m", "omms", "scenarios"], capture_output=True,
                            text=True, check=True).stdout
    assert listed.split()[0] == sc.builtin_names()[0]


def test_a_closed_pipe_ends_quietly():
    # `omms scenarios | head -1`: the reader is gone before omms writes its list.
    p = subprocess.Popen([sys.executable, "-m", "omms", "scenarios"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait(timeout=60) == 141
    assert err == b""
    # Through a real shell pipeline, as a user types it.
    sh = subprocess.run(["bash", "-c", "set -o pipefail; " + sys.executable
                         + " -m omms show paper | head -c 10 >/dev/null"],
                        capture_output=True, text=True)
    assert sh.returncode in (0, 141) and sh.stderr == ""


@pytest.mark.parametrize("value", ["nan", "inf", "-2"])
@pytest.mark.parametrize("command", ["run", "compare", "realtime"])
def test_duration_must_be_finite_and_not_negative(command, value, tmp_path, capsys):
    args = [command] + (["paper", "paper_unknown"] if command == "compare" else []) + [
        "--duration", value, "--out", str(tmp_path / "out")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("omms: error: --duration: must be a finite ")
    assert "0 or omitted: the path's full time" in err[0]
    assert not (tmp_path / "out").exists()


def test_duration_zero_is_the_paths_full_time_as_in_the_library(tmp_path):
    # A path run 100 times faster: 2.31 s, 232 rows.
    fast = ["--set", "path.speed=1", "--no-figures", "--quiet"]
    assert main(["run", "--duration", "0", *fast, "--out", str(tmp_path / "zero")]) == 0
    assert main(["run", *fast, "--out", str(tmp_path / "omitted")]) == 0
    a, b = ((tmp_path / d / "timeseries.csv").read_bytes() for d in ("zero", "omitted"))
    assert a == b
    s = sc.load("paper", ["path.speed=1"])
    rows = json.loads((tmp_path / "zero" / "summary.json").read_text())["steps"]
    assert rows == omms_simulate_rows(s, 0.0) == round(s.path_model.duration / 0.01) + 1


def omms_simulate_rows(s, duration):
    import omms
    return omms.simulate(s, duration=duration).t.size


def test_every_argument_says_what_it_does_and_its_default():
    import argparse
    from omms.cli import build_parser
    ap = build_parser()
    subs = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    mine = set(subs.choices) - {"batch", "animate"}      # their own engineers'
    assert {"run", "compare", "realtime", "scenarios", "show"} <= mine
    for name in sorted(mine):
        for action in subs.choices[name]._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, (name, action.dest)
            if action.default not in (None, False):
                assert "%(default)" in action.help, (name, action.dest)
        text = subs.choices[name].format_help()
        assert "%(default" not in text                     # every one expanded


def test_compile_notice_only_when_the_kernel_cache_is_cold(tmp_path, run_dir, capsys):
    from omms.cli import kernels_cold
    # run_dir's run has filled the cache this session uses.
    assert main(["run", "--duration", "0.2", "--out", str(tmp_path / "warm"), "--quiet",
                 "--no-figures"]) == 0
    assert "compiling" not in capsys.readouterr().err
    assert not kernels_cold([sc.load("paper")])
    cold = tmp_path / "cold_cache"
    env = dict(os.environ, OMMS_CACHE_DIR=str(cold))
    p = subprocess.Popen([sys.executable, "-m", "omms", "run", "--duration", "0.2", "--quiet",
                          "--no-figures", "--out", str(tmp_path / "cold")], env=env,
                         stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    try:
        seen = []
        for line in p.stderr:            # the notice comes before the compilation starts
            seen.append(line)
            if "compiling" in line or len(seen) > 5:
                break
        assert seen[-1].strip() == ("omms: compiling the simulation kernels (first run only, "
                                    "~20-30 s)"), seen
    finally:
        p.kill()                         # no need to wait 30 s for the compilation
        p.wait()
    # The reference engine compiles nothing.
    assert not kernels_cold([sc.load("paper", ["engine=reference"])])


def test_compare_labels_two_different_scenarios_of_one_name(tmp_path, capsys):
    seeded = tmp_path / "seeded.toml"
    seeded.write_text(sc.dumps(sc.load("paper", ["seed=4"])))       # also named 'paper'
    out = tmp_path / "cmp"
    assert main(["compare", "paper", str(seeded), "--duration", "0.5", "--no-figures",
                 "--out", str(out)]) == 0
    cap = capsys.readouterr()
    rows = json.loads((out / "comparison.json").read_text())
    assert [r["scenario"] for r in rows] == ["paper", "paper#2"]
    assert f"'paper#2' is {seeded}" in cap.err
    assert "| paper#2 " in cap.out
    # The seed changes the friction draws, so the rows differ: two runs, not one twice.
    assert rows[0]["chattering_u"] != rows[1]["chattering_u"]


# `omms ...` with plotly unimportable, as without the html extra (None in sys.modules makes
# `import plotly` raise ModuleNotFoundError, as a missing package does).
NO_PLOTLY = ("import sys; sys.modules['plotly'] = None; from omms.cli import main; "
             "sys.exit(main(sys.argv[1:]))")


def _without_plotly(args):
    return subprocess.run([sys.executable, "-c", NO_PLOTLY, *map(str, args)],
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "MPLBACKEND": "Agg"})


def test_html_without_plotly_is_one_line_before_the_run(tmp_path):
    out = tmp_path / "r"
    p = _without_plotly(["run", "paper", "--duration", "0.5", "--html", "--out", out])
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip().splitlines() == [
        "omms: error: --html: the HTML page of a run plots its signals with plotly: "
        "pip install -e '.[html]' in the omms folder, or pip install 'plotly>=5'"]
    assert not out.exists()                       # refused before anything was written
    # Without --html the run needs no plotly, and its folder's page then says what to install.
    p = _without_plotly(["run", "paper", "--duration", "0.5", "--no-figures", "--quiet",
                         "--out", out])
    assert p.returncode == 0, p.stderr
    p = _without_plotly(["report", out])
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert "pip install -e '.[html]'" in p.stderr.strip().splitlines()[-1]
