"""omms compare: the metrics against direct computations, and the outputs."""
import json

import numpy as np
import pytest

import omms
from omms.report import compare
from omms import scenario as sc
from omms.cli import main


def test_comparison_row_against_direct_computation():
    s = sc.load("paper", ["actuators.wheel_voltage_limit=30"])
    r = omms.simulate(s, duration=12.0)
    row = compare.comparison_row(r)
    late = r.t >= 10.0
    assert row["e1_max"] == pytest.approx(np.abs(r["e1"][late]).max())
    assert row["e6_rms"] == pytest.approx(np.sqrt(np.mean(r["e6"][late] ** 2)))
    tv = sum(np.abs(np.diff(r[f"u{i}"])).sum() for i in (1, 2, 3)) / (r.t[-1] - r.t[0])
    assert row["chattering_u"] == pytest.approx(tv)
    assert row["u_max"] <= 30.0
    assert row["saturation_time_s"] == pytest.approx(0.01 * np.count_nonzero(r["nsat"]))
    assert row["saturation_time_s"] > 0  # the paper's loop needs up to 74 V
    assert row["min_abs_detJ_m2"] == pytest.approx(np.abs(r["detJ"]).min())


def test_cli_compare_writes_table_json_and_figures(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "paper", "paper_unknown", "--duration", "2", "--out", str(out)]) == 0
    rows = json.loads((out / "comparison.json").read_text())
    assert [r["scenario"] for r in rows] == ["paper", "paper_unknown"]
    md = (out / "comparison.md").read_text()
    assert "| paper |" in md and "| paper_unknown |" in md
    figs = sorted(p.name for p in (out / "figures").iterdir())
    assert figs == sorted(f for f, _, _ in __import__("omms.figures.plotting").figures.plotting.OVERLAYS)
    assert "paper_unknown" in capsys.readouterr().out


def test_compare_refuses_duplicate_names(tmp_path, capsys):
    assert main(["compare", "paper", "paper", "--out", str(tmp_path)]) == 2
    assert "names must differ" in capsys.readouterr().err


def test_the_terminal_table_fits_100_columns_with_long_names_and_statuses():
    r = omms.simulate(sc.load("paper", ["sim.duration=11"]))
    row = compare.comparison_row(r)
    long = dict(row, scenario="a_scenario_with_a_really_long_descriptive_name",
                status="lost tracking at t = 12.340 s: |e4| > 0.5 m for 2 s (sim.lost_error)")
    text = compare.comparison_terminal([row, long])
    lines = text.splitlines()
    assert max(len(ln) for ln in lines) <= 100, lines
    assert len(lines) >= 5 and lines[2].startswith("| paper ")
    assert lines[3].startswith("| a_scenario_with") and lines[3].endswith("| stopped   |")
    # The reason in full below the table, wrapped.
    assert " ".join(ln.strip() for ln in lines[4:]) == f"{long['scenario']}: {long['status']}"
    assert f"{row['e1_max'] * 1e3:.3g}" in lines[2]     # e1 in mm
