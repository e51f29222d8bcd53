"""``omms tune``: gains searched with optuna over several seeds, validated on held-out ones
(omms.tune, docs/tuning.md)."""
from __future__ import annotations

import argparse
import os
import sys
import textwrap

from ..config import install_hint
from ..io import outdir
from .common import html_argument, html_report, parallel_arguments, require_plants, \
    scenario_arguments
from .progress import Line


def add_parser(sub) -> None:
    p = sub.add_parser(
        "tune", help="tune gains with optuna over several seeds, validate on held-out ones",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=textwrap.fill(
            "Search the --vary keys for the smallest objective (an optuna study in "
            "DIR/study.db; --trials is its total, so rerunning resumes), each trial running "
            "the scenario on seeds seed+0..seed+K-1 in parallel (as omms batch), then rerun "
            "the best gains on H held-out seeds. Writes DIR/best.toml (for omms run), "
            "trials.csv, validation.json/.md, figures/history.png, figures/importance.png, "
            f"summary.json. Needs optuna: {install_hint('tune')}.", 88),
        epilog="""objectives (minimised; docs/tuning.md):
  per run  J = max_i max_{t >= transient} |e_i| / X_i   (true e1..e6, X: Section 5.2)
             + saturation weight * fraction of control steps with an actuator clipped
             + chattering weight * chattering index (1/s: total variation per second of
               u1..u3 and tau1..tau3 after the transient over their limits, averaged)
  worst_ratio     the largest J over the K seeds (default)
  quantile_ratio  the 80 % quantile of J over the K seeds
  A run that stops early or fails makes the trial's objective 1000.
exit status: 0 done, 2 bad input (one line: omms: error: FIELD: reason).""")
    scenario_arguments(p, "realistic")
    p.add_argument("--trials", type=int, required=True, metavar="N",
                    help="the study's total number of trials")
    p.add_argument("--seeds", type=int, default=3, metavar="K",
                    help="tuning seeds per trial: seed+0..seed+K-1 (default: %(default)s)")
    p.add_argument("--vary", action="append", metavar="KEY=SPEC",
                    help="a key to search (repeatable): uniform(a,b), loguniform(a,b) (0 < a), "
                    "choice(...); KEY[i] for one component")
    p.add_argument("--objective", default="worst_ratio", metavar="NAME",
                    help="worst_ratio or quantile_ratio (default: %(default)s; below)")
    p.add_argument("--saturation-weight", type=float, default=0.5, metavar="W",
                    help="weight of the saturated fraction of the run (default: %(default)g)")
    p.add_argument("--chattering-weight", type=float, default=0.05, metavar="W",
                    help="weight of the chattering index, s (default: %(default)g)")
    p.add_argument("--transient", type=float, default=10.0, metavar="S",
                    help="errors are judged from this time on, s (default: %(default)g)")
    p.add_argument("--bounds", metavar="E1,E2,...",
                    help="the bounds the objective takes the worst of (default: "
                    "e1,e2,e3,e4,e5,e6; the validation reports all six; on the MuJoCo twin "
                    "also theta1,theta2,theta3, against the analytic plant)")
    p.add_argument("--sampler", default="tpe", metavar="NAME",
                    help="tpe or cmaes (default: %(default)s)")
    p.add_argument("--holdout", type=int, metavar="H",
                    help="held-out seeds for the best trial, after the tuning ones "
                    "(default: max(2K, 5); 0: none)")
    p.add_argument("--prune", action="store_true",
                    help="stop what cannot beat the best trial (worst_ratio only): the "
                    "seed that the best did worst on runs first, and a run stops once a "
                    "ratio passes the best objective; the trial ends PRUNED")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME_tune)")
    parallel_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress line")
    html_argument(p, "DIR")
    p.set_defaults(func=command)


def command(args) -> int:
    from .. import scenario as sc
    from ..tune import Objective, TuneSpec, tune

    bounds = {} if args.bounds is None else {
        "bounds": tuple(b.strip() for b in args.bounds.split(",") if b.strip())}
    objective = Objective(args.objective, args.saturation_weight, args.chattering_weight,
                          args.transient, **bounds)
    scen = sc.load(args.scenario, list(args.set or []))
    require_plants([scen])
    out = outdir.check_dir(args.out if args.out is not None
                           else outdir.default_dir(scen.name, "_tune"), create=False)
    line = Line(sys.stderr)
    say = line.say

    def show(p) -> None:
        best = "-" if p.best is None else f"{p.best:.4g} (trial {p.best_trial})"
        msg = (f"trial {p.done}/{p.total}  best {best}  {p.runs_per_s:.2f} runs/s"
               + (f"  {p.pruned} pruned" if args.prune else ""))
        line.show(msg, final=p.done == p.total)

    spec = TuneSpec(base=scen, trials=args.trials, out_dir=out, vary=args.vary or [],
                    seeds=args.seeds, objective=objective, sampler=args.sampler,
                    workers=args.workers, scheduler=args.scheduler, duration=args.duration,
                    holdout=args.holdout, connect_timeout=args.connect_timeout,
                    prune=args.prune)
    res = tune(spec, progress=None if args.quiet else show, notify=say)
    params = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}"
                       for k, v in res.best_params.items())
    say(f"best: trial {res.best_trial}, {objective.name} {res.best_value:.4g} ({params}); "
        f"{res.trials_run} trials run now, {res.trials_total} in the study")
    if res.validation is not None:
        ho = res.validation["holdout"]
        held = sum(res.validation["bounds_held"].values())
        un = res.validation.get("untuned_holdout")
        before = f" (untuned {un['objective']:.4g})" if un else ""
        say(f"held out (seeds {ho['seeds'][0]}..{ho['seeds'][-1]}): {objective.name} "
            f"{ho['objective']:.4g}{before}; {held}/{len(res.validation['bounds_held'])} "
            f"bounds hold ({out}/validation.md)")
    if args.html:
        html_report(out)
    print(os.path.join(out, "best.toml"))
    return 0
