"""``omms report``: one self-contained HTML page of run, batch, compare or tune folders
(omms.html)."""
from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="write one self-contained HTML report of a run, a "
                        "batch, a comparison, a tuning study or several runs",
                        description="Write one HTML file that works offline, nothing fetched: "
                        "for a run folder the scenario, the claims and interactive plots "
                        "(plotly.js embedded) of every figure's signals with the bounds, "
                        "averages and guides its PNG draws, and the top view; for several run "
                        "folders their signals overlaid; for a batch folder the distribution "
                        "of each metric and the worst runs, for a comparison its table, for a "
                        "tuning study (omms tune) its history, parameters, importance and "
                        "validation, as inline SVG charts without plotly.js (tens to hundreds "
                        "of kB). Prints the file's path.")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                    help="a folder written by omms run, batch or compare; or several run "
                    "folders (overlaid)")
    p.add_argument("--out", metavar="FILE",
                    help="the HTML file (default: report.html in the first RUN_DIR)")
    p.set_defaults(func=command)


def command(args) -> int:
    from ..html import write_report
    print(write_report(args.run_dirs, args.out))
    return 0
