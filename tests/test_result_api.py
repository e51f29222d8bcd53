"""The result object (issue 12, item 1): units, to_pandas, Parquet, plot, repr, load_run.

Everything is checked on real runs written by omms.report (and by ``omms run`` in a
subprocess), read back from real files.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import omms
from omms import scenario as sc
from omms.config import ConfigError
from omms.kernels.records import COLUMN_UNITS, COLUMNS
from omms.report import write_result, write_run
from omms.sim.simulation import SimulationResult, simulate

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
pd = pytest.importorskip("pandas")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _bits(a: np.ndarray) -> np.ndarray:
    """The float64s as their bit patterns: NaN == NaN, -0.0 != 0.0."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def _same_run(a: SimulationResult, b: SimulationResult) -> None:
    assert a.scenario == b.scenario
    assert a.columns == b.columns == COLUMNS
    assert a.data.shape == b.data.shape
    assert np.array_equal(_bits(a.data), _bits(b.data))
    assert a.status == b.status
    assert a.stop_time == b.stop_time
    assert a.stop_reason == b.stop_reason


@pytest.fixture(scope="module")
def short():
    """A 3 s run of the paper's scenario."""
    return simulate(sc.load("paper", ["sim.duration=3"]))


@pytest.fixture(scope="module")
def written(tmp_path_factory, short):
    """``short`` written as a run folder, with timeseries.parquet."""
    out = str(tmp_path_factory.mktemp("run"))
    write_result(short, out, figures=False, parquet=True)
    return out


# --------------------------------------------------------------------------- units


def test_every_column_has_a_unit():
    assert set(COLUMN_UNITS) == set(COLUMNS)
    assert len(COLUMN_UNITS) == len(COLUMNS)
    assert all(isinstance(u, str) for u in COLUMN_UNITS.values())
    # Spot checks against the records' comments.
    expect = {"t": "s", "X_E": "m", "Phi_E": "rad", "dX_C": "m/s", "dPhi_C": "rad/s",
              "e2": "m", "e3": "rad", "e6_meas": "rad", "u3": "V", "tau1": "N m",
              "fd2": "N", "fd3": "N m", "fd_hat3": "N m", "eta1": "m/s^2",
              "eta3": "rad/s^2", "mu2": "rad/s^2", "S5": "m/s", "Sv1": "rad/s",
              "detJ": "m^2", "nsat": "", "w2": "rad/s", "domega_c": "rad/s^2"}
    assert {c: COLUMN_UNITS[c] for c in expect} == expect


def test_units_property(short):
    assert short.units == {c: COLUMN_UNITS[c] for c in COLUMNS}
    assert list(short.units) == list(COLUMNS)


# --------------------------------------------------------------------------- access, repr


def test_missing_column_names_the_columns(short):
    with pytest.raises(KeyError) as exc:
        short["nope"]
    msg = str(exc.value)
    assert "'nope'" in msg and "80 columns" in msg and "result.columns" in msg
    assert "t, X_R" in msg and "detJ" in msg
    assert len(msg) < 250
    with pytest.raises(KeyError, match=r"did you mean 'theta1'"):
        short["theta_1"]
    with pytest.raises(KeyError, match=r"did you mean 'e1'"):
        short["E1"]
    np.testing.assert_array_equal(short["e1"], short.data[:, COLUMNS.index("e1")])


def test_repr_is_short(short):
    text = repr(short)
    assert len(text) < 200
    assert "'paper'" in text and "completed" in text and "301 steps" in text
    assert "3 s" in text and "dt 0.01 s" in text and "analytic" in text
    assert "array" not in text and "Scenario(" not in text


# --------------------------------------------------------------------------- pandas


def test_to_pandas_round_trip_with_units(short):
    df = short.to_pandas()
    assert df.index.name == "t"
    assert np.array_equal(_bits(df.index.to_numpy()), _bits(short.t))
    assert list(df.columns) == list(COLUMNS[1:])
    for c in df.columns:
        assert np.array_equal(_bits(df[c].to_numpy()), _bits(short[c])), c
    assert df.attrs["units"] == short.units
    assert df.attrs["units"]["e1"] == "m" and df.attrs["units"]["t"] == "s"
    assert df.attrs["scenario"] == "paper"
    assert df.attrs["seed"] == short.scenario.seed
    assert df.attrs["status"] == "completed"
    # A copy: editing the frame leaves the result as it was.
    before = short["e1"].copy()
    df["e1"] = 99.0
    assert np.array_equal(short["e1"], before)


def test_missing_pandas_or_pyarrow_says_how_to_install(tmp_path):
    # A real interpreter where neither imports (a package on the path that refuses).
    for mod in ("pandas", "pyarrow"):
        (tmp_path / mod).mkdir()
        (tmp_path / mod / "__init__.py").write_text(f"raise ImportError('no {mod} here')\n")
    code = ("import numpy as np, omms\n"
            "r = omms.SimulationResult(omms.load('paper'), np.zeros((2, 80), order='F'))\n"
            "for f in (r.to_pandas, lambda: r.to_parquet('x.parquet')):\n"
            "    try:\n        f()\n    except ImportError as e:\n        print(e)\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, cwd=tmp_path, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    hint = "pip install -e '.[data]' in the omms folder, or pip install 'pandas>=2.0' 'pyarrow>=14'"
    assert lines == [f"SimulationResult.to_pandas needs pandas: {hint}",
                     f"SimulationResult.to_parquet needs pyarrow: {hint}"]


# --------------------------------------------------------------------------- parquet


def test_parquet_round_trip_units_in_metadata(written, short):
    path = os.path.join(written, "timeseries.parquet")
    table = pq.read_table(path)                  # pyarrow itself, not omms
    assert tuple(table.column_names) == COLUMNS
    for f in table.schema:
        assert f.type == pa.float64()
        assert f.metadata[b"unit"].decode() == COLUMN_UNITS[f.name]
    meta = json.loads(table.schema.metadata[b"omms"])
    assert meta["scenario"] == "paper" and meta["seed"] == short.scenario.seed
    assert meta["status"] == "completed" and meta["stop_time"] is None
    assert meta["omms_version"] == omms.__version__
    for i, c in enumerate(COLUMNS):
        assert np.array_equal(_bits(table.column(i).to_numpy()), _bits(short[c])), c
        assert table.column(i).null_count == 0     # NaN stays NaN, not null


def test_load_run_prefers_parquet(written, short, tmp_path):
    import shutil
    d = str(tmp_path / "copy")
    shutil.copytree(written, d)
    # A CSV that does not parse: load_run never reads it when the Parquet file is there.
    with open(os.path.join(d, "timeseries.csv"), "a") as fh:
        fh.write("garbage,row\n")
    _same_run(omms.load_run(d), short)
    os.remove(os.path.join(d, "timeseries.parquet"))
    with pytest.raises(ConfigError, match="RUN_DIR: .*line 303 has 2 fields"):
        omms.load_run(d)


def test_parquet_of_other_units_is_refused(short, written, tmp_path):
    table = pq.read_table(os.path.join(written, "timeseries.parquet"))
    fields = [f.with_metadata({"unit": "mm"}) if f.name == "e1" else f for f in table.schema]
    bad = pa.Table.from_arrays(table.columns, schema=pa.schema(fields))
    import shutil
    d = str(tmp_path / "bad")
    shutil.copytree(written, d)
    pq.write_table(bad, os.path.join(d, "timeseries.parquet"))
    with pytest.raises(ConfigError, match="column e1 is in 'mm', not 'm'"):
        omms.load_run(d)


# --------------------------------------------------------------------------- load_run


def test_load_run_equals_the_run_written(written, short):
    back = omms.load_run(written)
    _same_run(back, short)
    assert back.data.flags.f_contiguous            # columns contiguous, as simulate's
    assert back.wall_time == round(short.wall_time, 3)
    assert back.completed


def test_load_run_from_csv_of_write_run(tmp_path):
    scen = sc.load("paper", ["sim.duration=3"])
    out = str(tmp_path / "run")
    write_run(scen, out, figures=False)
    assert not os.path.exists(os.path.join(out, "timeseries.parquet"))
    _same_run(omms.load_run(out), simulate(scen))


def test_load_run_of_a_run_that_stopped_early(tmp_path):
    scen = sc.load("paper", ["sim.duration=3", "sim.lost_error=0.0001"])
    out = str(tmp_path / "lost")
    summary = write_run(scen, out, figures=False, parquet=True)
    mem = simulate(scen)
    assert mem.stop_time is not None and mem.stop_time < 3.0
    assert mem.status.startswith("lost tracking at t = ")
    assert summary["stop_time_s"] == mem.stop_time
    for drop_parquet in (False, True):            # from the Parquet file, then the CSV
        if drop_parquet:
            os.remove(os.path.join(out, "timeseries.parquet"))
        back = omms.load_run(out)
        _same_run(back, mem)
        assert not back.completed
        assert back.stop_reason.startswith("lost tracking: max(|e1|")
        assert math.isclose(back.t[-1], back.stop_time)
        assert "stopped at" in repr(back) and len(repr(back)) < 200


def test_load_run_refuses_what_is_not_a_run(tmp_path, written):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ConfigError, match=r"^RUN_DIR: .*has no scenario.toml"):
        omms.load_run(str(empty))
    with pytest.raises(ConfigError, match=r"^RUN_DIR: .* is not a folder"):
        omms.load_run(str(tmp_path / "missing"))
    f = tmp_path / "file.txt"
    f.write_text("x")
    with pytest.raises(ConfigError, match=r"is not a folder"):
        omms.load_run(str(f))
    comp = tmp_path / "compare"
    comp.mkdir()
    (comp / "manifest.json").write_text(json.dumps({"kind": "compare", "scenarios": []}))
    with pytest.raises(ConfigError, match=r"holds omms compare output, not a run"):
        omms.load_run(str(comp))
    only_scen = tmp_path / "only"
    only_scen.mkdir()
    (only_scen / "scenario.toml").write_bytes(open(os.path.join(written, "scenario.toml"),
                                                    "rb").read())
    with pytest.raises(ConfigError, match=r"has no timeseries.csv"):
        omms.load_run(str(only_scen))
    (only_scen / "timeseries.csv").write_bytes(open(os.path.join(written, "timeseries.csv"),
                                                     "rb").read())
    with pytest.raises(ConfigError, match=r"has no summary.json: the run did not finish"):
        omms.load_run(str(only_scen))
    try:
        omms.load_run(str(empty))
    except ConfigError as exc:
        assert "\n" not in str(exc)


def test_load_run_warns_of_an_edited_scenario(written, tmp_path):
    import shutil
    d = tmp_path / "edited"
    shutil.copytree(written, d)
    text = (d / "scenario.toml").read_text()
    (d / "scenario.toml").write_text(text.replace('name = "paper"', 'name = "edited"', 1))
    seen = []
    back = omms.load_run(str(d), warn=seen.append)
    assert back.scenario.name == "edited"
    assert len(seen) == 1 and "was edited after the run" in seen[0]


def test_load_run_skips_a_stale_parquet(written, short, tmp_path):
    # A timeseries.parquet left by another run beside this run's CSV (an old --parquet run
    # under --force): the CSV is the run's, and load_run says so.
    import shutil
    d = tmp_path / "stale"
    shutil.copytree(written, d)
    other = simulate(sc.load("paper", ["sim.duration=1", "seed=7"]))
    other.to_parquet(str(d / "timeseries.parquet"))
    seen = []
    _same_run(omms.load_run(str(d), warn=seen.append), short)
    assert len(seen) == 1 and "timeseries.parquet is not this run's" in seen[0]
    os.remove(d / "timeseries.csv")
    with pytest.raises(ConfigError, match="timeseries.parquet is not this run's"):
        omms.load_run(str(d))


# --------------------------------------------------------------------------- metrics, plot


def test_metrics_and_claims_delegate(short):
    from omms import analysis
    # As JSON text: NaN (a metric after the transient of a 3 s run) equals itself there.
    def same(a, b):
        return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    got = short.metrics()
    assert same(got, analysis.metrics(short)) and "e1" in got
    claims = short.claims()
    assert claims and same(claims, analysis.claims(short))


def test_plot_one_panel_per_unit_and_window(short):
    from matplotlib.figure import Figure
    fig = short.plot(["e1", "e2", "e3", "u1", "u2", "X_E"], window=(0.5, 2.0))
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 3                     # m, rad, V
    ylabels = [a.get_ylabel() for a in fig.axes]
    assert ylabels == ["[m]", "[deg]", "[V]"]     # e1 beside X_E: SI; e3 alone: deg
    for a in fig.axes:
        assert a.get_xlim() == pytest.approx((0.5, 2.0))
    # The lines hold the window's samples (and one either side), in display units.
    e3 = fig.axes[1].lines[0]
    assert e3.get_label() == "e3"
    x = e3.get_xdata()
    assert x[0] <= 0.5 and x[-1] >= 2.0 and x.size <= 153
    k = int(np.searchsorted(short.t, x[0]))
    np.testing.assert_allclose(e3.get_ydata(), np.degrees(short["e3"][k:k + x.size]))
    fig.canvas.draw()                              # renders on its Agg canvas

    mm = short.plot("e1")
    assert [a.get_ylabel() for a in mm.axes] == ["[mm]"]
    np.testing.assert_allclose(mm.axes[0].lines[0].get_ydata(), short["e1"] * 1e3)
    assert len(short.plot(["nsat"]).axes[0].lines) == 1


def test_plot_unknown_signal_and_given_axes(short):
    with pytest.raises(KeyError) as exc:
        short.plot(["e1", "nope"])
    with pytest.raises(KeyError) as ref:
        short["nope"]
    assert str(exc.value) == str(ref.value)
    from matplotlib.figure import Figure
    fig = Figure()
    axes = fig.subplots(2, 1)
    assert short.plot(["u1", "tau1"], ax=axes) is fig
    assert axes[0].lines[0].get_label() == "u1" and axes[1].lines[0].get_label() == "tau1"
    with pytest.raises(ConfigError, match="ax: needs 2 Axes"):
        short.plot(["u1", "tau1"], ax=axes[0])
    with pytest.raises(ConfigError, match="window"):
        short.plot("e1", window=(2.0, 1.0))


# --------------------------------------------------------------------------- CLI


def _omms(args, **kw):
    env = dict(os.environ, MPLBACKEND="Agg", **kw.pop("env", {}))
    return subprocess.run([sys.executable, "-m", "omms.cli", *args], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=600, **kw)


def test_cli_parquet_end_to_end(tmp_path):
    out = str(tmp_path / "run")
    p = _omms(["run", "paper", "--duration", "1", "--no-figures", "--quiet", "--parquet",
               "--out", out])
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == out
    table = pq.read_table(os.path.join(out, "timeseries.parquet"))
    assert table.num_rows == 101
    assert table.schema.field("u1").metadata[b"unit"] == b"V"
    back = omms.load_run(out)
    assert back.completed and back.data.shape == (101, 80)
    mem = simulate(sc.load("paper", ["sim.duration=1.0"]))
    assert np.array_equal(_bits(back.data), _bits(mem.data))


def test_cli_parquet_without_pyarrow(tmp_path):
    shim = tmp_path / "shim"
    (shim / "pyarrow").mkdir(parents=True)
    (shim / "pyarrow" / "__init__.py").write_text("raise ImportError('no pyarrow here')\n")
    out = tmp_path / "run"
    p = _omms(["run", "paper", "--duration", "1", "--no-figures", "--quiet", "--parquet",
               "--out", str(out)], env={"PYTHONPATH": str(shim)})
    assert p.returncode == 2
    assert p.stderr.strip() == ("omms: error: --parquet: needs pyarrow: pip install -e '.[data]' "
                                "in the omms folder, or pip install 'pandas>=2.0' 'pyarrow>=14'")
    assert not out.exists()                       # checked before the run starts
