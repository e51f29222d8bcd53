"""The time of a tuning study: T trials x K seeds of full runs of a scenario (issue 14.3).

Usage::

    python benchmarks/tune.py [--trials 4] [--seeds 5] [--scenario realistic]
                              [--workers W] [--duration S] [--prune] [--json FILE]

Runs ``omms tune`` (through :func:`omms.tune.tune`, the CLI's code) into a fresh temporary
folder with no held-out validation, after warming the kernels in this process, and
prints: the wall time of the study, full runs per second, the wall time of one run alone
in this process (the floor a run costs), and the time 200 x 5 runs would take at the
measured rate (the issue's target: under 120 s on this 2-core machine). ``--prune`` runs
the study as ``omms tune --prune`` (fewer and shorter runs; the counts are printed).
``--json`` also writes these numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time

from omms import scenario as sc
from omms.sim.simulation import simulate
from omms.tune import Objective, TuneSpec, tune

#: A two-gain search of the paper's law: the platform's sliding gains.
VARY = ("controller.gains.Q=loguniform(10,200)", "controller.gains.P=loguniform(0.05,1)")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--scenario", default="realistic")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--duration", type=float, default=None,
                    help="simulated s per run (default: the path's full time)")
    ap.add_argument("--prune", action="store_true",
                    help="omms tune --prune: stop what cannot beat the best trial")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    base = sc.load(args.scenario)
    simulate(base, duration=1.0)                       # kernels loaded (and compiled once)
    t0 = time.perf_counter()
    one = simulate(base, duration=args.duration)
    t_one = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        spec = TuneSpec(base=base, trials=args.trials, out_dir=os.path.join(tmp, "study"),
                        vary=VARY, seeds=args.seeds, objective=Objective(),
                        workers=args.workers, duration=args.duration, holdout=0,
                        prune=args.prune)
        res = tune(spec, notify=lambda m: None)
        wall = time.perf_counter() - t0
    runs = args.trials * args.seeds
    rate = runs / wall
    pr = res.summary.get("pruning") or {}
    out = {"scenario": args.scenario, "trials": args.trials, "seeds": args.seeds,
           "workers": args.workers, "simulated_s_per_run": float(one.t[-1]),
           "one_run_s": round(t_one, 3), "study_wall_s": round(wall, 2),
           "prune": args.prune, "trials_pruned": pr.get("pruned_now", 0),
           "runs_started": res.summary.get("runs_now"),
           "runs_stopped_early": pr.get("stopped_runs_now", 0),
           "runs_per_s": round(rate, 3), "best_value": res.best_value,
           "extrapolated_200x5_s": round(1000 / rate, 1),
           "ideal_200x5_s": round(1000 * t_one / args.workers, 1),
           "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
    print(f"{args.trials} trials x {args.seeds} seeds of '{args.scenario}' "
          f"({out['simulated_s_per_run']:.0f} s each) on {args.workers} workers: "
          f"{wall:.1f} s, {rate:.2f} runs/s; one run alone {t_one:.2f} s")
    if args.prune:
        print(f"pruned: {out['trials_pruned']} of {args.trials} trials; "
              f"{out['runs_started']} runs started, {out['runs_stopped_early']} stopped early")
    print(f"200 x 5 = 1000 runs at this rate: {out['extrapolated_200x5_s']:.0f} s "
          f"(perfect scaling of the single run: {out['ideal_200x5_s']:.0f} s; target 120 s)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)
            fh.write("\n")
    return out


if __name__ == "__main__":
    main()
