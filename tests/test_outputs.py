"""Output folders (omms.io.outdir): bad --out paths, the default runs/NAME, whose folder a run may
write into, the run a scenario.toml reproduces, and the size of a run before it starts.

Real folders, files, processes and resource limits; a full disk is a real small tmpfs (skipped
where this process may not mount one).
"""
import json
import math
import os
import resource
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

import omms
from omms.io import outdir
from omms import report, scenario as sc
from omms.cli import main
from omms.config import ConfigError

QUICK = ["--duration", "0.3", "--quiet", "--no-figures"]


def one_error_line(capsys, field):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"omms: error: {field}: "), err
    return err[0]


# --------------------------------------------------------------------------- bad --out paths


def _bad_paths(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("not a folder\n")
    return {"a file": str(afile), "/dev/null": "/dev/null", "file/sub": str(afile / "sub"),
            "/proc/x": "/proc/x", "empty": ""}


@pytest.mark.parametrize("case", ["a file", "/dev/null", "file/sub", "/proc/x", "empty"])
@pytest.mark.parametrize("command", [
    ["run", *QUICK],
    ["compare", "paper", "paper_unknown", "--duration", "0.3", "--no-figures"],
    ["batch", "--runs", "1", "--duration", "0.3", "--quiet"],
    ["realtime", "--duration", "0.3", "--quiet", "--no-compare"],
])
def test_bad_out_is_one_line_naming_out_and_exit_2(tmp_path, capsys, monkeypatch, case, command):
    monkeypatch.chdir(tmp_path)
    path = _bad_paths(tmp_path)[case]
    assert main(command + ["--out", path]) == 2
    line = one_error_line(capsys, "--out")
    assert ("empty" in line) if case == "empty" else (path in line)
    assert not (tmp_path / "runs").exists()            # no fallback to runs/NAME
    assert (tmp_path / "afile").read_text() == "not a folder\n"


def test_a_read_only_folder_is_refused(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        assert main(["run", *QUICK, "--out", str(ro / "x")]) == 2
        assert "Read-only file system" in one_error_line(capsys, "--out")
        assert main(["run", *QUICK, "--out", str(ro)]) == 2
        assert "cannot write in" in one_error_line(capsys, "--out")
    finally:
        subprocess.run(["umount", str(ro)], check=True)


# --------------------------------------------------------------------------- the default folder


@pytest.mark.parametrize("name", ["../escaped_run", "", "a/b", "..", ".", "x\\y", "tab\tname"])
def test_default_folder_stays_one_folder_inside_runs(tmp_path, capsys, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="name"):
        outdir.default_dir(name)
    assert main(["run", *QUICK, "--set", f"name={name}"]) == 2
    one_error_line(capsys, "name")
    assert os.listdir(tmp_path) == []                  # nothing outside runs/, nor in it


def test_out_takes_any_name(tmp_path):
    # The name is only a label once the folder is given.
    out = tmp_path / "given"
    assert main(["run", *QUICK, "--set", "name=my run #1", "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["scenario"] == "my run #1"


# --------------------------------------------------------------------------- whose folder


def test_a_rerun_of_the_same_scenario_leaves_no_stale_file(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "--duration", "0.3", "--quiet", "--out", str(out)]) == 0
    figs = sorted(os.listdir(out / "figures"))
    # What an earlier run (on the twin, animated) left there.
    for stale in ("experiment.md", "animation_top.gif", "figures/fig30_e1_twin.png"):
        (out / stale).write_text("old")
    assert main(["run", *QUICK, "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == sorted(["manifest.json", "scenario.toml", "timeseries.csv",
                                              "summary.json", "claims.md"])
    assert len(figs) >= 18
    man = json.loads((out / "manifest.json").read_text())
    assert man["kind"] == "run" and man["complete"] is True
    assert man["scenarios"] == [outdir.scenario_id(sc.load(str(out / "scenario.toml")))]


def test_another_run_is_refused_and_force_removes_only_omms_files(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", *QUICK, "--set", "seed=1", "--out", str(out)]) == 0
    (out / "figures").mkdir()
    (out / "figures" / "fig13_tau.png").write_bytes(b"old figure")
    before = (out / "timeseries.csv").read_bytes()
    capsys.readouterr()
    assert main(["run", *QUICK, "--set", "seed=2", "--out", str(out)]) == 2
    line = one_error_line(capsys, "--out")
    assert "another run" in line and "--force" in line
    assert (out / "timeseries.csv").read_bytes() == before      # untouched
    (out / "notes.md").write_text("mine\n")
    (out / "figures" / "sketch.svg").write_text("<svg/>")
    assert main(["run", *QUICK, "--set", "seed=2", "--out", str(out), "--force"]) == 0
    assert sc.load(str(out / "scenario.toml")).seed == 2
    assert (out / "notes.md").read_text() == "mine\n"
    assert os.listdir(out / "figures") == ["sketch.svg"]        # omms's PNGs gone, not it


def test_a_folder_of_other_files_needs_force(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "data.csv").write_text("1,2\n")
    assert main(["run", *QUICK, "--out", str(out)]) == 2
    assert "data.csv" in one_error_line(capsys, "--out")
    assert os.listdir(out) == ["data.csv"]
    assert main(["run", *QUICK, "--out", str(out), "--force"]) == 0
    assert (out / "data.csv").read_text() == "1,2\n" and (out / "timeseries.csv").is_file()
    # A batch's folder is not a run's.
    assert outdir.holding(str(out)).foreign == ("data.csv",)


def test_rerunning_a_runs_scenario_toml_never_writes_over_that_run(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", *QUICK]) == 0
    first = tmp_path / "runs" / "paper"
    files = {f: (first / f).read_bytes() for f in os.listdir(first)}
    capsys.readouterr()
    # The README's recipe: the same numbers, in another folder.
    assert main(["run", "runs/paper/scenario.toml", "--quiet", "--no-figures"]) == 0
    cap = capsys.readouterr()
    assert cap.out.strip() == os.path.join("runs", "paper-2")
    assert "runs/paper holds the run being reproduced" in cap.err
    assert {f: (first / f).read_bytes() for f in os.listdir(first)} == files
    again = tmp_path / "runs" / "paper-2"
    assert (again / "timeseries.csv").read_bytes() == files["timeseries.csv"]
    # Into its own folder only when asked to, with --force.
    assert main(["run", "runs/paper/scenario.toml", *QUICK, "--out", "runs/paper"]) == 2
    assert "comes from" in one_error_line(capsys, "--out")
    # The default folder of another variant: the first free one, saying why.
    assert main(["run", *QUICK, "--set", "seed=7"]) == 0
    cap = capsys.readouterr()
    assert cap.out.strip() == os.path.join("runs", "paper-3")
    assert "runs/paper holds another run" in cap.err
    # The same scenario again: its own folder, replaced.
    assert main(["run", *QUICK]) == 0
    assert capsys.readouterr().out.strip() == os.path.join("runs", "paper")
    assert sorted(os.listdir(tmp_path / "runs")) == ["paper", "paper-2", "paper-3"]


def test_compare_and_run_folders_are_told_apart(tmp_path, capsys):
    run_dir, cmp_dir = tmp_path / "run", tmp_path / "cmp"
    assert main(["run", *QUICK, "--out", str(run_dir)]) == 0
    capsys.readouterr()
    args = ["compare", "paper", "paper_unknown", "--duration", "0.3", "--no-figures"]
    assert main(args + ["--out", str(run_dir)]) == 2
    assert "another run" in one_error_line(capsys, "--out")
    assert main(args + ["--out", str(cmp_dir)]) == 0
    assert main(args + ["--out", str(cmp_dir)]) == 0                 # the same comparison
    assert json.loads((cmp_dir / "manifest.json").read_text())["kind"] == "compare"
    capsys.readouterr()
    assert main(["run", *QUICK, "--out", str(cmp_dir)]) == 2
    assert "another comparison" in one_error_line(capsys, "--out")


def test_a_folder_from_before_the_manifest_is_known_by_its_scenario(tmp_path, capsys):
    out = tmp_path / "old"
    assert main(["run", *QUICK, "--out", str(out)]) == 0
    os.remove(out / "manifest.json")
    assert outdir.holding(str(out)).kind == "run"
    assert main(["run", *QUICK, "--out", str(out)]) == 0              # same scenario
    os.remove(out / "manifest.json")
    capsys.readouterr()
    assert main(["run", *QUICK, "--set", "seed=3", "--out", str(out)]) == 2
    assert "another run" in one_error_line(capsys, "--out")


def test_batch_keeps_its_own_folder_rule(tmp_path, capsys):
    out = tmp_path / "b"
    out.mkdir()
    (out / "notes.txt").write_text("x")          # not refused: batch resumes into its folder
    assert main(["batch", "--runs", "1", "--duration", "0.2", "--quiet", "--workers", "1",
                 "--out", str(out)]) == 0
    assert (out / "runs.csv").is_file() and (out / "notes.txt").read_text() == "x"


# --------------------------------------------------------------------------- size


def test_the_estimate_against_a_real_run(tmp_path):
    """Memory within [1, 1.5] x the measured peak per step; the CSV within [1, 1.3] x its size."""
    s = sc.load("paper")
    omms.simulate(s, duration=0.2)                          # kernels loaded before measuring
    peaks = []
    for d in (10.0, 20.0):
        tracemalloc.start()
        r = omms.simulate(s, duration=d)
        peaks.append((r.t.size, tracemalloc.get_traced_memory()[1]))
        tracemalloc.stop()
    (n1, p1), (n2, p2) = peaks
    per_step = (p2 - p1) / (n2 - n1)
    mem, csv = outdir.estimate_size(n2 - 1)
    assert per_step <= mem / n2 <= 1.5 * per_step
    path = tmp_path / "t.csv"
    r.to_csv(path)
    real = os.path.getsize(path)
    assert real <= csv <= 1.3 * real, (csv, real)


def test_to_csv_in_pieces_with_progress_is_the_whole_table_at_once(tmp_path):
    from omms.sim.result import CSV_CHUNK_ROWS
    r = omms.simulate(sc.load("paper"), duration=50.0)       # 5001 rows: three pieces
    seen = []
    r.to_csv(str(tmp_path / "a.csv"), seen.append)
    # The reference: numpy writing the whole table in one call.
    np.savetxt(tmp_path / "b.csv", r.data, delimiter=",", header=",".join(r.columns),
               comments="", fmt="%.17g")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)
    assert len(seen) == 1 + math.ceil(r.t.size / CSV_CHUNK_ROWS)


def _limited(tmp_path, limit, value, *args):
    """``omms run ARGS`` in a process with resource ``limit`` set to ``value`` bytes."""
    def pre():
        resource.setrlimit(limit, (value, value))
    return subprocess.run([sys.executable, "-m", "omms", "run", *args, "--out",
                           str(tmp_path / "out")], capture_output=True, text=True,
                          preexec_fn=pre, timeout=120)


def test_a_run_larger_than_the_memory_is_refused_before_it_starts(tmp_path):
    # 5e6 steps need about 4.2 GB; the process may map 3 GB (ulimit -v).
    p = _limited(tmp_path, resource.RLIMIT_AS, 3 * 2 ** 30, "--duration", "50000", "--quiet")
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("omms: error: --duration: 5,000,001 control steps")
    assert "GB of memory" in err[0]
    assert not (tmp_path / "out").exists()


def test_a_csv_over_the_file_size_limit_is_refused(tmp_path):
    p = _limited(tmp_path, resource.RLIMIT_FSIZE, 2 ** 20, "--duration", "60", "--quiet")
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and "file-size limit (ulimit -f) of 1.0 MB" in err[0]


@pytest.fixture
def tiny_disk(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    yield disk
    subprocess.run(["umount", str(disk)], check=True)


def test_a_run_larger_than_the_free_disk_is_refused(tiny_disk, capsys):
    assert main(["run", "--duration", "60", "--quiet", "--out", str(tiny_disk / "r")]) == 2
    line = one_error_line(capsys, "--duration")
    assert "free" in line and str(tiny_disk) in line
    assert os.listdir(tiny_disk) == []
    # A short run fits.
    assert main(["run", *QUICK, "--out", str(tiny_disk / "r")]) == 0


def test_a_full_disk_while_writing_is_one_line_and_exit_1(tmp_path, capsys):
    # compare writes no CSV; its figures fill a 128 kB disk.
    disk = tmp_path / "d"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=128k", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        rc = main(["compare", "paper", "paper_unknown", "--duration", "2", "--out", str(disk)])
        cap = capsys.readouterr()
        assert rc == 1
        assert cap.err.strip().splitlines()[-1].startswith("omms: error: --out: cannot write ")
        assert "No space left on device" in cap.err and "Traceback" not in cap.err
    finally:
        subprocess.run(["umount", str(disk)], check=True)



def test_force_never_follows_a_linked_figures_folder(tmp_path, capsys):
    elsewhere = tmp_path / "my_pictures"
    elsewhere.mkdir()
    (elsewhere / "holiday.png").write_bytes(b"png")
    out = tmp_path / "r"
    out.mkdir()
    (out / "figures").symlink_to(elsewhere)
    assert main(["run", *QUICK, "--out", str(out)]) == 2
    assert "figures" in one_error_line(capsys, "--out")
    assert main(["run", *QUICK, "--out", str(out), "--force"]) == 0
    assert os.listdir(elsewhere) == ["holiday.png"]
