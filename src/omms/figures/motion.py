"""Top views of the motion (Figs. 28-29): the path, the traces of E and C, the robot.

The end-effector's trace is drawn above the reference path it follows to within a
millimetre (the reference as a wide light line under it), so that both stay visible. The
robot is drawn at a few instants: in Fig. 29 at instants chosen so that no two outlines
overlap (:func:`snapshot_rows`), in Fig. 28 (20 s, a few centimetres of motion) at the
window's first and last instants.
"""
from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .draw import MAX_POINTS, new_figure, run_tag, window_note, window_rows

__all__ = ["robot_outline", "snapshot_rows", "outline_box", "motion_figure"]

_WHEEL_ANGLES = np.radians([0.0, 120.0, 240.0])  # wheel i in the platform frame
#: Candidate instants tried for the snapshots of a full run.
_CANDIDATES = 600
#: Clearance kept between two snapshots' bounding boxes, m.
SNAPSHOT_GAP = 0.02


def robot_outline(xc: float, yc: float, phi: float, theta, *, L: float, r: float,
                  links) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geometry of the robot drawn in the top view, world frame, m.

    Parameters
    ----------
    xc, yc : float
        Platform centre C (m).
    phi : float
        Platform heading Phi_C (rad).
    theta : (3,) array_like
        Joint angles theta1..3 (rad).
    L, r : float
        Wheel distance from C and wheel radius (m).
    links : (3,) array_like
        Link lengths L1..L3 (m).

    Returns
    -------
    platform : (3, 2) ndarray
        Triangle vertices = wheel centres, at angles 0, 120, 240 deg.
    wheels : (3, 2, 2) ndarray
        Each wheel as a segment of length 2 r along its rolling direction.
    arm : (4, 2) ndarray
        C, joints p1, p2 and the end-effector E.
    """
    a = _WHEEL_ANGLES + phi
    centre = np.array([xc, yc])
    platform = centre + L * np.column_stack([np.cos(a), np.sin(a)])
    roll = np.column_stack([-np.sin(a), np.cos(a)])
    wheels = np.stack([platform - r * roll, platform + r * roll], axis=1)
    ang = phi + np.cumsum(theta)
    steps = np.asarray(links, dtype=float)[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    arm = np.vstack([centre, centre + np.cumsum(steps, axis=0)])
    return platform, wheels, arm


def outline_box(outline) -> np.ndarray:
    """``(xmin, ymin, xmax, ymax)`` (m) of a :func:`robot_outline`: platform, wheels, arm."""
    pts = np.vstack([outline[0], outline[1].reshape(-1, 2), outline[2]])
    return np.concatenate([pts.min(axis=0), pts.max(axis=0)])


def _outlines(result, indices):
    pl, am = result.scenario.robot.platform, result.scenario.robot.arm
    links = (am.L1, am.L2, am.L3)
    th = np.column_stack([result[f"theta{i}"] for i in (1, 2, 3)])
    xc, yc, phi = result["X_C"], result["Y_C"], result["Phi_C"]
    return [robot_outline(xc[k], yc[k], phi[k], th[k], L=pl.L, r=pl.r, links=links)
            for k in indices]


def snapshot_rows(result, rows: slice = slice(None), max_count: int = 12,
                  gap: float = SNAPSHOT_GAP) -> list[int]:
    """Rows of ``result`` at which to draw the robot so that no two outlines overlap.

    The first instant of ``rows`` is kept, then the last if it clears it, then, in time
    order, each candidate instant (``_CANDIDATES`` evenly spread) whose bounding box
    (:func:`outline_box`, grown by ``gap`` m) clears every one kept, up to ``max_count``.

    Returns
    -------
    list of int
        Row indices into the whole result, increasing.
    """
    n = result.t.size
    idx = np.arange(n)[rows]
    if idx.size == 0:
        return []
    cand = np.unique(np.linspace(0, idx.size - 1, min(idx.size, _CANDIDATES)).round()
                     .astype(int))
    cand = idx[cand]
    boxes = np.array([outline_box(o) for o in _outlines(result, cand)])
    boxes[:, :2] -= gap / 2
    boxes[:, 2:] += gap / 2
    kept = [0]

    def clear(j):
        b = boxes[j]
        k = boxes[kept]
        return not np.any((b[0] < k[:, 2]) & (k[:, 0] < b[2]) & (b[1] < k[:, 3])
                          & (k[:, 1] < b[3]))
    order = [len(cand) - 1] + list(range(1, len(cand) - 1)) if len(cand) > 1 else []
    for j in order:
        if len(kept) >= max_count:
            break
        if clear(j):
            kept.append(j)
    return sorted(int(cand[j]) for j in kept)


def _draw_robots(ax, result, indices, faded=()) -> None:
    """Draw platform, wheels and arm at the rows ``indices`` of ``result``; the rows in
    ``faded`` lighter (an earlier instant under a later one)."""
    shapes = _outlines(result, indices)
    alpha = [0.25 if k in faded else 0.55 for k in indices]
    ax.add_collection(PolyCollection([s[0] for s in shapes], facecolors="0.85",
                                     edgecolors="0.35", alpha=None, lw=0.8, zorder=2,
                                     gid="platforms"))
    ax.collections[-1].set_alpha(alpha)
    ax.add_collection(LineCollection([w for s in shapes for w in s[1]], colors="k",
                                     lw=3.0, zorder=3, gid="wheels"))
    ax.add_collection(LineCollection([s[2] for s in shapes], colors="tab:purple",
                                     lw=1.5, zorder=4, gid="arms"))
    joints = np.vstack([s[2][1:3] for s in shapes])
    ax.plot(joints[:, 0], joints[:, 1], "o", color="tab:purple", ms=2.5, zorder=5)
    t, xc, yc = result.t, result["X_C"], result["Y_C"]
    for k in indices:
        ax.annotate(f"{t[k]:.0f} s", (xc[k], yc[k]), ha="center", va="center", fontsize=8,
                    color="0.15", zorder=6,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.75))


def motion_figure(result, title: str, window: float | None, snapshots: str = "spread"):
    """Top view of the first ``window`` s (whole run for ``None``), in m.

    Draws the part of the reference path that R covers in the window, the traces of E
    and C, and the robot: at non-overlapping instants (``snapshots="spread"``,
    :func:`snapshot_rows`) or at the window's first and last instants (``"ends"``).
    Returns the matplotlib Figure.
    """
    rows = window_rows(result.t, window)
    t = result.t[rows]
    path = result.scenario.path_model
    s_end = min(path.length, result.scenario.path.speed * max(float(t[-1]), 0.0))
    px, py, _, _ = path.at_arclength(np.linspace(0.0, s_end, 2000))  # the part R covered
    fig, (ax,), _ = new_figure(1, width=7.5, height=7.5)
    # The reference wide and light under the E trace, which follows it to within a mm.
    ax.plot(px, py, color="0.7", lw=4.5, solid_capstyle="round", zorder=1.5,
            label="reference path", gid="reference")
    for name, label, colour, z, lw in (("C", "platform centre C", "tab:blue", 3.5, 1.6),
                                       ("E", "end-effector E", "tab:red", 5.5, 1.2)):
        x, y = result[f"X_{name}"][rows], result[f"Y_{name}"][rows]
        step = max(1, x.size // MAX_POINTS)   # a smooth position trace: plain decimation
        ax.plot(np.append(x[::step], x[-1]), np.append(y[::step], y[-1]), color=colour,
                lw=lw, zorder=z, label=label, gid=f"trace_{name}")
    ax.plot(result["X_R"][rows][-1:], result["Y_R"][rows][-1:], "kx", ms=7, zorder=6,
            label="R at the last instant")
    if snapshots == "ends":
        last = rows.stop - 1 if rows.stop is not None else t.size - 1
        idx = sorted({0, last})
        faded = (0,) if len(idx) > 1 else ()
    else:
        idx, faded = snapshot_rows(result, rows), ()
    _draw_robots(ax, result, idx, faded)
    handles, labels = ax.get_legend_handles_labels()
    handles += [Patch(facecolor="0.85", edgecolor="0.35", alpha=0.55),
                Line2D([], [], color="k", lw=3.0), Line2D([], [], color="tab:purple", lw=1.5)]
    labels += ["platform (time at C)", "wheels", "arm"]
    ax.legend(handles, labels, loc="best", fontsize="small", framealpha=0.85)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.grid(True, alpha=0.4)
    ax.set_title(f"{title}{window_note(t, window)}  {run_tag(result)}")
    return fig
