"""``omms run``: one scenario, simulated, into its run folder (docs/outputs.md)."""
from __future__ import annotations

import sys

from ..config import ConfigError, install_hint
from ..io import outdir
from ..model.kinds import RunStatus
from .common import (FORCE_HELP, check_duration, html_argument, html_report, note_compile,
                     require_html, require_plants, say, scenario_arguments, source_dir, write_error)
from .progress import fraction_bar

#: A CSV above this size (bytes, estimated) gets a progress bar while it is written.
CSV_PROGRESS_BYTES = 100e6
#: Above this, the run says beforehand how large its CSV will be.
CSV_NOTE_BYTES = 1e9


def add_parser(sub) -> None:
    p = sub.add_parser("run", help="run a scenario and write its results", description=(
        "Run a scenario and write its folder (docs/outputs.md). Without --out, "
        "runs/NAME, or runs/NAME-2, -3... if that holds another run or the scenario file "
        "being rerun. Exit status: 0 completed, 1 stopped early (or an output could not be "
        "written), 2 bad input."))
    scenario_arguments(p, "paper")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME)")
    p.add_argument("--duration", type=float, metavar="S",
                     help="simulated time in s (default, or 0: the path's duration)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--figure-format", metavar="FMT[,FMT...]",
                     help="file formats of the figures: png (200 dpi), svg, pdf, "
                     "comma-separated (default: png)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    html_argument(p, "the run's folder")
    p.add_argument("--parquet", action="store_true",
                     help="also write timeseries.parquet (column units in its metadata; "
                     f"needs pyarrow: {install_hint('data')})")
    p.set_defaults(func=command)


def require_pyarrow() -> None:
    """``--parquet`` without pyarrow: its one-line error before the run starts."""
    try:
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise ConfigError("--parquet", f"needs pyarrow: {install_hint('data')}") from None


def command(args) -> int:
    from .. import scenario as sc
    from ..report import write_run
    from ..sim.simulation import run_steps

    check_duration(args.duration)
    require_html(args.html)
    if args.parquet:
        require_pyarrow()
    formats = ("png",)
    if args.figure_format is not None:   # checked before the run, like every input
        from ..figures.plotting import check_formats
        formats = check_formats(args.figure_format, "--figure-format")
    overrides = list(args.set or [])
    if args.duration is not None:
        overrides.append(f"sim.duration={args.duration!r}")
    scen = sc.load(args.scenario, overrides)
    require_plants([scen])
    steps = run_steps(scen)
    if args.out is not None:
        outdir.check_dir(args.out, create=False)
    where = args.out if args.out is not None else outdir.default_dir(scen.name)
    _mem, csv = outdir.check_size(steps, where, "--duration" if args.duration is not None
                                  else "sim.duration", figures=not args.no_figures)
    out = outdir.prepare(args.out, scen.name, "run", [scen], force=args.force,
                         source=source_dir(args.scenario), log=say)
    print(f"omms: running scenario '{scen.name}' -> {out}", file=sys.stderr)
    if csv >= CSV_NOTE_BYTES:
        say(f"{steps + 1} steps: timeseries.csv will be about {csv / 1e9:.1f} GB")
    note_compile([scen])
    show_csv = not args.quiet and csv >= CSV_PROGRESS_BYTES
    bar = None if args.quiet else fraction_bar(sys.stderr)
    try:
        summary = write_run(scen, out, figures=not args.no_figures, progress=bar,
                            write_progress=fraction_bar(sys.stderr, "writing CSV", True)
                            if show_csv else None, parquet=args.parquet,
                            figure_formats=formats)
    except OSError as exc:
        return write_error(exc, out)
    finally:
        if bar is not None:
            bar.end()
    from ..analysis import count_claims
    n = count_claims(summary["claims"])
    note = f" ({n.not_assessed} not assessed)" if n.not_assessed else ""
    print(f"omms: {summary['status']}; {summary['steps']} steps in "
          f"{summary['wall_time_s']:.1f} s; claims holding ({summary['claims_of']}): "
          f"{n.held}/{n.assessed}{note}",
          file=sys.stderr)
    if args.html:
        html_report(out)
    print(out)
    return 0 if RunStatus.of(summary["status"]) is RunStatus.COMPLETED else 1
