"""Figs. 28-29 as one interactive plotly figure: the top view of one or several runs."""
from __future__ import annotations

import numpy as np
from markupsafe import escape

from ..figures.motion import robot_outline
from .page import COLOURS
from .plots import typed

__all__ = ["top_view"]


def _decimated(x: np.ndarray, points: int) -> np.ndarray:
    """Every k-th sample and the last: a smooth position trace needs no envelope."""
    step = max(1, -(-x.size // points))
    return np.append(x[::step], x[-1]) if x.size else x


def _robots(result, n: int, colour: str, tag: str, group: str) -> list[dict]:
    """The platform (triangle of wheel centres) and the arm (C, joints, E) at ``n``
    instants evenly spread over the run, as two traces (omms.figures.motion.robot_outline)."""
    r = result
    pl, am = r.scenario.robot.platform, r.scenario.robot.arm
    px, py, ax, ay = [], [], [], []
    for k in np.unique(np.linspace(0, r.t.size - 1, n).round().astype(int)):
        tri, _wheels, arm = robot_outline(r["X_C"][k], r["Y_C"][k], r["Phi_C"][k],
                                          [r[f"theta{i}"][k] for i in (1, 2, 3)],
                                          L=pl.L, r=pl.r, links=(am.L1, am.L2, am.L3))
        px += [*tri[:, 0].tolist(), float(tri[0, 0]), None]
        py += [*tri[:, 1].tolist(), float(tri[0, 1]), None]
        ax += [*arm[:, 0].tolist(), None]
        ay += [*arm[:, 1].tolist(), None]
    common = {"type": "scatter", "legendgroup": group, "hoverinfo": "skip"}
    return [dict(common, mode="lines", name=tag + "platform", x=px, y=py, fill="toself",
                 fillcolor="rgba(150,150,150,0.25)", line={"color": "#777", "width": 1}),
            dict(common, mode="lines+markers", name=tag + "arm", x=ax, y=ay,
                 line={"color": colour, "width": 1.5}, marker={"size": 4})]


def top_view(runs, points: int) -> dict:
    """Figs. 28-29: the reference point R, the end-effector E and the platform centre C
    in the world frame (m), equal scales on both axes, and the robot at a few instants.
    ``runs``: the runs (omms.html.readers.RunData)."""
    data, refs = [], []
    many = len(runs) > 1
    for j, run in enumerate(runs):
        r = run.result
        tag = f"{escape(run.label)}: " if many else ""
        group = f"run{j}" if many else None
        c_e, c_c = (COLOURS[j % len(COLOURS)],) * 2 if many else ("#d62728", "#1f77b4")
        t = _decimated(r.t, points)
        for name, label, colour, dash, width in (
                ("C", "platform centre C", c_c, "dot" if many else "solid", 1.6),
                ("E", "end-effector E", c_e, "solid", 2.5),
                ("R", "reference R", "#000000", "dash", 1.0)):
            if name == "R" and j > 0 and runs[0].result.scenario.path == r.scenario.path:
                continue                   # the same path once
            trace = {"type": "scatter", "mode": "lines", "name": tag + label,
                     "x": typed(_decimated(r[f"X_{name}"], points)),
                     "y": typed(_decimated(r[f"Y_{name}"], points)),
                     "customdata": typed(t), "legendgroup": group or name,
                     "hovertemplate": f"{label}<br>t = %{{customdata:.2f}} s<br>"
                                      "X = %{x:.4f} m<br>Y = %{y:.4f} m<extra></extra>",
                     "line": {"color": colour, "dash": dash, "width": width}}
            (refs if name == "R" else data).append(trace)
        if not many:
            data += _robots(r, 8, "#9467bd", tag, "robot")
    data += refs                           # on top: E follows R closely
    lay = {"title": {"text": "Figs. 28-29: motion, top view (world frame)", "x": 0.01,
                     "font": {"size": 15}},
           "height": 640, "margin": {"l": 70, "r": 20, "t": 50, "b": 45},
           "xaxis": {"title": {"text": "X [m]"}, "gridcolor": "#ddd"},
           "yaxis": {"title": {"text": "Y [m]"}, "scaleanchor": "x", "scaleratio": 1,
                     "gridcolor": "#ddd"},
           "hovermode": "closest", "plot_bgcolor": "#fafafa"}
    return {"id": "plot-top-view", "data": data, "layout": lay}
