"""omms animate: GIF of the top view, MP4 of the twin, from a finished run."""
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from omms.figures.animate import FRAME_SIZE, GIF_MEMORY_CAP, MAX_FRAMES, animate_run, check_gif_memory, frame_rows, load_run
from omms.cli import main
from omms.config import ConfigError
from omms.kernels.records import COLUMNS


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("anim")
    assert main(["run", "--duration", "4", "--out", str(out), "--quiet", "--no-figures"]) == 0
    return out


def test_load_run_round_trip(run_dir):
    r = load_run(str(run_dir))
    assert r.scenario.name == "paper" and r.t.size == 401
    rows = frame_rows(r.t, speedup=2.0, fps=5.0)   # a frame every 0.4 s
    assert rows[0] == 0 and len(rows) == 11


def test_top_view_gif(run_dir):
    assert main(["animate", str(run_dir), "--speedup", "4", "--fps", "5"]) == 0
    gif = run_dir / "animation_top.gif"
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 6
        assert im.size[0] >= 300


def test_twin_view_mp4(run_dir):
    pytest.importorskip("mujoco")
    pytest.importorskip("imageio_ffmpeg")
    env = dict(os.environ, MUJOCO_GL="egl")
    res = subprocess.run([sys.executable, "-m", "omms.cli", "animate", str(run_dir), "--view",
                          "twin", "--format", "mp4", "--speedup", "4", "--fps", "5"],
                         env=env, capture_output=True, text=True)
    if res.returncode != 0 and "gl" in res.stderr.lower() and "context" in res.stderr.lower():
        pytest.skip("no offscreen OpenGL on this machine")
    assert res.returncode == 0, res.stderr
    mp4 = run_dir / "animation_twin.mp4"
    data = mp4.read_bytes()
    assert data[4:8] == b"ftyp" and len(data) > 1000


def test_bad_inputs(tmp_path, capsys):
    assert main(["animate", str(tmp_path)]) == 2
    assert "has no scenario.toml" in capsys.readouterr().err
    with pytest.raises(ConfigError):
        frame_rows(np.arange(3.0), 0.0, 1.0)


# --- frames: bounds and timing ---------------------------------------------------------

def test_frames_keep_the_speed_when_closer_than_the_rows(run_dir):
    # Slow motion: a frame every 2 ms of a run sampled every 10 ms repeats rows.
    r = load_run(str(run_dir))
    rows = frame_rows(r.t, speedup=0.1, fps=50.0)
    span = r.t[-1] - r.t[0]
    assert rows.size == int(round(span / 0.002)) + 1
    assert np.all(np.diff(rows) >= 0) and rows[-1] == r.t.size - 1
    times = r.t[0] + 0.002 * np.arange(rows.size)
    # Each frame shows the first row at or after its time.
    assert np.all(r.t[rows] >= times - 1e-9)
    assert np.all(r.t[np.maximum(rows - 1, 0)][rows > 0] < times[rows > 0] - 1e-9)


def test_too_many_frames_is_refused_before_anything_is_allocated(run_dir, capsys):
    # 4 s at a frame every 1e-9 s: 4e9 frames (the old code asked numpy for them).
    assert main(["animate", str(run_dir), "--speedup", "1e-6", "--fps", "1000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("omms: error: --speedup/--fps: ")
    assert f"{MAX_FRAMES:,}" in err[0] and "4,000,000,000 frames" in err[0]
    r = load_run(str(run_dir))
    span = r.t[-1] - r.t[0]
    assert frame_rows(r.t, span, MAX_FRAMES - 1).size == MAX_FRAMES     # the most allowed
    with pytest.raises(ConfigError):
        frame_rows(r.t, span, MAX_FRAMES)


@pytest.mark.parametrize("opt", ["--speedup", "--fps"])
@pytest.mark.parametrize("value", ["0", "-2", "nan", "inf"])
def test_speedup_and_fps_must_be_finite_and_positive(run_dir, capsys, opt, value):
    assert main(["animate", str(run_dir), opt, value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"omms: error: {opt}: must be a finite"), err


def test_gif_memory_cap():
    w, h = FRAME_SIZE["top"]
    most = GIF_MEMORY_CAP // (w * h)
    assert check_gif_memory(np.arange(most), "top") == most * w * h
    # Repeated rows are one frame to Pillow (it merges them).
    assert check_gif_memory(np.repeat(np.arange(most), 3), "top") == most * w * h
    with pytest.raises(ConfigError, match="use --format mp4") as e:
        check_gif_memory(np.arange(most + 1), "top")
    assert e.value.path == "--format" and f"{most + 1:,} frames" in e.value.reason


def test_choices_and_defaults_in_help(capsys):
    with pytest.raises(SystemExit):
        main(["animate", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "--view {top,twin}" in out and "--format {gif,mp4}" in out
    assert "(default: top)" in out and "(default: 20)" in out and "(default: 10)" in out
    assert "(default: gif)" in out and "--quiet" in out
    with pytest.raises(SystemExit):
        main(["animate", "x", "--view", "side"])
    assert "invalid choice: 'side'" in capsys.readouterr().err


# --- timeseries.csv that is not whole --------------------------------------------------

def _copy_run(run_dir, dst, text):
    dst.mkdir()
    (dst / "scenario.toml").write_bytes((run_dir / "scenario.toml").read_bytes())
    (dst / "timeseries.csv").write_text(text)
    return dst


def test_torn_last_row_is_dropped_with_a_warning(run_dir, tmp_path, capsys):
    text = (run_dir / "timeseries.csv").read_text()
    lines = text.splitlines(keepends=True)
    cut = "".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2]   # the last row cut
    d = _copy_run(run_dir, tmp_path / "torn", cut)
    assert main(["animate", str(d), "--speedup", "40", "--fps", "10", "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("omms: warning: ")
    assert str(d / "timeseries.csv") in err[0] and f"line {len(lines)}" in err[0]
    assert f"the {len(lines) - 2} rows before it" in err[0]
    r = load_run(str(d), warn=lambda msg: None)
    assert r.t.size == len(lines) - 2
    assert np.array_equal(r.data, load_run(str(run_dir)).data[:-1])
    assert (d / "animation_top.gif").exists()


def test_bad_row_inside_is_named(run_dir, tmp_path, capsys):
    lines = (run_dir / "timeseries.csv").read_text().splitlines(keepends=True)
    bad = lines[:5] + ["1,2,3\n"] + lines[5:]
    d = _copy_run(run_dir, tmp_path / "bad", "".join(bad))
    assert main(["animate", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"omms: error: RUN_DIR: {d / 'timeseries.csv'}: line 6 has 3 fields, "
                   f"not {len(COLUMNS)}"]
    fields = lines[3].rstrip("\n").split(",")
    fields[4] = "x1"
    d2 = _copy_run(run_dir, tmp_path / "nan", "".join(lines[:3] + [",".join(fields) + "\n"]
                                                       + lines[4:]))
    assert main(["animate", str(d2)]) == 2
    assert f"line 4, column {COLUMNS[4]}: 'x1' is not a number" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["empty", "header", "torn header"])
def test_empty_timeseries(run_dir, tmp_path, capsys, kind):
    header = (run_dir / "timeseries.csv").read_text().splitlines(keepends=True)[0]
    text = {"empty": "", "header": header, "torn header": header[:40]}[kind]
    d = _copy_run(run_dir, tmp_path / "e", text)
    assert main(["animate", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is empty" in err[0], err


def test_other_columns_are_another_version(run_dir, tmp_path, capsys):
    d = _copy_run(run_dir, tmp_path / "v", "t,X,Y\n0,1,2\n")
    assert main(["animate", str(d)]) == 2
    assert "was written by another version of omms" in capsys.readouterr().err


# --- progress and interruption ---------------------------------------------------------

def test_progress_every_tenth_when_not_a_terminal(run_dir, capsys):
    assert main(["animate", str(run_dir), "--speedup", "2", "--fps", "5"]) == 0   # 11 frames
    err = capsys.readouterr().err.strip().splitlines()
    done = [int(ln.split()[2].split("/")[0]) for ln in err]
    assert all(ln.startswith("rendering frame ") and ln.split()[2].endswith("/11")
               for ln in err), err
    assert done == sorted(done) and done[-1] == 11 and 9 <= len(done) <= 11
    assert main(["animate", str(run_dir), "--speedup", "4", "--fps", "1", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_progress_in_place_on_a_terminal(run_dir):
    import pty
    master, slave = pty.openpty()
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-m", "omms.cli", "animate", str(run_dir),
                             "--speedup", "2", "--fps", "1"], stderr=slave,
                            stdout=subprocess.PIPE, env=env)
    os.close(slave)
    chunks = []
    while True:
        try:
            b = os.read(master, 4096)
        except OSError:          # EIO: the child closed its end
            break
        if not b:
            break
        chunks.append(b)
    os.close(master)
    assert proc.wait(timeout=120) == 0
    proc.stdout.close()
    text = b"".join(chunks).decode().replace("\r\n", "\n")
    # 3 frames on one line rewritten in place, the line ended once at the last.
    assert text == "\rrendering frame 1/3\rrendering frame 2/3\rrendering frame 3/3\n", text


def test_interrupted_animation_leaves_no_file(run_dir, tmp_path):
    d = _copy_run(run_dir, tmp_path / "int", (run_dir / "timeseries.csv").read_text())

    def ctrl_c(i, n):
        if i == 3:
            raise KeyboardInterrupt

    for fmt in ("gif", "mp4"):
        if fmt == "mp4":
            pytest.importorskip("imageio_ffmpeg")
        with pytest.raises(KeyboardInterrupt):
            animate_run(str(d), speedup=2.0, fps=5.0, fmt=fmt, progress=ctrl_c)
        assert sorted(p.name for p in d.iterdir()) == ["scenario.toml", "timeseries.csv"]
