"""Section 5.2 on the twin: the experiment table and Figs. 30-38 against the analytic model."""
import json

import numpy as np
import pytest

import omms
from omms.sim import experiment
from omms.cli import main

pytest.importorskip("mujoco")


def test_experiment_table_against_a_direct_difference():
    twin = omms.simulate(omms.load("experiment_realistic"), duration=2.0)
    rows, sim = experiment.experiment_table(twin)
    assert [r["signal"] for r in rows] == [b[0] for b in experiment.PAPER_BOUNDS]
    e1 = next(r for r in rows if r["signal"] == "e1")
    assert e1["true"] == pytest.approx(1e3 * np.abs(twin["e1"] - sim["e1"]).max(), abs=1e-4)
    # As the paper's instruments could: the twin's errors as its controller measured them.
    assert e1["measured"] == pytest.approx(1e3 * np.abs(twin["e1_meas"] - sim["e1"]).max(),
                                           abs=1e-4)
    th = next(r for r in rows if r["signal"] == "theta1")
    assert th["measured"] == th["true"]           # no measured column for the joint angles
    assert sim.scenario.plant == "analytic" and twin.scenario.plant == "mujoco"


def test_cli_run_on_the_twin_writes_the_experiment_outputs(tmp_path):
    out = tmp_path / "exp"
    assert main(["run", "experiment_realistic", "--duration", "2", "--out", str(out),
                 "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["experiment"]) == 9
    assert "| e4 | 1.3 |" in (out / "experiment.md").read_text()
    figs = {p.name for p in (out / "figures").iterdir()}
    assert {f"fig{n}_{s}_twin.png" for n, (s, *_) in zip(range(30, 39), experiment.PAPER_BOUNDS)} <= figs


def test_the_paper_experiment_scenario_diverges_on_the_twin(tmp_path):
    out = tmp_path / "paper_exp"
    assert main(["run", "experiment", "--duration", "4", "--out", str(out), "--quiet",
                 "--no-figures"]) == 1                 # exit 1: the run stopped early
    assert "diverged" in json.loads((out / "summary.json").read_text())["status"]


def test_experiment_realistic_twin_stays_within_the_papers_bounds_of_simulation():
    """Section 5.2's claim, on the twin: over the first 20 s every one of the nine signals
    stays within the paper's experimental bound of the analytic simulation."""
    twin = omms.simulate(omms.load("experiment_realistic"), duration=20.0)
    assert twin.completed
    rows, _ = experiment.experiment_table(twin)
    assert all(r["holds"] and r["holds_true"] for r in rows), rows
