"""The page of a tuning study (``omms tune``: ``tune.toml`` and ``trials.csv``): the study
(scenario, search space, sampler, seeds, objective, trial counts, runs/s), the
optimisation history (objective per trial, best so far, the line at 1 below which every
bound held; failed trials apart), the objective against each searched parameter, the
parameters' importance, the held-out validation (tuned and untuned) and the trials best
first. A missing ``validation.json`` or ``summary.json``, or a skipped importance, is
said on the page. The charts are inline SVG (omms.html.svg): a point's tooltip names its
trial and parameters, and a click goes to its row in the trials table."""
from __future__ import annotations

import os

import numpy as np
from markupsafe import Markup

from ..sim.experiment import PAPER_BOUNDS
from ..tune import FAILURE
from .batch import slug
from .page import COLOURS, Cell, Page, Section, fmt, holds_cell, number
from .readers import Study, read_study
from .svg import Axes, Chart, Ref, Series, layout

__all__ = ["tune_page", "TOP_TRIALS"]

#: Most trials in a tune page's table (best first); the rest are in trials.csv.
TOP_TRIALS = 50
#: The line at objective 1: with every weight zero, below 1 means every bound held on
#: every seed; the penalties only add, so below 1 it held in any case.
_ONE = Ref(1.0, "y", "#2ca02c", "dash", 1.5, "1: every bound held (below it)")


def _objective(t: dict) -> float | None:
    """A trial's objective, None when it has none (state FAIL, RUNNING or PRUNED)."""
    return number(t.get("objective"))


def _spans_decade(values) -> bool:
    """Whether the finite ``values`` are all positive and span more than a factor of 10
    (then a log axis shows them all)."""
    xs = [x for x in map(number, values) if x is not None]
    return bool(xs) and min(xs) > 0 and max(xs) > 10 * min(xs)


def _best_trial(trials: list[dict]) -> dict | None:
    """The trial of the smallest objective (the first of equals, as omms.tune does)."""
    done = [t for t in trials if _objective(t) is not None]
    return min(done, key=lambda t: (_objective(t), t["number"])) if done else None


def _ranked(trials: list[dict]) -> list[dict]:
    """The trials best first; those without an objective last, by number."""
    return sorted(trials, key=lambda t: (_objective(t) is None, _objective(t) or 0.0,
                                         t.get("number") or 0))


def _seeds(seeds) -> str:
    """``[3, 4, 5]`` -> "seeds 3..5", ``[1]`` -> "seed 1"."""
    s = list(seeds or [])
    if not s:
        return "no seeds"
    return f"seed {s[0]}" if len(s) == 1 else f"seeds {s[0]}..{s[-1]}"


# ----------------------------------------------------------------------------- charts

def _hover(t: dict, params: list[str]) -> str:
    v = _objective(t)
    return "\n".join([f"trial {t.get('number')} ({t.get('state')})",
                      "objective " + ("none" if v is None else f"{v:.4g}")]
                     + [f"{p} = {fmt(t.get(p), 6)}" for p in params])


def _markers(trials, x_of, study: Study, shown: set, name: str, colour: str,
             symbol: str = "circle", size: float = 8.0) -> Series:
    """One series of trials at ``(x_of(trial), objective)``; a trial without an
    objective at FAILURE. Each point links to its row of the trials table (if shown)."""
    xs = [x_of(t) for t in trials]
    return Series(name, [x if isinstance(x, str) else number(x) for x in xs],
                  [FAILURE if _objective(t) is None else _objective(t) for t in trials],
                  "markers", colour, symbol, size,
                  tips=[_hover(t, study.params) for t in trials],
                  links=[f"#trial-{t.get('number')}" if t.get("number") in shown else None
                         for t in trials])


def _trial_series(trials, x_of, study: Study, shown: set) -> list[Series]:
    """The trials as markers: objective below FAILURE (circles), scored FAILURE (a run
    failed or stopped early: red crosses), without an objective (an optuna FAIL: grey
    crosses at FAILURE), and the best trial (a star)."""
    groups: dict[str, list] = {"ok": [], "failed": [], "none": []}
    for t in trials:
        v = _objective(t)
        groups["none" if v is None else "failed" if v >= FAILURE else "ok"].append(t)
    styles = {"ok": ("trial", COLOURS[0], "circle", 8),
              "failed": (f"a run failed or stopped early ({FAILURE:g})", "#d62728", "x", 11),
              "none": (f"no objective (trial FAIL), at {FAILURE:g}", "#7f7f7f", "x-open", 11)}
    out = [_markers(ts, x_of, study, shown, *styles[k]) for k, ts in groups.items() if ts]
    best = _best_trial(trials)
    if best is not None:
        out.append(_markers([best], x_of, study, shown, f"best: trial {best['number']}",
                            "#ff7f0e", "star", 16))
    return out


def _history(study: Study, ytitle: str, shown: set) -> dict:
    """Each trial's objective, the best so far (a step line over the trials with an
    objective), the line at 1; log y when the values span more than a decade."""
    trials = sorted(study.trials, key=lambda t: t.get("number") or 0)
    series = _trial_series(trials, lambda t: t.get("number"), study, shown)
    done = [(t["number"], _objective(t)) for t in trials if _objective(t) is not None]
    if done:
        best = np.minimum.accumulate([v for _, v in done])
        series.insert(0, Series("best so far", [n for n, _ in done], [float(b) for b in best],
                                "line", "#000", width=1.5, step=True))
    ylog = _spans_decade(_objective(t) for t in trials)
    title = "Optimisation history" + (" (log scale)" if ylog else "")
    return layout(Chart("tune-history", title, [Axes(series, [_ONE], "trial", ytitle,
                                                     ylog=ylog, xint=True)], 400))


def _param(study: Study, p: str, ytitle: str, shown: set) -> dict:
    """The objective against one searched parameter; log x when its values span more
    than a decade (a loguniform gain), log y as the history."""
    series = _trial_series(study.trials, lambda t: t.get(p), study, shown)
    xlog = _spans_decade(t.get(p) for t in study.trials)
    ylog = _spans_decade(_objective(t) for t in study.trials)
    return layout(Chart(f"tune-param-{slug(p)}", f"objective against {p}",
                        [Axes(series, [_ONE], p, ytitle, xlog, ylog)], 340))


def _importance(values: dict, method: str) -> dict:
    """The importance of each parameter as horizontal bars, the largest on top."""
    names = sorted(values, key=lambda n: number(values[n]) or 0.0)
    xs = [number(values[n]) for n in names]
    s = Series("importance", xs, names, "hbars", COLOURS[0], legend=False,
               tips=[f"{n}: {fmt(x, 3)}" for n, x in zip(names, xs)])
    return layout(Chart("tune-importance", f"parameter importance, {method}",
                        [Axes([s], xlabel="importance (-)")], 120 + 40 * len(names)))


# ----------------------------------------------------------------------------- tables

def _ratio(x) -> Cell:
    """A worst error over its bound: green when the bound held (at most 1), red if not."""
    v = number(x)
    if v is None:
        return Cell("—", "na")
    return Cell(fmt(v), "yes" if v <= 1.0 else "no")


def _study_info(study: Study) -> dict:
    rec, s = study.record, study.summary or {}
    scen = rec.get("scenario", {}) if isinstance(rec.get("scenario"), dict) else {}
    obj = rec.get("objective", {}) if isinstance(rec.get("objective"), dict) else {}
    k = rec.get("seeds")
    seed0 = scen.get("seed", 0)
    tuning = s.get("seeds") or (list(range(seed0, seed0 + k)) if isinstance(k, int) else [])
    states: dict[str, int] = {}
    for t in study.trials:
        states[str(t.get("state"))] = states.get(str(t.get("state")), 0) + 1
    counts = s.get("trials") or {}
    best = _best_trial(study.trials)
    weights = (f"saturation weight {fmt(obj.get('saturation_weight'))}, chattering weight "
               f"{fmt(obj.get('chattering_weight'))} s, errors judged from "
               f"{fmt(obj.get('transient'))} s on, bounds "
               f"{', '.join(obj.get('bounds') or ('e1', 'e2', 'e3', 'e4', 'e5', 'e6'))}")
    rate = s.get("runs_per_s")
    items = [
        ("scenario", " — ".join(str(x) for x in (scen.get("name"), scen.get("description"))
                                if x)),
        ("search space", "; ".join(rec.get("vary") or s.get("search_space") or [])),
        ("sampler", " ".join(str(x) for x in (rec.get("sampler"), s.get("sampler") and
                                              f"({s['sampler']})") if x) or None),
        ("tuning seeds", f"{k} per trial: {_seeds(tuning)}" if k else None),
        ("held-out seeds", _seeds((study.validation or {}).get("holdout_seeds"))
         if study.validation else "none (no validation.json)"),
        ("objective", f"{obj.get('name', '?')} (minimised; {weights}); a trial with a run "
                      f"that fails or stops early scores {FAILURE:g}"),
        ("simulated per run", f"{fmt(rec['duration'])} s" if rec.get("duration")
         else "the scenario's duration"),
        ("trials", f"{len(study.trials)} in trials.csv ("
                   + ", ".join(f"{n} {st}" for st, n in sorted(states.items())) + ")"
                   + (f" of --trials {counts['total']}" if "total" in counts else "")
                   + (f"; {counts['run_now']} run by the last omms tune"
                      if "run_now" in counts else "")),
        ("best", None if best is None else
         f"trial {best['number']}, objective {fmt(_objective(best))}: "
         + ", ".join(f"{p} = {fmt(best.get(p), 6)}" for p in study.params)),
        ("runs", None if not s else
         f"{s.get('runs_now')} by the last omms tune in {fmt(s.get('wall_time_s'))} s"
         + (f": {rate:.3g} runs/s" if number(rate) else "")
         + (f" on {s['workers']} worker{'s' if s['workers'] != 1 else ''}"
            if isinstance(s.get("workers"), int) else "")),
        ("folder", os.path.abspath(study.folder))]
    return {"items": items, "best": None if best is None else best["number"],
            "no_summary": study.summary is None, "toml": study.toml}


def _validation(study: Study) -> dict:
    """The best trial on held-out seeds against the untuned scenario on the same seeds:
    each bound's worst ratio, and whether it holds."""
    v = study.validation
    if v is None:
        why = ("the study ran with --holdout 0" if study.summary is not None
               and study.summary.get("validation", "") is None
               else "the study ran with --holdout 0, or did not finish")
        return {"missing": why}
    tu, ho = v.get("tuning") or {}, v.get("holdout") or {}
    un = v.get("untuned_holdout")
    held = v.get("bounds_held") or {}
    cols = (tu, un or {}, ho)
    head = ["", f"tuned, tuning {_seeds(tu.get('seeds'))}",
            f"untuned, held-out {_seeds((un or ho).get('seeds'))}",
            f"tuned, held-out {_seeds(ho.get('seeds'))}", "bound", "tuned holds, held out"]
    rows = [[str(v.get("objective", "objective"))]
            + [fmt(number(c.get("objective"))) for c in cols] + ["", ""]]
    for name, bound, _scale, unit in PAPER_BOUNDS:
        if name.startswith("theta") and name not in held:
            continue                   # judged on the twin only (against the analytic plant)
        rows.append([f"worst {name} / bound"]
                    + [_ratio((c.get("ratios") or {}).get(name)) for c in cols]
                    + [f"{bound:g} {unit}", holds_cell(held.get(name))])
    for key, label in (("saturation", "saturation (fraction of steps)"),
                       ("chattering", "chattering (1/s)")):
        rows.append([label] + [fmt(number(c.get(key))) for c in cols] + ["", ""])
    rows.append(["failed runs"] + [fmt(c.get("failed_runs")) for c in cols] + ["", ""])
    gains = ", ".join(f"{k} = {fmt(x, 6)}" for k, x in (v.get("params") or {}).items())
    return {"trial": v.get("trial"), "gains": gains, "head": head, "rows": rows,
            "untuned": un is not None, "failures": "; ".join(ho.get("failures") or [])}


def _trials(study: Study) -> dict:
    ranked = _ranked(study.trials)
    shown = ranked[:TOP_TRIALS]
    names = [f"e{i}" for i in range(1, 7)] + [
        f"theta{i}" for i in range(1, 4) if any(t.get(f"theta{i}_ratio") not in (None, "")
                                                for t in study.trials)]
    head = (["trial", "state", "objective"] + list(study.params)
            + [Markup("{}<sub>{}</sub> / bound").format(n[:-1], n[-1]) for n in names]
            + ["saturation", "chattering [1/s]", "failed runs", "wall time [s]"])
    rows = []
    for t in shown:
        v = _objective(t)
        cls = "na" if v is None else "yes" if v < 1.0 else "no" if v >= FAILURE else ""
        rows.append([Cell(t.get("number"), anchor=f"trial-{t.get('number')}"),
                     str(t.get("state")), Cell(fmt(v), cls)]
                    + [fmt(t.get(p), 6) for p in study.params]
                    + [_ratio(t.get(f"{n}_ratio")) for n in names]
                    + [fmt(number(t.get(k))) for k in ("saturation", "chattering")]
                    + [fmt(t.get("failed_runs")), fmt(number(t.get("duration_s")), 3)])
    return {"head": head, "rows": rows, "failure": f"{FAILURE:g}",
            "more": len(ranked) if len(ranked) > TOP_TRIALS else None, "top": TOP_TRIALS}


def tune_page(folder: str) -> Page:
    """The page of a tuning study's folder."""
    study = read_study(folder)
    obj = study.record.get("objective") if isinstance(study.record.get("objective"),
                                                      dict) else {}
    ytitle = f"{obj.get('name', 'objective')} (-)"
    scen = (study.record.get("scenario") or {}).get("name") \
        or (study.summary or {}).get("scenario") or "?"
    shown = {t.get("number") for t in _ranked(study.trials)[:TOP_TRIALS]}
    sections = [Section("study", "Study", "study", _study_info(study))]
    charts = []
    if not study.trials:
        sections.append(Section("history", "Optimisation history", "note",
                                {"text": "trials.csv holds no trial yet."}))
    else:
        charts.append(_history(study, ytitle, shown))
        params = [_param(study, p, ytitle, shown) for p in study.params]
        charts += params
        sections.append(Section("history", "Optimisation history", "charts", {
            "charts": charts[:1], "intro": "Each trial's objective over its tuning seeds "
            "(minimised), the best so far, and the line at 1. Hover a point for its trial "
            "and parameters; click it for its row in the trials table."}))
        sections.append(Section("parameters", "Objective against each searched parameter",
                                "charts", {"charts": params, "intro": "" if params else
                                           "No searched parameter in trials.csv."}))
    imp = (study.summary or {}).get("importance")
    if isinstance(imp, dict) and isinstance(imp.get("values"), dict) and imp["values"]:
        charts.append(_importance(imp["values"], str(imp.get("method", ""))))
        sections.append(Section("importance", "Parameter importance", "charts",
                                {"charts": charts[-1:]}))
    else:
        note = (imp or {}).get("note") if isinstance(imp, dict) else None
        note = note or ("no summary.json in this folder" if study.summary is None
                        else "summary.json records no importance")
        sections.append(Section("importance", "Parameter importance", "note",
                                {"text": f"Importance: {note}."}))
    sections.append(Section("validation", "Validation on held-out seeds", "validation",
                            _validation(study)))
    sections.append(Section("trials", "Trials, best first", "trials", _trials(study)))
    return Page(f"omms tune of '{scen}'", os.path.abspath(folder), sections,
                charts=len(charts))
