"""Write a run's outputs: resolved scenario, time series, summary and figures."""
from __future__ import annotations

import hashlib
import json
import math
import os
import platform as _platform
import time

import numpy as np

from ..model.kinds import Plant
from .._version import __version__
from ..io import outdir
from ..analysis import claims, metrics
from ..sim.experiment import bounds_markdown, bounds_table
from ..model.path import PathSpec
from ..scenario import Scenario, dumps
from ..sim.simulation import SimulationResult, run_steps, simulate

__all__ = ["summarize", "write_run", "write_result", "claims_markdown", "EXTRAS",
           "json_safe", "json_text", "is_paper_path", "path_text", "claims_of", "claims_header"]


def json_safe(obj):
    """``obj`` with every non-finite float (NaN, +-inf) replaced by None, recursively.

    Strict JSON has no NaN or Infinity (``json.dump`` writes them by default, and strict
    parsers -- JavaScript's ``JSON.parse``, jq, Go -- refuse the file): an undefined
    number, e.g. a metric "after the transient" of a run shorter than the transient, is
    ``null``. Numpy scalars become Python ones; tuples become lists.
    """
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def json_text(obj) -> str:
    """``obj`` as strict, indented JSON text with a final newline (:func:`json_safe`)."""
    return json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n"


def is_paper_path(spec: PathSpec) -> bool:
    """Whether ``spec`` is Section 5.1's path (Fig. 9, Table 2): ``PathSpec()`` exactly."""
    return spec == PathSpec()


def _g(x: float) -> str:
    return f"{x:.4g}"


def path_text(spec: PathSpec) -> str:
    """``spec`` in one line: ``"line 0.3 m, arc r 0.3 m 90 deg, ... at 0.01 m/s"``.

    The start posture is named only when it is not Table 2's (0.4 m, 0.4 m, 0 deg).
    """
    parts = [f"line {_g(s.length)} m" if s.kind == "line"
             else f"arc r {_g(s.radius)} m {_g(s.angle_deg)} deg" for s in spec.segments]
    text = ", ".join(parts) + f" at {_g(spec.speed)} m/s"
    ref = PathSpec()
    if (spec.X0, spec.Y0, spec.heading0_deg) != (ref.X0, ref.Y0, ref.heading0_deg):
        text += (f" from ({_g(spec.X0)} m, {_g(spec.Y0)} m) heading "
                 f"{_g(spec.heading0_deg)} deg")
    return text


def claims_of(scenario: Scenario) -> str:
    """What the claims of a run of ``scenario`` are measured on: ``"Section 5.1"`` on the
    paper's path, else ``"path: ..."`` (:func:`path_text`)."""
    return "Section 5.1" if is_paper_path(scenario.path) else "path: " + path_text(scenario.path)


def claims_header(scenario: Scenario) -> str:
    """The title of ``claims.md`` (and, on another path than the paper's, a line saying so)."""
    where = claims_of(scenario)
    head = f"# Claims of {where}: scenario '{scenario.name}', seed {scenario.seed}\n\n"
    if where != "Section 5.1":
        # The paper's numbers were measured on Fig. 9's path at 0.01 m/s; the ones that
        # depend on the path (omega per segment, v_E, the total time) are judged here against
        # what this path implies (omms.analysis.steady), the bounds against the paper's.
        head += ("The path is not Section 5.1's (Fig. 9 at 0.01 m/s): the claims that depend "
                 "on the path (wheel speeds per kind of segment, v_E, the total time) are judged "
                 "against what this path implies (column 'expected'); the paper's bounds "
                 "are quoted as they are.\n\n")
    return head


def _twin_extras(result, out: str, figures: bool, summary: dict) -> None:
    """Section 5.2 on the twin: ``experiment.md``, Figs. 30-38, ``summary["experiment"]``."""
    from ..sim.experiment import experiment_figures, experiment_markdown, experiment_table
    rows, sim = experiment_table(result)
    summary["experiment"] = rows
    with open(os.path.join(out, "experiment.md"), "w") as fh:
        fh.write(f"# Section 5.2 on the twin: scenario '{result.scenario.name}'\n\n")
        fh.write(experiment_markdown(rows, result.status))
    if figures:
        summary["figures"] += experiment_figures(result, sim, os.path.join(out, "figures"))


#: What a run of each plant writes besides the common outputs: ``f(result, out, figures,
#: summary)``, which may add entries to the summary.
EXTRAS = {Plant.MUJOCO: _twin_extras}


def _law_identity(ref: str) -> dict | None:
    """``{"ref", "sha256"}`` of a law file (``controller.law``), None for a built-in law."""
    src, sep, _cls = ref.rpartition(":")
    if not sep or not src.endswith(".py") or not os.path.isfile(src):
        return None if not ref else {"ref": ref}
    with open(src, "rb") as fh:
        return {"ref": ref, "sha256": hashlib.sha256(fh.read()).hexdigest()}


def summarize(result: SimulationResult) -> dict:
    """The ``summary.json`` content of a run (SI units)."""
    scen = result.scenario
    summary = {
        "scenario": scen.name,
        "seed": scen.seed,
        "status": result.status,
        # A run that stopped early: when (simulated s) and why; null for a completed one.
        "stop_time_s": getattr(result, "stop_time", None),
        "stop_reason": getattr(result, "stop_reason", "") or None,
        "duration_s": float(result.t[-1]),
        "steps": int(result.t.size),
        "dt_control_s": scen.sim.dt_control,
        "wall_time_s": round(result.wall_time, 3),
        "omms_version": __version__,
        "python": _platform.python_version(),
        "metrics": metrics(result),
        "claims": claims(result),
        # What the claims are measured on: "Section 5.1" or "path: line 0.3 m, ...".
        "claims_of": claims_of(scen),
    }
    bounds = bounds_table(result)
    if bounds is not None:
        # Section 5.2's bounds as the robot's sensors report the errors and as they are.
        summary["section_5_2"] = bounds
    law = _law_identity(scen.controller.law)
    if law:
        summary["law"] = law      # which Python law ran, and the file's hash
    return summary


def _fmt(v) -> str:
    if v is None:
        return "not assessed"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def claims_markdown(summary: dict) -> str:
    """The claims of ``summary`` as a markdown table: the paper's value, what this run is
    judged against (the paper's bound, or the value its path implies), what it measured."""
    lines = ["| claim | paper | expected | measured | unit | holds | how it is measured |",
             "|---|---|---|---|---|---|---|"]
    for c in summary["claims"]:
        # "paper" is blank where the paper's value depends on a path that is not this one.
        cells = (c["text"], "" if c["paper"] is None else _fmt(c["paper"]),
                 _fmt(c.get("expected", c["paper"])), _fmt(c["measured"]), c["unit"],
                 _fmt(c["holds"]), c.get("note", ""))
        lines.append("| " + " | ".join(x.replace("|", "\\|") for x in cells) + " |")
    return "\n".join(lines) + "\n"


def write_run(scenario: Scenario, out: str, figures: bool = True, progress=None,
              *, write_progress=None, parquet: bool = False, figure_formats=("png",)) -> dict:
    """Simulate ``scenario`` and write its run folder ``out`` (:func:`write_result`).

    ``scenario.toml`` first, so that a run that fails leaves the scenario that failed;
    and the folder's manifest (omms.io.outdir), so that it is known as this run's.
    ``progress`` is called with the fraction simulated, ``write_progress`` with the
    fraction of timeseries.csv written; ``parquet`` writes timeseries.parquet too (needs
    pyarrow); ``figure_formats`` as in :func:`write_result`. Returns the summary dict.
    """
    run_steps(scenario)  # a run that cannot be done fails before anything is written
    os.makedirs(out, exist_ok=True)
    outdir.mark(out, "run", [scenario], complete=False)
    with open(os.path.join(out, "scenario.toml"), "w") as fh:
        fh.write(dumps(scenario))
    return write_result(simulate(scenario, progress=progress), out, figures,
                        write_progress=write_progress, parquet=parquet,
                        figure_formats=figure_formats)


def write_result(result: SimulationResult, out: str, figures: bool = True,
                 write_progress=None, *, parquet: bool = False, figure_formats=("png",)) -> dict:
    """Write a run's ``scenario.toml``, ``timeseries.csv``, ``summary.json``, ``claims.md`` and
    (optionally) ``figures/*.png`` into folder ``out``, and what :data:`EXTRAS` adds for its
    plant: on the twin (``plant = "mujoco"``) ``experiment.md`` and Figs. 30-38, the twin
    against the analytic model (omms.sim.experiment); last, the folder's manifest
    (omms.io.outdir). ``write_progress(fraction)`` follows the CSV. ``parquet``: also
    ``timeseries.parquet``, the same columns with their units in its metadata
    (:meth:`SimulationResult.to_parquet`, needs pyarrow). ``figure_formats``: the files
    of each figure, any of "png", "svg", "pdf" (omms.figures.plotting.make_figures). Returns the
    summary dict.
    """
    scenario = result.scenario
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "scenario.toml"), "w") as fh:
        fh.write(dumps(scenario))
    result.to_csv(os.path.join(out, "timeseries.csv"), write_progress)
    if parquet:
        result.to_parquet(os.path.join(out, "timeseries.parquet"))
    summary = summarize(result)
    if figures:
        from ..figures.plotting import make_figures
        t0 = time.perf_counter()
        summary["figures"] = make_figures(result, os.path.join(out, "figures"),
                                          formats=figure_formats, claims=summary["claims"])
        summary["figures_wall_time_s"] = round(time.perf_counter() - t0, 3)
    extras = EXTRAS.get(scenario.plant)
    if extras is not None:
        extras(result, out, figures, summary)
    with open(os.path.join(out, "summary.json"), "w") as fh:
        fh.write(json_text(summary))   # strict JSON: an undefined number is null
    with open(os.path.join(out, "claims.md"), "w") as fh:
        fh.write(claims_header(scenario))
        fh.write(claims_markdown(summary))
        if summary.get("section_5_2"):
            fh.write("\n" + bounds_markdown(summary["section_5_2"]))
    outdir.mark(out, "run", [scenario], complete=True)
    return summary
