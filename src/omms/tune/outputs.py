"""A study's outputs: ``best.toml``, ``trials.csv``, the validation, the figures, the summary.

Written by :func:`write_outputs` at the end of :func:`omms.tune.tune`, under the study's
outputs lock, each atomically (omms.io.atomic.write_atomic):

``best.toml``
    The scenario with the best trial's parameters (named ``NAME_tuned``), for ``omms run``.
``trials.csv``
    One row per trial: number, state, objective, the parameters, the ratios, saturation,
    chattering, failed runs, duration (and ``lower_bound`` in a study with ``--prune``).
``validation.json``, ``validation.md``
    The best trial and the untuned scenario on the held-out seeds (reused when the best
    trial, its gains and the seeds are those of the file already there).
``figures/history.png``, ``figures/importance.png``
    The optimisation history; the parameters' importance (fANOVA with scikit-learn, else
    optuna's PED-ANOVA; skipped below :data:`MIN_IMPORTANCE_TRIALS` complete trials).
``summary.json``
    The study in numbers.
"""
from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import os
from dataclasses import dataclass

import numpy as np

from ..config import one_line
from ..io.atomic import write_atomic
from ..scenario import Scenario, dumps
from .objective import BOUNDS, FAILURE, JOINT_BOUNDS, QUANTILE, Objective, evaluation
from .runs import Runner, TrialRun
from .space import scenario_of
from .spec import TuneSpec
from .study import StudyStats, best_trial

__all__ = ["MIN_IMPORTANCE_TRIALS", "TuneResult", "write_outputs", "write_trials",
           "validation_markdown"]

#: Fewest complete trials for an importance plot.
MIN_IMPORTANCE_TRIALS = 5


@dataclass(frozen=True, kw_only=True)
class TuneResult:
    """What :func:`omms.tune.tune` did: the folder, trials run now and in all, the best and
    validation (validation.json's content, None without held-out seeds), summary.json's."""

    out_dir: str
    trials_run: int
    trials_total: int
    best_trial: int
    best_value: float
    best_params: dict
    validation: dict | None
    summary: dict


def write_outputs(study, *, spec: TuneSpec, runner: Runner, stats: StudyStats,
                  wall: float) -> TuneResult:
    """Write the outputs of a study that has a complete trial (module docstring); ``wall``:
    the seconds this process spent on it, ``stats`` what it did."""
    from optuna.trial import TrialState as TS
    base, out_dir, say = spec.base, spec.out_dir, runner.say
    best = best_trial(study)
    all_t = study.get_trials(deepcopy=False)
    best_scen = scenario_of(base, spec.space, best.params)
    tuned = dataclasses.replace(
        best_scen, name=f"{base.name}_tuned",
        description=(f"{base.description} -- tuned by omms tune: trial {best.number}, "
                     f"{spec.objective.name} {best.value:.4g} on seeds {base.seed}.."
                     f"{base.seed + spec.seeds - 1}").strip(" -"))
    write_atomic(os.path.join(out_dir, "best.toml"), dumps(tuned).encode())
    write_trials(os.path.join(out_dir, "trials.csv"), all_t, spec.space)
    fig_dir = os.path.join(out_dir, "figures")
    os.makedirs(fig_dir, exist_ok=True)
    _history_figure(all_t, os.path.join(fig_dir, "history.png"), spec.objective)
    importance = _importance(study, os.path.join(fig_dir, "importance.png"))
    if "note" in importance:
        say(f"importance: {importance['note']}")
    tuning_eval = {k: best.user_attrs.get(k) for k in ("ratios", "saturation", "chattering",
                                                       "failed_runs", "values")}
    tuning_eval["objective"] = best.value
    tuning_eval["seeds"] = spec.tuning_seeds
    validation = None
    runs = stats.runs
    if spec.holdout:
        validation = _validate(best, best_scen, spec=spec, runner=runner,
                               tuning_eval=tuning_eval)
        runs += validation.pop("_runs", 0)
    counts = {s.name: sum(1 for t in all_t if t.state == s) for s in TS}
    summary = {
        "scenario": base.name, "out": out_dir, "sampler": study.sampler.__class__.__name__,
        "objective": dataclasses.asdict(spec.objective) | {"failure": FAILURE,
                                                           "quantile": QUANTILE},
        "search_space": [str(p.spec) for p in spec.space],
        "seeds": tuning_eval["seeds"], "duration_s": spec.duration,
        "trials": {"total": spec.trials, "in_study": len(all_t), "run_now": stats.ran,
                   **{k.lower(): v for k, v in counts.items() if v}},
        "best": {"trial": best.number, "value": best.value, "params": best.params,
                 "ratios": best.user_attrs.get("ratios")},
        "validation": None if validation is None else {
            "seeds": validation["holdout"]["seeds"],
            "objective": validation["holdout"]["objective"],
            "untuned_objective": (validation.get("untuned_holdout") or {}).get("objective"),
            "bounds_held": validation["bounds_held"]},
        "importance": importance,
        "pruning": {"prune": spec.prune, "pruned_now": stats.pruned,
                    "stopped_runs_now": stats.cut_runs},
        "runs_now": runs, "wall_time_s": wall,
        "runs_per_s": runs / wall if wall > 0 and runs else None,
        "workers": runner.workers,
    }
    write_atomic(os.path.join(out_dir, "summary.json"),
                 (json.dumps(summary, indent=2, default=str) + "\n").encode())
    return TuneResult(out_dir=out_dir, trials_run=stats.ran, trials_total=len(all_t),
                      best_trial=best.number, best_value=best.value,
                      best_params=dict(best.params), validation=validation, summary=summary)


def write_trials(path: str, all_t, params) -> None:
    """``trials.csv`` of the trials ``all_t`` of a study searching ``params``."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = [p.name for p in params]
    # The joint angles' columns only where a trial judged them (a study on the twin).
    bounds = [b[0] for b in BOUNDS] + [b[0] for b in JOINT_BOUNDS if any(
        b[0] in (t.user_attrs.get("ratios") or {}) for t in all_t)]
    lb = any("lower_bound" in t.user_attrs for t in all_t)      # a study with --prune
    w.writerow(["number", "state", "objective", *names, *[f"{b}_ratio" for b in bounds],
                "saturation", "chattering", "failed_runs", "duration_s",
                *(["lower_bound"] if lb else [])])
    for t in all_t:
        r = t.user_attrs.get("ratios") or {}
        dur = (t.datetime_complete - t.datetime_start).total_seconds() \
            if t.datetime_complete and t.datetime_start else ""
        w.writerow([t.number, t.state.name, "" if t.value is None else repr(t.value),
                    *[t.params.get(n, "") for n in names],
                    *["" if r.get(b) is None else repr(r[b]) for b in bounds],
                    t.user_attrs.get("saturation", ""), t.user_attrs.get("chattering", ""),
                    t.user_attrs.get("failed_runs", ""), dur,
                    *([repr(t.user_attrs["lower_bound"]) if "lower_bound" in t.user_attrs
                       else ""] if lb else [])])
    write_atomic(path, buf.getvalue().encode())


def _history_figure(all_t, path: str, objective: Objective) -> None:
    from matplotlib.figure import Figure
    from optuna.trial import TrialState as TS
    done = [t for t in all_t if t.state == TS.COMPLETE]
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    if done:
        n = [t.number for t in done]
        v = [t.value for t in done]
        ok = [x < FAILURE for x in v]
        ax.plot([a for a, k in zip(n, ok) if k], [b for b, k in zip(v, ok) if k], "o",
                ms=4, label="trial")
        if not all(ok):
            ax.plot([a for a, k in zip(n, ok) if not k], [FAILURE] * (len(ok) - sum(ok)),
                    "x", color="tab:red", label=f"failed run ({FAILURE:g})")
        cut = [t for t in all_t if t.state == TS.PRUNED and "lower_bound" in t.user_attrs]
        if cut:
            ax.plot([t.number for t in cut],
                    [min(t.user_attrs["lower_bound"], FAILURE) for t in cut], "v", ms=3,
                    color="0.6", label="pruned (its lower bound)")
        ax.step(n, np.minimum.accumulate(v), where="post", color="k", label="best so far")
        if max(v) / max(min(v), 1e-12) > 20:
            ax.set_yscale("log")
    ax.axhline(1.0, color="tab:green", lw=0.8, ls="--", label="every bound just held")
    ax.set_xlabel("trial")
    ax.set_ylabel(f"{objective.name} (-)")
    ax.set_title("optimisation history")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)


def _importance(study, path: str) -> dict:
    """The parameters' importance (fANOVA, or PED-ANOVA without scikit-learn) and its plot."""
    from matplotlib.figure import Figure
    from optuna import importance as imp
    from optuna.trial import TrialState as TS
    done = study.get_trials(deepcopy=False, states=(TS.COMPLETE,))
    if len(done) < MIN_IMPORTANCE_TRIALS:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        return {"note": f"skipped: {len(done)} complete trials, fewer than "
                        f"{MIN_IMPORTANCE_TRIALS}"}
    try:
        import sklearn  # noqa: F401
        evaluator, method = imp.FanovaImportanceEvaluator(seed=0), "fANOVA"
    except ImportError:
        evaluator, method = imp.PedAnovaImportanceEvaluator(), \
            "PED-ANOVA (fANOVA needs scikit-learn)"
    try:
        values = imp.get_param_importances(study, evaluator=evaluator)
    except Exception as exc:  # noqa: BLE001 -- e.g. all values equal: the study stands
        return {"note": f"skipped: {method} failed ({one_line(exc)})"}
    fig = Figure(figsize=(7, 0.5 + 0.4 * max(len(values), 1)), layout="constrained")
    ax = fig.add_subplot()
    names = list(values)[::-1]
    ax.barh(names, [values[n] for n in names])
    ax.set_xlabel("importance (-)")
    ax.set_title(f"parameter importance, {method}")
    fig.savefig(path, dpi=120)
    return {"method": method, "values": {k: float(v) for k, v in values.items()}}


def _validate(best, best_scen: Scenario, *, spec: TuneSpec, runner: Runner,
              tuning_eval: dict) -> dict:
    """The best trial on the held-out seeds (reused from validation.json when it is the
    same trial, gains and seeds); with ``_runs``, the runs it took now."""
    say, objective = runner.say, spec.objective
    path = os.path.join(spec.out_dir, "validation.json")
    hold = spec.holdout_seeds
    key = {"trial": best.number, "params": best.params, "holdout_seeds": hold}
    if os.path.exists(path):
        with contextlib.suppress(OSError, ValueError):
            with open(path, encoding="utf-8") as fh:
                old = json.load(fh)
            if {k: old.get(k) for k in key} == json.loads(json.dumps(key)):
                say(f"validation: the best trial's held-out runs are in {path} already")
                return old
    holdout = spec.holdout
    say(f"validation: trial {best.number} and the untuned scenario on {holdout} held-out "
        f"seeds {hold[0]}..{hold[-1]}")
    # The scenario's own gains on the same seeds: before and after tuning, side by side.
    jobs = [TrialRun(scenario=dataclasses.replace(sc, seed=s), run=i + j * holdout, drawn={},
                     duration=spec.duration, transient=objective.transient)
            for j, sc in enumerate((best_scen, spec.base)) for i, s in enumerate(hold)]
    rows = list(runner.run(jobs))
    ev = evaluation([r for r in rows if r["run"] < holdout], objective)
    ev_base = evaluation([r for r in rows if r["run"] >= holdout], objective)
    held = {b: (ev["ratios"][b] is not None and ev["ratios"][b] <= 1.0) for b in ev["ratios"]}
    out = {**key, "objective": objective.name, "tuning": tuning_eval, "holdout": ev,
           "untuned_holdout": ev_base, "bounds_held": held}
    write_atomic(path, (json.dumps(out, indent=2) + "\n").encode())
    write_atomic(os.path.join(spec.out_dir, "validation.md"),
                 validation_markdown(out).encode())
    return {**out, "_runs": len(rows)}


def validation_markdown(v: dict) -> str:
    """``validation.md`` of validation.json's content ``v``."""
    tu, ho = v["tuning"], v["holdout"]
    un = v.get("untuned_holdout") or {"ratios": {}, "failed_runs": None}

    def f(x):
        return "-" if x is None else f"{x:.4g}"
    seeds = f"{tu['seeds'][0]}..{tu['seeds'][-1]}"
    hseeds = f"{ho['seeds'][0]}..{ho['seeds'][-1]}" if ho["seeds"] else "-"
    lines = [f"# Validation of trial {v['trial']} on held-out seeds", "",
             "Gains: " + ", ".join(f"`{k} = {x:.6g}`" if isinstance(x, float) else
                                   f"`{k} = {x}`" for k, x in v["params"].items()), "",
             f"| | tuned, tuning seeds {seeds} | untuned, held-out seeds {hseeds} | "
             f"tuned, held-out seeds {hseeds} | bound | tuned holds held out |",
             "|---|---|---|---|---|---|",
             f"| {v['objective']} | {f(tu['objective'])} | {f(un.get('objective'))} | "
             f"{f(ho['objective'])} | | |"]
    for name, bound, _scale, unit in BOUNDS + JOINT_BOUNDS:
        if name not in v["bounds_held"]:
            continue                            # a joint angle, on the analytic plant
        ht = (tu.get("ratios") or {}).get(name)
        hh = ho["ratios"].get(name)
        hu = un["ratios"].get(name)
        lines.append(f"| worst {name} / bound | {f(ht)} | {f(hu)} | {f(hh)} | {bound} {unit} | "
                     f"{'yes' if v['bounds_held'][name] else 'no'} |")
    lines += [f"| saturation (fraction) | {f(tu.get('saturation'))} | "
              f"{f(un.get('saturation'))} | {f(ho.get('saturation'))} | | |",
              f"| chattering (1/s) | {f(tu.get('chattering'))} | "
              f"{f(un.get('chattering'))} | {f(ho.get('chattering'))} | | |",
              f"| failed runs | {tu.get('failed_runs')} | {un.get('failed_runs')} | "
              f"{ho['failed_runs']} | | |", "",
              "Ratios are max |e_i| after the transient (true errors) over Section 5.2's bound; "
              "below 1 the bound holds on every seed. The untuned column is the study's "
              "scenario with its own gains on the same held-out seeds."
              + (" The joint angles' ratios are max |theta_i - theta_i,sim| after the "
                 "transient, theta_i,sim from the analytic plant on the same seed."
                 if any(k.startswith("theta") for k in v["bounds_held"]) else ""), ""]
    if ho.get("failures"):
        lines += ["Held-out failures: " + "; ".join(ho["failures"]), ""]
    return "\n".join(lines)
