"""Animations of a finished run: a top view drawn from the time series, or the MuJoCo twin.

``omms animate RUN_DIR [--view top|twin] [--speedup S] [--fps F] [--format gif|mp4]``
reads ``RUN_DIR/scenario.toml`` and ``RUN_DIR/timeseries.csv`` (what ``omms run``
writes) and writes ``RUN_DIR/animation_<view>.<format>``.

* ``top``: a 2D top view from the time series: the reference path, the
  traces of E and C, and the robot (platform triangle, wheels, arm) at each frame.
  It works for any run, analytic or twin.
* ``twin``: the MuJoCo model of the robot posed from the time series (platform
  pose, joint angles, wheel angles integrated from the wheel speeds) and
  rendered offscreen, with the reference path drawn on the floor. It needs
  ``mujoco``; on a Linux machine without a screen omms sets ``MUJOCO_GL=egl``
  (or ``osmesa``) by itself when ``MUJOCO_GL`` is unset (omms.twin.runtime).

Frames are taken every ``speedup / fps`` seconds of simulated time, each showing
the first row at or after its time (a row repeats when frames are closer than the
rows, so the video keeps the speed asked for). At most :data:`MAX_FRAMES` frames;
a GIF, which Pillow holds in memory until it writes it, at most
:data:`GIF_MEMORY_CAP` bytes of frames (MP4 frames go to the file one by one).
MP4 needs the ``imageio-ffmpeg`` package; GIF needs only Pillow.
"""
from __future__ import annotations

import math
import os
import warnings

import numpy as np

from ..io.atomic import replacing
from ..config import ConfigError, install_hint
from ..scenario import load
from ..io.runio import read_csv
from ..sim.simulation import SimulationResult

__all__ = ["load_run", "frame_rows", "animate_run", "check_gif_memory", "VIEWS", "FORMATS",
           "MAX_FRAMES", "GIF_MEMORY_CAP", "FRAME_SIZE"]

VIEWS = ("top", "twin")
FORMATS = ("gif", "mp4")
#: Most frames an animation may have (10,000: 5.5 min at 30 fps; the twin renders about
#: 2-3 frames a second on a CPU, the top view about 30).
MAX_FRAMES = 10_000
#: Most bytes of frames a GIF may hold in memory (Pillow keeps one byte a pixel of every
#: distinct frame until it writes the file), 1 GiB.
GIF_MEMORY_CAP = 1 << 30
#: Frame size of each view, (width, height) in pixels.
_TOP_INCHES, _TOP_DPI = 6, 80
FRAME_SIZE = {"top": (_TOP_INCHES * _TOP_DPI, _TOP_INCHES * _TOP_DPI), "twin": (480, 360)}


def _warn(msg: str) -> None:
    warnings.warn(msg, stacklevel=3)


def load_run(run_dir: str, warn=None) -> SimulationResult:
    """The SimulationResult stored in a run folder (scenario.toml + timeseries.csv).

    Parameters
    ----------
    run_dir : str
        A folder written by ``omms run``.
    warn : callable, optional
        Called with a one-line message when the last row is cut short and dropped
        (default: :func:`warnings.warn`).

    Raises
    ------
    ConfigError
        For a missing file, an empty one, one of another version of omms, or a bad row.
    """
    scen_path = os.path.join(run_dir, "scenario.toml")
    ts_path = os.path.join(run_dir, "timeseries.csv")
    for p in (scen_path, ts_path):
        if not os.path.exists(p):
            raise ConfigError("RUN_DIR", f"{run_dir} has no {os.path.basename(p)} "
                              "(give a folder written by omms run)")
    scenario = load(scen_path)
    data = read_csv(ts_path, warn or _warn)
    return SimulationResult(scenario, data)


def frame_rows(t: np.ndarray, speedup: float, fps: float,
               max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Row index of each frame: one frame every ``speedup / fps`` s of simulated time.

    Parameters
    ----------
    t : (n,) array
        The rows' times, s, increasing.
    speedup : float
        Simulated seconds per second of video.
    fps : float
        Frames per second of video.
    max_frames : int
        The most frames accepted.

    Returns
    -------
    (frames,) int array
        Non-decreasing; a row repeats when frames are closer than the rows.

    Raises
    ------
    ConfigError
        For a speedup or fps not a finite number > 0, or more than ``max_frames`` frames.
    """
    for name, v in (("--speedup", speedup), ("--fps", fps)):
        try:
            ok = math.isfinite(v) and v > 0
        except TypeError:
            ok = False
        if not ok:
            raise ConfigError(name, f"must be a finite number > 0 (got {v!r})")
    dt = speedup / fps
    span = float(t[-1] - t[0])
    # Counted before any array is made: a tiny dt must not allocate its frames first.
    count = span / dt if dt > 0 else math.inf
    if not count < max_frames:
        raise ConfigError("--speedup/--fps", f"{span:g} s of run at a frame every {dt:.3g} s "
                          f"(speedup {speedup:g} / fps {fps:g}) is {_count(count)} frames, more "
                          f"than the {max_frames:,} allowed: raise --speedup or lower --fps")
    # 1e-9 of a frame: times that are whole multiples of dt in exact arithmetic stay in.
    n = int(math.floor(count + 1e-9)) + 1
    times = t[0] + dt * np.arange(n)
    # The row at or after each frame's time (1e-9 s: rows stored in decimal).
    return np.clip(np.searchsorted(t, times - 1e-9), 0, t.size - 1)


def _count(x: float) -> str:
    return f"{x:,.0f}" if x < 1e15 else f"{x:.3g}"


def check_gif_memory(rows: np.ndarray, view: str, cap: int = GIF_MEMORY_CAP) -> int:
    """Bytes a GIF of these frames holds in memory (one byte a pixel of each distinct
    frame); ConfigError if more than ``cap``."""
    w, h = FRAME_SIZE[view]
    distinct = int(np.count_nonzero(np.diff(rows))) + 1 if rows.size else 0
    need = distinct * w * h
    if need > cap:
        raise ConfigError("--format", f"a GIF of {distinct:,} frames of {w}x{h} pixels holds "
                          f"about {need / 2**30:.2f} GiB in memory until it is written, more "
                          f"than the {cap / 2**30:.2f} GiB allowed: use --format mp4 (written "
                          "frame by frame) or fewer frames (raise --speedup or lower --fps)")
    return need


def _top_frames(result, rows):
    """RGB frames of the top view (matplotlib, no pyplot), one per entry of ``rows``.

    The axes, the path and the legend are drawn once and only the moving artists are
    updated: clearing the axes each frame made matplotlib rebuild its ticks, 0.4 s a
    frame.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .plotting import robot_outline
    s = result.scenario
    pl, am = s.robot.platform, s.robot.arm
    path = s.path_model
    px, py, _, _ = path.at_arclength(np.linspace(0.0, path.length, 800))
    X = np.concatenate([px, result["X_C"]])
    Y = np.concatenate([py, result["Y_C"]])
    pad = pl.L + 0.05
    fig = Figure(figsize=(_TOP_INCHES, _TOP_INCHES), dpi=_TOP_DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)

    def outline(k):
        return robot_outline(result["X_C"][k], result["Y_C"][k], result["Phi_C"][k],
                             [result[f"theta{i}"][k] for i in (1, 2, 3)],
                             L=pl.L, r=pl.r, links=(am.L1, am.L2, am.L3))

    ax.plot(px, py, "k--", lw=0.8, label="reference path")
    trace_e, = ax.plot([], [], "r-", lw=1.0, label="E")
    trace_c, = ax.plot([], [], "b-", lw=0.8, label="C")
    plat0, wheels0, _ = outline(0)
    platform = ax.fill(plat0[:, 0], plat0[:, 1], color="0.85", ec="0.4")[0]
    wheels = [ax.plot([], [], "k-", lw=3)[0] for _ in wheels0]
    arm_line, = ax.plot([], [], "-o", color="tab:purple", ms=3)
    reference, = ax.plot([], [], "kx")
    ax.set_xlim(X.min() - pad, X.max() + pad)
    ax.set_ylim(Y.min() - pad, Y.max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    title = ax.set_title("")
    ax.legend(loc="upper right", fontsize="small")
    frame, shown = None, -1
    for k in rows:
        if k != shown:
            trace_e.set_data(result["X_E"][:k + 1], result["Y_E"][:k + 1])
            trace_c.set_data(result["X_C"][:k + 1], result["Y_C"][:k + 1])
            plat, wheel_xy, arm = outline(k)
            platform.set_xy(plat)
            for line, w in zip(wheels, wheel_xy):
                line.set_data(w[:, 0], w[:, 1])
            arm_line.set_data(arm[:, 0], arm[:, 1])
            reference.set_data([result["X_R"][k]], [result["Y_R"][k]])
            title.set_text(f"{s.name}  t = {result.t[k]:.1f} s")
            canvas.draw()
            frame, shown = np.asarray(canvas.buffer_rgba())[:, :, :3].copy(), k
        yield frame


def _renderer(mujoco, model, width, height):
    """MuJoCo's offscreen renderer, or a one-line ConfigError on what to set."""
    from ..twin.runtime import gl_hint
    try:
        with warnings.catch_warnings():
            # GLFW without a display warns (several lines) before MuJoCo fails.
            warnings.simplefilter("ignore")
            return mujoco.Renderer(model, height, width)
    except Exception as exc:   # noqa: BLE001 - any failure here is the OpenGL setup's
        gl = os.environ.get("MUJOCO_GL") or "unset"
        text = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        text = text.split(". ")[0].rstrip(".")[:160]
        raise ConfigError("MUJOCO_GL", f"offscreen rendering failed with MUJOCO_GL={gl} "
                          f"({text}); {gl_hint()}") from None


def _twin_setup(result):
    """The twin's model, data and renderer for ``result`` (before any frame)."""
    from ..twin.model import build_mjcf
    from ..twin.runtime import import_mujoco
    mujoco = import_mujoco("--view", "--view twin")
    s = result.scenario
    path = s.path_model
    pts = np.column_stack(path.at_arclength(np.linspace(0.0, path.length, 120))[:2])
    model = mujoco.MjModel.from_xml_string(build_mjcf(s.robot, path_points=pts))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    w, h = FRAME_SIZE["twin"]
    return mujoco, model, data, _renderer(mujoco, model, w, h)


def _twin_frames(result, rows, setup):
    """RGB frames of the MuJoCo twin posed from the time series, one per entry of ``rows``."""
    from ..twin.model import ARM_JOINTS, WHEEL_JOINTS
    mujoco, model, data, renderer = setup
    s = result.scenario
    aq = [model.jnt_qposadr[model.joint(j).id] for j in ARM_JOINTS]
    wq = [model.jnt_qposadr[model.joint(j).id] for j in WHEEL_JOINTS]
    T = s.sim.dt_control
    wheel = np.cumsum(np.stack([result[f"w{i}"] for i in (1, 2, 3)], axis=1), axis=0) * T
    cam = mujoco.MjvCamera()
    cam.distance, cam.elevation, cam.azimuth = 1.6, -50.0, 90.0
    frame, shown = None, -1
    try:
        for k in rows:
            if k != shown:
                phi = result["Phi_C"][k]
                data.qpos[0:7] = [result["X_C"][k], result["Y_C"][k], s.robot.platform.r,
                                  np.cos(phi / 2), 0.0, 0.0, np.sin(phi / 2)]
                for i in range(3):
                    data.qpos[aq[i]] = result[f"theta{i + 1}"][k]
                    data.qpos[wq[i]] = wheel[k, i]
                mujoco.mj_forward(model, data)
                cam.lookat[:] = [result["X_C"][k], result["Y_C"][k], 0.1]
                renderer.update_scene(data, camera=cam)
                frame, shown = renderer.render().copy(), k
            yield frame
    finally:
        renderer.close()


def _counted(frames, n, progress):
    try:
        for i, f in enumerate(frames, start=1):
            yield f
            if progress is not None:
                progress(i, n)
    finally:
        frames.close()           # now, not at garbage collection: it frees the renderer


def _write_gif(path, frames, fps):
    from PIL import Image
    images = (Image.fromarray(f) for f in frames)
    first = next(images)
    # Pillow pulls the rest from the generator as it goes; it keeps each distinct
    # frame (one byte a pixel) until the end, and merges repeated frames into one.
    first.save(path, format="GIF", save_all=True, append_images=images,
               duration=1000.0 / fps, loop=0)


def _write_mp4(path, frames, fps):
    import imageio_ffmpeg
    writer = None
    try:
        for f in frames:
            h, w = f.shape[:2]
            if writer is None:
                writer = imageio_ffmpeg.write_frames(path, (w - w % 2, h - h % 2), fps=fps,
                                                     macro_block_size=1)
                writer.send(None)
            writer.send(np.ascontiguousarray(f[: h - h % 2, : w - w % 2]))
    finally:
        if writer is not None:
            writer.close()


def animate_run(run_dir: str, view: str = "top", speedup: float = 20.0, fps: float = 10.0,
                *, fmt: str = "gif", progress=None, warn=None) -> str:
    """Write the animation of the run in ``run_dir``; returns the file's path.

    Parameters
    ----------
    run_dir : str
        A folder written by ``omms run``.
    view : {"top", "twin"}
    speedup : float
        Simulated seconds per second of video.
    fps : float
        Frames per second of video.
    fmt : {"gif", "mp4"}
    progress : callable, optional
        Called as ``progress(i, n)`` after frame ``i`` of ``n`` is rendered.
    warn : callable, optional
        Called with one-line warnings (default: :func:`warnings.warn`).

    Raises
    ------
    ConfigError
        For any input that cannot make an animation, before the first frame when it
        can be known then (frame count, GIF memory, a missing package, OpenGL).
    """
    if view not in VIEWS:
        raise ConfigError("--view", f"must be one of {', '.join(VIEWS)} (got {view!r})")
    if fmt not in FORMATS:
        raise ConfigError("--format", f"must be one of {', '.join(FORMATS)} (got {fmt!r})")
    if fmt == "mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ConfigError("--format", "mp4 needs imageio-ffmpeg "
                              f"({install_hint('video')}); gif needs nothing more") from None
    result = load_run(run_dir, warn=warn)
    rows = frame_rows(result.t, speedup, fps)
    if fmt == "gif":
        check_gif_memory(rows, view)
    if view == "top":
        frames = _top_frames(result, rows)
    else:
        frames = _twin_frames(result, rows, _twin_setup(result))
    frames = _counted(frames, rows.size, progress)
    out = os.path.join(run_dir, f"animation_{view}.{fmt}")
    # Written under another name and renamed when whole (omms.io.atomic.replacing): an
    # interrupted animation leaves no truncated file under the real name.
    try:
        with replacing(out) as part:
            (_write_gif if fmt == "gif" else _write_mp4)(part, frames, fps)
    except OSError as exc:
        raise ConfigError("RUN_DIR", f"cannot write {out}: "
                          f"{exc.strerror or exc}") from None
    finally:
        frames.close()
    return out
