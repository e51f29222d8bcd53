"""The MuJoCo twin's failure modes, as a user meets them: no mujoco, no screen, a bad
MUJOCO_GL, MuJoCo's log file (omms.twin.runtime). Real processes throughout."""
import ctypes.util
import os
import subprocess
import sys

import pytest
from PIL import Image

from omms.figures.animate import FRAME_SIZE
from omms.twin.runtime import INSTALL

# `omms ...` with mujoco unimportable, as if it were not installed: None in sys.modules
# makes `import mujoco` raise ModuleNotFoundError (name 'mujoco'), as a missing package does.
NO_MUJOCO = ("import sys; sys.modules['mujoco'] = None; from omms.cli import main; "
             "sys.exit(main(sys.argv[1:]))")


def _env(**changes):
    env = dict(os.environ)
    env["MPLBACKEND"] = "Agg"
    for k, v in changes.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return env


def _omms(args, env=None, cwd=None, no_mujoco=False, timeout=300):
    cmd = [sys.executable, "-c", NO_MUJOCO] if no_mujoco else [sys.executable, "-m",
                                                                "omms.cli"]
    return subprocess.run(cmd + [str(a) for a in args], env=env or _env(), cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def _one_error(res, field):
    """The run's one error line, checked: exit 2, no traceback, ``omms: error: FIELD: ...``."""
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr, res.stderr
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("omms: error:")]
    assert len(errors) == 1, res.stderr
    others = [ln for ln in res.stderr.splitlines()
              if ln and not ln.startswith(("omms: error:", "omms: running scenario"))]
    assert others == [], res.stderr
    assert errors[0].startswith(f"omms: error: {field}: "), errors[0]
    return errors[0]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A short analytic run (what --view twin poses the model from)."""
    out = tmp_path_factory.mktemp("twin_err") / "run"
    res = _omms(["run", "paper", "--duration", "1", "--no-figures", "--quiet", "--out", out])
    assert res.returncode == 0, res.stderr
    return out


@pytest.mark.parametrize("args", [["run", "experiment"], ["run", "paper", "--set",
                                                          "plant=mujoco"]])
def test_twin_run_without_mujoco_says_what_to_install(tmp_path, args):
    # An empty kernel cache, as on a fresh machine: the error comes before any compiling
    # (no "compiling the simulation kernels" line) and before the output folder is made.
    res = _omms(args + ["--duration", "0.3", "--no-figures", "--quiet", "--out",
                        tmp_path / "o"], env=_env(OMMS_CACHE_DIR=str(tmp_path / "cold")),
                no_mujoco=True)
    line = _one_error(res, "plant")
    assert INSTALL in line and "[twin]" in line
    assert not (tmp_path / "o").exists()


def test_twin_batch_without_mujoco_says_so_before_starting(tmp_path):
    res = _omms(["batch", "experiment", "--runs", "2", "--duration", "0.3", "--quiet",
                 "--out", tmp_path / "b"], no_mujoco=True)
    line = _one_error(res, "plant")
    assert INSTALL in line
    assert not (tmp_path / "b").exists()


def test_animate_twin_without_mujoco_says_the_same(run_dir):
    res = _omms(["animate", run_dir, "--view", "twin", "--quiet"], no_mujoco=True)
    line = _one_error(res, "--view")
    assert INSTALL in line
    assert not list(run_dir.glob("animation_twin*")) and not list(run_dir.glob(".animation*"))


def _headless_env(**changes):
    """No screen, MUJOCO_GL unset unless given."""
    return _env(**{"MUJOCO_GL": None, "DISPLAY": None, "WAYLAND_DISPLAY": None,
                   "PYOPENGL_PLATFORM": None, **changes})


def test_animate_twin_without_a_screen_picks_offscreen_gl(run_dir):
    pytest.importorskip("mujoco")
    if not (ctypes.util.find_library("EGL") or ctypes.util.find_library("OSMesa")):
        pytest.skip("neither libEGL nor libOSMesa on this machine")
    # 1 s of run, a frame every 0.5 s: 3 frames.
    res = _omms(["animate", run_dir, "--view", "twin", "--speedup", "2", "--fps", "4",
                 "--quiet"], env=_headless_env())
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    gif = run_dir / "animation_twin.gif"
    assert res.stdout.strip() == str(gif)
    with Image.open(gif) as im:
        assert im.n_frames == 3 and im.size == FRAME_SIZE["twin"]
        # Rendered, not blank: the floor, the robot and the path give many colours.
        assert len(im.convert("RGB").getcolors(1 << 16) or ()) > 20


def test_animate_twin_with_an_impossible_mujoco_gl(run_dir):
    pytest.importorskip("mujoco")
    res = _omms(["animate", run_dir, "--view", "twin", "--quiet"],
                env=_headless_env(MUJOCO_GL="nonsense"))
    line = _one_error(res, "MUJOCO_GL")
    assert "'nonsense'" in line and "egl" in line


def test_twin_run_with_an_impossible_mujoco_gl(tmp_path):
    # MuJoCo checks MUJOCO_GL when imported, even for a run that never renders.
    pytest.importorskip("mujoco")
    res = _omms(["run", "experiment", "--duration", "0.3", "--no-figures", "--quiet",
                 "--out", tmp_path / "o"], env=_headless_env(MUJOCO_GL="nonsense"))
    _one_error(res, "MUJOCO_GL")


def test_animate_twin_with_an_unusable_backend(run_dir):
    # GLFW needs a display: one line on what to set, not mujoco.FatalError.
    pytest.importorskip("mujoco")
    res = _omms(["animate", run_dir, "--view", "twin", "--quiet"],
                env=_headless_env(MUJOCO_GL="glfw"))
    line = _one_error(res, "MUJOCO_GL")
    assert "MUJOCO_GL=glfw" in line and "MUJOCO_GL=egl" in line


def test_a_twin_warning_leaves_no_mujoco_log(tmp_path):
    # The experiment scenario diverges at about 1.8 s on the twin (its description says
    # so): MuJoCo warns "Nan, Inf or huge value in QACC", which by default it prints on
    # stdout and appends to MUJOCO_LOG.TXT in the current folder.
    pytest.importorskip("mujoco")
    res = _omms(["run", "experiment", "--duration", "2.5", "--no-figures", "--quiet",
                 "--out", tmp_path / "o"], cwd=tmp_path)
    assert res.returncode == 1, res.stderr
    assert "plant state diverged" in res.stderr
    warned = [ln for ln in res.stderr.splitlines() if ln.startswith("omms: MuJoCo warning:")]
    assert len(warned) == 1 and "QACC" in warned[0], res.stderr
    assert "WARNING" not in res.stdout                    # MuJoCo's own print is gone
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]
