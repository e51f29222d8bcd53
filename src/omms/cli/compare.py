"""``omms compare``: several scenarios run and set side by side in one table
(omms.report.compare)."""
from __future__ import annotations

import dataclasses
import os
import sys

from ..io import outdir
from .common import (FORCE_HELP, check_duration, html_argument, html_report, note_compile,
                     require_html, require_plants, say, write_error)


def add_parser(sub) -> None:
    p = sub.add_parser("compare", help="run several scenarios and compare them in one table",
                        description="Run several scenarios and write comparison.md, "
                        "comparison.json and overlaid figures. Scenarios are labelled by name; "
                        "a second, different scenario of the same name becomes NAME#2.")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                    help="built-in names or TOML files (two or more make sense)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="override a value in every scenario (repeatable)")
    p.add_argument("--out", metavar="DIR",
                    help="output folder (default: runs/compare_A_B...)")
    p.add_argument("--duration", type=float, metavar="S",
                    help="simulated time in s (default, or 0: each path's duration)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument("--no-figures", action="store_true", help="skip the overlaid figures")
    html_argument(p, "the comparison's folder")
    p.set_defaults(func=command)


def command(args) -> int:
    from .. import scenario as sc
    from ..report.compare import compare, comparison_terminal, labels
    from ..sim.simulation import run_steps

    check_duration(args.duration)
    require_html(args.html)
    scens = [sc.load(name, list(args.set or [])) for name in args.scenarios]
    require_plants(scens)
    names = labels(scens)
    for arg, s, label in zip(args.scenarios, scens, names):
        if label != s.name:
            say(f"'{label}' is {arg} (another scenario named '{s.name}')")
    steps = max(run_steps(s, args.duration) for s in scens)
    outdir.check_size(steps, None, "--duration" if args.duration is not None
                      else "sim.duration", csv=False, runs=len(scens))
    labelled = [dataclasses.replace(s, name=n) for s, n in zip(scens, names)]
    out = outdir.prepare(args.out, "compare_" + "_".join(names), "compare", labelled,
                         force=args.force, log=say)
    print(f"omms: comparing {', '.join(names)} -> {out}", file=sys.stderr)
    note_compile(scens)
    try:
        runs = [] if args.html else None
        rows = compare(scens, out, figures=not args.no_figures, duration=args.duration,
                       names=names, results=runs)
    except OSError as exc:
        return write_error(exc, out)
    print(comparison_terminal(rows), end="")
    say(f"the full table: {os.path.join(out, 'comparison.md')}")
    if args.html:
        html_report(out, runs)
    return 0
