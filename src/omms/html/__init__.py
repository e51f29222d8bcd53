"""One self-contained HTML report of a run, a batch, a comparison, a tuning study or
several runs.

``omms report RUN_DIR [RUN_DIR...] [--out FILE]`` (and ``--html`` on ``run``,
``compare``, ``batch`` and ``tune``) calls :func:`write_report`. The file works offline:
nothing is fetched from a network, and no LaTeX (MathJax) is used.

What a page holds, by the kind of folder (one module each):

run (``omms run``; :mod:`omms.html.run`)
    the scenario (name, seed, status, the resolved TOML), the claims table, the
    metrics, the Section 5.2 table of a twin run, and interactive (zoomable, plotly)
    figures of Figs. 10-27 drawn from the same declaration as the PNGs
    (omms.figures.spec: every bound, average and guide the PNGs show), the top view
    (Figs. 28-29), and, where the run has them, measured against true errors and the
    observer's disturbance estimates against the true ones.
several runs (:mod:`omms.html.runs`)
    the runs side by side (status, claims) and the same figures overlaid, one panel
    per channel, one colour per run, with the guides every run shares.
batch (``omms batch``: ``runs.csv``; :mod:`omms.html.batch`)
    the counts per status, the distribution of each metric over the completed runs
    (median, p10, p90, worst and a histogram) and the runs worst first, with their drawn
    parameters; each metric's worst run links to its row.
comparison (``omms compare``: ``comparison.json``; :mod:`omms.html.compare`)
    the comparison table and bar charts of its metrics (log scale, so that a small
    error shows beside a large one). ``omms compare`` keeps no time series; the page
    says so, and overlays the runs' signals only if run folders sit inside it or the
    runs are in memory (``omms compare --html``).
tuning study (``omms tune``: ``tune.toml`` and ``trials.csv``; :mod:`omms.html.tune`)
    the study (scenario, search space, sampler, seeds, objective, trial counts, runs/s),
    the optimisation history (objective per trial, best so far, the line at 1 below
    which every bound held; failed trials apart), the objective against each searched
    parameter, the parameters' importance, the held-out validation (tuned and untuned)
    and the trials best first. A missing ``validation.json`` or ``summary.json``, or a
    skipped importance, is said on the page.

Weight: the pages with signals (a run, several runs, a comparison with its runs) embed
plotly.js (4.8 MB, from the ``plotly`` package), for zooming into 231 s of chattering
signals; a full-length paper run (23,138 steps x 80 columns) gives a file of about 7 MB
(2.2 MB of it the figures' data). The batch, comparison and tuning pages draw their few
charts as inline SVG (:mod:`omms.html.svg`), with no script at all: a batch's 37
histogram charts about 0.3 MB, a comparison about 20 kB, a small study about 30 kB.

Units: SI, except the position errors (mm) and the angle errors and joint angles (deg),
as omms.figures' figures. The pages are jinja2 templates (``templates/``) with their CSS
and JS as files (``static/``); :mod:`omms.html.readers` reads the folders.
"""
from __future__ import annotations

import os

from ..config import ConfigError
from ..io.atomic import write_atomic
from .batch import batch_page
from .compare import compare_page
from .page import render_page
from .plots import FIGURES, MAX_POINTS, POINT_BUDGET
from .readers import FIELD, RunData, folder_kind, read_run
from .run import run_page
from .runs import runs_page
from .tune import tune_page

__all__ = ["write_report", "folder_kind", "read_run", "RunData", "PLOTS", "MAX_POINTS",
           "POINT_BUDGET", "FIELD"]

#: The figures a run page may draw (omms.figures.spec's Figs. 10-27, then the sensing
#: ones omms.figures.sensing declares): the PNGs' own declarations.
PLOTS = FIGURES


def write_report(run_dirs: list[str], out: str | None = None, results=None) -> str:
    """Write one self-contained, offline HTML report of ``run_dirs``; returns its path.

    Parameters
    ----------
    run_dirs : list of str
        One run, batch, compare or tune folder, or several run folders (overlaid).
    out : str, optional
        The HTML file to write; default ``report.html`` in the first folder.
    results : list of SimulationResult, optional
        For a compare folder: its runs, still in memory (``omms compare --html``), whose
        signals are then overlaid (the folder keeps no time series).

    Returns
    -------
    str
        The path written.

    Raises
    ------
    ConfigError
        ``RUN_DIR: reason`` for a folder that is not omms's output (or a batch, a
        comparison or a study given with other folders); ``--out: reason`` for a file that cannot
        be written.
    """
    if not run_dirs:
        raise ConfigError(FIELD, "give at least one folder")
    kinds = [folder_kind(d) for d in run_dirs]
    if len(run_dirs) > 1 and any(k != "run" for k in kinds):
        bad = next(d for d, k in zip(run_dirs, kinds) if k != "run")
        raise ConfigError(FIELD, f"{bad} is a {kinds[run_dirs.index(bad)]} folder: it can only "
                          "be reported alone (several folders must all be runs)")
    if kinds[0] == "batch":
        page = batch_page(run_dirs[0])
    elif kinds[0] == "tune":
        page = tune_page(run_dirs[0])
    elif kinds[0] == "compare":
        page = compare_page(run_dirs[0], results)
    elif len(run_dirs) == 1:
        page = run_page(read_run(run_dirs[0]))
    else:
        page = runs_page([read_run(d) for d in run_dirs])
    text = render_page(page)
    path = out if out is not None else os.path.join(run_dirs[0], "report.html")
    if os.path.isdir(path):
        raise ConfigError("--out", f"{path} is a folder (give the HTML file to write)")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise ConfigError("--out", f"{parent} is not a folder")
    try:
        write_atomic(path, text)           # no half-written report left under the name
    except OSError as exc:
        raise ConfigError("--out", f"cannot write {path}: {exc.strerror or exc}") from None
    return path
