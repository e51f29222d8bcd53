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
  ``mujoco`` and, on a machine without a screen, ``MUJOCO_GL=egl``.

Frames are taken every ``speedup / fps`` seconds of simulated time. MP4 needs
the ``imageio-ffmpeg`` package; GIF needs only Pillow.
"""
from __future__ import annotations

import os

import numpy as np

from .config import ConfigError
from .kernels.records import COLUMNS
from .scenario import load
from .simulation import SimulationResult

__all__ = ["load_run", "frame_rows", "animate_run"]


def load_run(run_dir: str) -> SimulationResult:
    """The SimulationResult stored in a run folder (scenario.toml + timeseries.csv)."""
    scen_path = os.path.join(run_dir, "scenario.toml")
    ts_path = os.path.join(run_dir, "timeseries.csv")
    for p in (scen_path, ts_path):
        if not os.path.exists(p):
            raise ConfigError("RUN_DIR", f"{run_dir} has no {os.path.basename(p)} "
                              "(give a folder written by omms run)")
    scenario = load(scen_path)
    with open(ts_path) as fh:
        header = fh.readline().strip().split(",")
    if tuple(header) != COLUMNS:
        raise ConfigError("RUN_DIR", f"{ts_path} was written by another version of omms")
    data = np.loadtxt(ts_path, delimiter=",", skiprows=1, ndmin=2)
    return SimulationResult(scenario, data)


def frame_rows(t: np.ndarray, speedup: float, fps: float) -> np.ndarray:
    """Row indices of the frames: one every ``speedup / fps`` s of simulated time."""
    if speedup <= 0 or fps <= 0:
        raise ConfigError("--speedup/--fps", "must be > 0")
    dt = speedup / fps
    times = np.arange(t[0], t[-1] + 1e-12, dt)
    return np.unique(np.clip(np.searchsorted(t, times), 0, t.size - 1))


def _top_frames(result, rows):
    """RGB frames of the top view (matplotlib, no pyplot)."""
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
    fig = Figure(figsize=(6, 6), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    frames = []
    for k in rows:
        ax.clear()
        ax.plot(px, py, "k--", lw=0.8, label="reference path")
        ax.plot(result["X_E"][:k + 1], result["Y_E"][:k + 1], "r-", lw=1.0, label="E")
        ax.plot(result["X_C"][:k + 1], result["Y_C"][:k + 1], "b-", lw=0.8, label="C")
        plat, wheels, arm = robot_outline(result["X_C"][k], result["Y_C"][k], result["Phi_C"][k],
                                          [result[f"theta{i}"][k] for i in (1, 2, 3)],
                                          pl.L, pl.r, (am.L1, am.L2, am.L3))
        ax.fill(plat[:, 0], plat[:, 1], color="0.85", ec="0.4")
        for w in wheels:
            ax.plot(w[:, 0], w[:, 1], "k-", lw=3)
        ax.plot(arm[:, 0], arm[:, 1], "-o", color="tab:purple", ms=3)
        ax.plot(result["X_R"][k], result["Y_R"][k], "kx")
        ax.set_xlim(X.min() - pad, X.max() + pad)
        ax.set_ylim(Y.min() - pad, Y.max() + pad)
        ax.set_aspect("equal")
        ax.set_xlabel("X [m]")
        ax.set_ylabel("Y [m]")
        ax.set_title(f"{s.name}  t = {result.t[k]:.1f} s")
        ax.legend(loc="upper right", fontsize="small")
        canvas.draw()
        frames.append(np.asarray(canvas.buffer_rgba())[:, :, :3].copy())
    return frames


def _twin_frames(result, rows, width=480, height=360):
    """RGB frames of the MuJoCo twin posed from the time series."""
    try:
        import mujoco
    except ImportError:
        raise ConfigError("--view", "'twin' needs mujoco (pip install -e '.[twin]')") from None
    from .twin.model import ARM_JOINTS, WHEEL_JOINTS, build_mjcf
    s = result.scenario
    path = s.path_model
    pts = np.column_stack(path.at_arclength(np.linspace(0.0, path.length, 120))[:2])
    xml = build_mjcf(s.robot, path_points=pts)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    aq = [model.jnt_qposadr[model.joint(j).id] for j in ARM_JOINTS]
    wq = [model.jnt_qposadr[model.joint(j).id] for j in WHEEL_JOINTS]
    T = s.sim.dt_control
    wheel = np.cumsum(np.stack([result[f"w{i}"] for i in (1, 2, 3)], axis=1), axis=0) * T
    renderer = mujoco.Renderer(model, height, width)
    cam = mujoco.MjvCamera()
    cam.distance, cam.elevation, cam.azimuth = 1.6, -50.0, 90.0
    frames = []
    for k in rows:
        phi = result["Phi_C"][k]
        data.qpos[0:7] = [result["X_C"][k], result["Y_C"][k], s.robot.platform.r,
                          np.cos(phi / 2), 0.0, 0.0, np.sin(phi / 2)]
        for i in range(3):
            data.qpos[aq[i]] = result[f"theta{i + 1}"][k]
            data.qpos[wq[i]] = wheel[k, i]
        mujoco.mj_forward(model, data)
        cam.lookat[:] = [result["X_C"][k], result["Y_C"][k], 0.1]
        renderer.update_scene(data, camera=cam)
        frames.append(renderer.render().copy())
    renderer.close()
    return frames


def animate_run(run_dir: str, view: str = "top", speedup: float = 20.0, fps: float = 10.0,
                fmt: str = "gif") -> str:
    """Write the animation of the run in ``run_dir``; returns the file's path."""
    if view not in ("top", "twin"):
        raise ConfigError("--view", f"must be top or twin (got {view!r})")
    if fmt not in ("gif", "mp4"):
        raise ConfigError("--format", f"must be gif or mp4 (got {fmt!r})")
    result = load_run(run_dir)
    rows = frame_rows(result.t, speedup, fps)
    frames = _top_frames(result, rows) if view == "top" else _twin_frames(result, rows)
    out = os.path.join(run_dir, f"animation_{view}.{fmt}")
    if fmt == "gif":
        from PIL import Image
        images = [Image.fromarray(f) for f in frames]
        images[0].save(out, save_all=True, append_images=images[1:], duration=1000.0 / fps,
                       loop=0)
    else:
        try:
            import imageio_ffmpeg
        except ImportError:
            raise ConfigError("--format", "mp4 needs imageio-ffmpeg "
                              "(pip install imageio-ffmpeg); gif needs nothing more") from None
        h, w = frames[0].shape[:2]
        writer = imageio_ffmpeg.write_frames(out, (w - w % 2, h - h % 2), fps=fps,
                                             macro_block_size=1)
        writer.send(None)
        for f in frames:
            writer.send(np.ascontiguousarray(f[: h - h % 2, : w - w % 2]))
        writer.close()
    return out
