"""``omms batch``: N variants of a scenario in parallel, one row of metrics each (omms.batch)."""
from __future__ import annotations

import json
import os
import sys
import time

from ..io import outdir
from ..model.kinds import RunStatus
from .common import (
    html_argument,
    html_report,
    parallel_arguments,
    require_plants,
    scenario_arguments,
)
from .progress import Line, bar


def add_parser(sub) -> None:
    p = sub.add_parser("batch", help="run N variants of a scenario in parallel",
                        description="Run N variants of a scenario into DIR/runs.csv, one row "
                        "per run. Rerun the same command to resume. Exit status: 0 every run "
                        "has a row, 1 some failed or the batch stopped (e.g. a full disk), "
                        "2 bad input or DIR in use by another batch.")
    scenario_arguments(p, "paper", "override for all runs")
    p.add_argument("--runs", type=int, required=True, metavar="N", help="number of runs")
    p.add_argument("--vary", action="append", metavar="KEY=SPEC",
                    help="vary a key (repeatable): uniform(a,b), loguniform(a,b), normal(m,s), "
                         "lognormal(m,s), "
                         "choice(...), grid(a,b,n), values(...); choice/values take numbers, "
                         "true/false and strings, quoted or bare: choice(random,binary) or "
                         "choice('random','binary'); run i also gets seed + i")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME_batch)")
    parallel_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    html_argument(p, "DIR")
    p.set_defaults(func=command)


def command(args) -> int:
    from .. import scenario as sc
    from ..batch import BatchStopped, check_options, run_batch

    # Cheap checks first: no scenario loaded, nothing printed, for a bad count.
    check_options(args.runs, args.workers, args.duration, args.connect_timeout)
    scen = sc.load(args.scenario, list(args.set or []))
    require_plants([scen])
    out = outdir.batch_dir(args.out, scen.name)
    t0 = time.perf_counter()
    line = Line(sys.stderr)
    say = line.say

    def show(done: int, total: int) -> None:
        line.show(f"runs {bar(done / total)} {done}/{total}  {time.perf_counter() - t0:6.1f} s",
                  done / total, final=done == total)

    try:
        rows = run_batch(scen, args.runs, out, vary=args.vary or [], workers=args.workers,
                         scheduler=args.scheduler, duration=args.duration,
                         connect_timeout=args.connect_timeout,
                         progress=None if args.quiet else show, notify=say)
    except BatchStopped as exc:
        say(f"batch stopped: {exc}")
        return 1
    failed = sum(1 for r in rows if r["status"] == RunStatus.FAILED)
    early = sum(1 for r in rows if RunStatus.of(r["status"]) not in (RunStatus.COMPLETED,
                                                                     RunStatus.FAILED))
    el = time.perf_counter() - t0
    say(f"{len(rows)} runs in {out}/runs.csv ({early} stopped early, {failed} failed); "
        f"{el:.1f} s" + ("; rerun the same command to try the failed ones again"
                         if failed else ""))
    # The summary run_batch wrote: where it is, and its note once (a seed sweep that is
    # one run repeated should not pass for a study).
    with open(os.path.join(out, "summary.json"), encoding="utf-8") as fh:
        note = json.load(fh).get("note")
    say(f"summary: {out}/summary.md" + (f"; {note}" if note else ""))
    if args.html:
        html_report(out)
    print(os.path.join(out, "runs.csv"))
    return 1 if failed else 0
