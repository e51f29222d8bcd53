"""Command line: ``omms run | batch | tune | compare | report | animate | realtime | scenarios |
show``.

``main()`` only parses, loads, runs and writes; errors in the input end in one
line on stderr naming the field and the reason, and exit status 2. Where a
command writes, and when it may, is omms.io.outdir's rule (checked before a run
starts, like its size). ``omms ... | head`` ends quietly (exit 141, as a
SIGPIPE would) when the reader stops.
"""
from __future__ import annotations

import argparse
import dataclasses
import errno
import glob
import math
import os
import select
import sys
import textwrap
import time

from ..model.kinds import Plant, RunStatus
from ..io import outdir
from ..config import ConfigError, install_hint

__all__ = ["main", "kernels_cold"]

#: A CSV above this size (bytes, estimated) gets a progress bar while it is written.
CSV_PROGRESS_BYTES = 100e6
#: Above this, the run says beforehand how large its CSV will be.
CSV_NOTE_BYTES = 1e9


def _say(msg: str) -> None:
    print(f"omms: {msg}", file=sys.stderr)


def _progress_printer(stream, label: str = "simulating", clock_at_first: bool = False):
    """``show(fraction)``: a progress bar on ``stream``; its clock starts now, or at its
    first call with ``clock_at_first`` (a later phase of the run: the CSV)."""
    state = {"last": -1, "t0": None if clock_at_first else time.perf_counter(), "open": False}
    tty = stream.isatty()

    def show(frac: float) -> None:
        pct = int(frac * 100)
        step = 1 if tty else 10
        if pct // step == state["last"] // step and pct != 100:
            return
        state["last"] = pct
        bar = "#" * (pct // 4)
        if state["t0"] is None:
            state["t0"] = time.perf_counter()
        el = time.perf_counter() - state["t0"]
        msg = f"{label} [{bar:<25}] {pct:3d}%  {el:5.1f} s"
        if tty:
            stream.write("\r" + msg + ("\n" if pct == 100 else ""))
            state["open"] = pct != 100
        else:
            stream.write(msg + "\n")
        stream.flush()

    def end() -> None:
        """End a bar a run left short of 100 % (a stop), before the next line."""
        if state["open"]:
            stream.write("\n")
            stream.flush()
            state["open"] = False
    show.end = end
    return show


def _check_duration(duration: float | None) -> None:
    """``--duration`` must be a finite time >= 0 s; 0, as omitting it (and as
    ``omms.simulate(duration=0)`` and ``sim.duration = 0``), runs the path's full time."""
    if duration is not None and not (math.isfinite(duration) and duration >= 0):
        raise ConfigError("--duration", f"must be a finite time >= 0 s (0 or omitted: the "
                          f"path's full time), got {duration:g}")


def kernels_cold(scenarios) -> bool:
    """Whether running ``scenarios`` starts by compiling the kernels (omms.engine).

    True when one of them uses the compiled engine and its cache folder
    (:func:`omms.engine.cache_dir`: ``$OMMS_CACHE_DIR`` or ``~/.cache/omms/numba``) holds
    no index of the compiled loop (``loop.run_chunk-*.nbi``), numba's mark of a cached
    function: the first run, or the first after a kernel changed. Costs the import of
    numba and of the kernels (which the run needs anyway) and one hash of their sources;
    nothing is compiled.
    """
    if not any(s.engine == "compiled" for s in scenarios):
        return False
    try:
        import numba
        from .. import engine
        from ..kernels import loop
        folder = engine.cache_dir(engine.kernel_modules(), numba.__version__)
    except Exception:      # pragma: no cover - no numba: the engine says so itself
        return False
    try:   # numba's own name for the loop's source folder inside the cache
        from numba.core.caching import _CacheLocator
        sub = glob.escape(_CacheLocator.get_suitable_cache_subpath(loop.__file__))
    except Exception:      # pragma: no cover - another numba layout
        sub = "*"
    return not glob.glob(os.path.join(glob.escape(folder), sub, "loop.run_chunk-*.nbi"))


def _require_plants(scenarios) -> None:
    """A twin scenario without mujoco installed: its one-line error now, before an output
    folder is made or the kernels are compiled for a run that cannot start."""
    if any(s.plant == Plant.MUJOCO for s in scenarios):
        from ..twin.runtime import require_mujoco
        require_mujoco("plant", "the MuJoCo twin (plant = 'mujoco')")


def _note_compile(scenarios) -> None:
    if kernels_cold(scenarios):
        _say("compiling the simulation kernels (first run only, ~20-30 s)")


def _source_dir(arg: str) -> str | None:
    """The folder of a scenario given as a file (a run's scenario.toml), else None."""
    return os.path.dirname(os.path.abspath(arg)) if os.path.isfile(arg) else None


#: errno of a write that failed for want of room: disk full, quota, ``ulimit -f``.
_NO_ROOM = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


def _write_error(exc: OSError, out: str) -> int:
    """An output in ``out`` could not be written (disk full, ``ulimit -f``, the folder
    gone): one line, exit 1 (the run stopped for a reason). Other OSErrors are raised."""
    inside = exc.filename is not None and os.path.abspath(exc.filename).startswith(
        os.path.abspath(out) + os.sep)
    if not inside and exc.errno not in _NO_ROOM:
        raise exc
    where = exc.filename if inside else f"the outputs in {out}"
    _say(f"error: --out: cannot write {where}: {exc.strerror or exc}")
    return 1


def _require_pyarrow() -> None:
    """``--parquet`` without pyarrow: its one-line error before the run starts."""
    try:
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise ConfigError("--parquet", f"needs pyarrow: {install_hint('data')}") from None


def _cmd_run(args) -> int:
    from .. import scenario as sc
    from ..report import write_run
    from ..sim.simulation import run_steps

    _check_duration(args.duration)
    if args.parquet:
        _require_pyarrow()
    formats = ("png",)
    if args.figure_format is not None:   # checked before the run, like every input
        from ..figures.plotting import check_formats
        formats = check_formats(args.figure_format, "--figure-format")
    overrides = list(args.set or [])
    if args.duration is not None:
        overrides.append(f"sim.duration={args.duration!r}")
    scen = sc.load(args.scenario, overrides)
    _require_plants([scen])
    steps = run_steps(scen)
    if args.out is not None:
        outdir.check_dir(args.out, create=False)
    where = args.out if args.out is not None else outdir.default_dir(scen.name)
    _mem, csv = outdir.check_size(steps, where, "--duration" if args.duration is not None
                                  else "sim.duration", figures=not args.no_figures)
    out = outdir.prepare(args.out, scen.name, "run", [scen], force=args.force,
                         source=_source_dir(args.scenario), log=_say)
    print(f"omms: running scenario '{scen.name}' -> {out}", file=sys.stderr)
    if csv >= CSV_NOTE_BYTES:
        _say(f"{steps + 1} steps: timeseries.csv will be about {csv / 1e9:.1f} GB")
    _note_compile([scen])
    show_csv = not args.quiet and csv >= CSV_PROGRESS_BYTES
    bar = None if args.quiet else _progress_printer(sys.stderr)
    try:
        summary = write_run(scen, out, figures=not args.no_figures, progress=bar,
                            write_progress=_progress_printer(sys.stderr, "writing CSV", True)
                            if show_csv else None, parquet=args.parquet,
                            figure_formats=formats)
    except OSError as exc:
        return _write_error(exc, out)
    finally:
        if bar is not None:
            bar.end()
    assessed = [c for c in summary["claims"] if c["holds"] is not None]
    held = sum(1 for c in assessed if c["holds"])
    skipped = len(summary["claims"]) - len(assessed)
    note = f" ({skipped} not assessed)" if skipped else ""
    print(f"omms: {summary['status']}; {summary['steps']} steps in "
          f"{summary['wall_time_s']:.1f} s; claims holding ({summary['claims_of']}): "
          f"{held}/{len(assessed)}{note}",
          file=sys.stderr)
    if args.html:
        _html_report(out)
    print(out)
    return 0 if RunStatus.of(summary["status"]) is RunStatus.COMPLETED else 1


def _cmd_batch(args) -> int:
    from .. import scenario as sc
    from ..batch import BatchStopped, check_options, run_batch

    # Cheap checks first: no scenario loaded, nothing printed, for a bad count.
    check_options(args.runs, args.workers, args.duration, args.connect_timeout)
    scen = sc.load(args.scenario, list(args.set or []))
    _require_plants([scen])
    out = outdir.batch_dir(args.out, scen.name)
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()
    state = {"bar": False}                 # a progress bar is on the line (tty)

    def say(msg: str) -> None:
        if state["bar"]:
            sys.stderr.write("\n")
            state["bar"] = False
        print(f"omms: {msg}", file=sys.stderr, flush=True)

    def show(done: int, total: int) -> None:
        el = time.perf_counter() - t0
        bar = "#" * int(25 * done / total)
        msg = f"runs [{bar:<25}] {done}/{total}  {el:6.1f} s"
        if tty:
            sys.stderr.write("\r" + msg + ("\n" if done == total else ""))
            state["bar"] = done != total
        elif done == total or done % max(1, total // 10) == 0:
            sys.stderr.write(msg + "\n")
        sys.stderr.flush()

    try:
        rows = run_batch(scen, args.runs, out, vary=args.vary or [], workers=args.workers,
                         scheduler=args.scheduler, duration=args.duration,
                         connect_timeout=args.connect_timeout,
                         progress=None if args.quiet else show, notify=say)
    except BatchStopped as exc:
        say(f"batch stopped: {exc}")
        return 1
    failed = sum(1 for r in rows if r["status"] == "failed")
    early = sum(1 for r in rows if RunStatus.of(r["status"]) not in (RunStatus.COMPLETED,
                                                                     RunStatus.FAILED))
    el = time.perf_counter() - t0
    say(f"{len(rows)} runs in {out}/runs.csv ({early} stopped early, {failed} failed); "
        f"{el:.1f} s" + ("; rerun the same command to try the failed ones again"
                         if failed else ""))
    # The summary run_batch wrote: where it is, and its note once (a seed sweep that is
    # one run repeated should not pass for a study).
    import json
    with open(os.path.join(out, "summary.json"), encoding="utf-8") as fh:
        note = json.load(fh).get("note")
    say(f"summary: {out}/summary.md" + (f"; {note}" if note else ""))
    if args.html:
        _html_report(out)
    print(os.path.join(out, "runs.csv"))
    return 1 if failed else 0


def _cmd_tune(args) -> int:
    from .. import scenario as sc
    from ..tune import Objective, tune

    bounds = {} if args.bounds is None else {
        "bounds": tuple(b.strip() for b in args.bounds.split(",") if b.strip())}
    objective = Objective(args.objective, args.saturation_weight, args.chattering_weight,
                          args.transient, **bounds)
    scen = sc.load(args.scenario, list(args.set or []))
    _require_plants([scen])
    out = outdir.check_dir(args.out if args.out is not None
                           else outdir.default_dir(scen.name, "_tune"), create=False)
    tty = sys.stderr.isatty()
    state = {"open": False}               # a progress line without its newline (tty)

    def say(msg: str) -> None:
        if state["open"]:
            sys.stderr.write("\n")
            state["open"] = False
        print(f"omms: {msg}", file=sys.stderr, flush=True)

    def show(p: dict) -> None:
        best = ("-" if p["best"] is None else f"{p['best']:.4g} (trial {p['best_trial']})")
        msg = (f"trial {p['done']}/{p['total']}  best {best}  "
               f"{p['runs_per_s']:.2f} runs/s" + (f"  {p['pruned']} pruned" if args.prune
                                                  else ""))
        if tty:
            sys.stderr.write("\r" + msg + ("\n" if p["done"] == p["total"] else ""))
            state["open"] = p["done"] != p["total"]
        else:
            sys.stderr.write(msg + "\n")
        sys.stderr.flush()

    res = tune(scen, args.trials, out, args.vary or [], seeds=args.seeds, objective=objective,
               sampler=args.sampler, workers=args.workers, scheduler=args.scheduler,
               duration=args.duration, holdout=args.holdout,
               connect_timeout=args.connect_timeout, progress=None if args.quiet else show,
               notify=say, prune=args.prune)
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
        _html_report(out)
    print(os.path.join(out, "best.toml"))
    return 0


def _cmd_compare(args) -> int:
    from .. import scenario as sc
    from ..report.compare import compare, comparison_terminal, labels
    from ..sim.simulation import run_steps

    _check_duration(args.duration)
    scens = [sc.load(name, list(args.set or [])) for name in args.scenarios]
    _require_plants(scens)
    names = labels(scens)
    for arg, s, label in zip(args.scenarios, scens, names):
        if label != s.name:
            _say(f"'{label}' is {arg} (another scenario named '{s.name}')")
    steps = max(run_steps(s, args.duration) for s in scens)
    outdir.check_size(steps, None, "--duration" if args.duration is not None
                      else "sim.duration", csv=False, runs=len(scens))
    labelled = [dataclasses.replace(s, name=n) for s, n in zip(scens, names)]
    out = outdir.prepare(args.out, "compare_" + "_".join(names), "compare", labelled,
                         force=args.force, log=_say)
    print(f"omms: comparing {', '.join(names)} -> {out}", file=sys.stderr)
    _note_compile(scens)
    try:
        runs = [] if args.html else None
        rows = compare(scens, out, figures=not args.no_figures, duration=args.duration,
                       names=names, results=runs)
    except OSError as exc:
        return _write_error(exc, out)
    print(comparison_terminal(rows), end="")
    _say(f"the full table: {os.path.join(out, 'comparison.md')}")
    if args.html:
        _html_report(out, runs)
    return 0


def _html_report(out: str, results=None) -> str:
    """``--html``: ``report.html`` into the output folder ``out``, its path on stderr
    (``results``: a comparison's runs, still in memory)."""
    from ..html import write_report
    path = write_report([out], os.path.join(out, "report.html"), results)
    _say(f"report: {path}")
    return path


def _cmd_report(args) -> int:
    from ..html import write_report
    print(write_report(args.run_dirs, args.out))
    return 0


def _animate_progress(stream):
    """``rendering frame i/N``: in place on a terminal, every 10 % otherwise."""
    tty = stream.isatty()
    state = {"open": False}              # a progress line without its newline (tty)

    def show(i: int, n: int) -> None:
        if tty:
            stream.write(f"\rrendering frame {i}/{n}" + ("\n" if i == n else ""))
            state["open"] = i != n
        elif i == n or (10 * i) // n != (10 * (i - 1)) // n:
            stream.write(f"rendering frame {i}/{n} ({100 * i // n}%)\n")
        stream.flush()

    def end() -> None:
        if state["open"]:                # stopped mid-way: end the line before the reason
            stream.write("\n")
            state["open"] = False
    show.end = end
    return show


def _cmd_animate(args) -> int:
    from ..figures.animate import animate_run

    def warn(msg: str) -> None:
        print(f"omms: warning: {msg}", file=sys.stderr)

    show = None if args.quiet else _animate_progress(sys.stderr)
    try:
        out = animate_run(args.run_dir, view=args.view, speedup=args.speedup, fps=args.fps,
                          fmt=args.format, progress=show, warn=warn)
    finally:
        if show is not None:
            show.end()
    print(out)
    return 0


def _realtime_progress(stream):
    """Live progress of ``omms realtime``: time, the measured errors, the link's misses."""
    state = {"last": 0.0}
    tty = stream.isatty()

    def show(master, k):
        now = time.perf_counter()
        if now - state["last"] < (0.25 if tty else 2.0) and k != master.n:
            return
        state["last"] = now
        kin = master.log[-1]["kin"]
        errs = sum(link.parser.corrupted + link.parser.oversize + link.parser.timed_out
                   + link.rejected for link in master.links.values())
        msg = (f"t {k * master.T:7.2f} s  e1 {kin.e_o[0] * 1e3:7.3f} e2 {kin.e_o[1] * 1e3:7.3f} mm"
               f"  e4 {kin.e[0] * 1e3:7.3f} mm  missing "
               f"{master.missing['status'] + master.missing['report']}  skipped "
               f"{len(master.skipped)}  link errors {errs}")
        stream.write(("\r" + msg) if tty else (msg + "\n"))
        stream.flush()
    return show


def _cmd_realtime(args) -> int:
    from .. import scenario as sc
    from ..system.master import Timing
    from ..system.realtime import exit_code, preflight, run_realtime

    _check_duration(args.duration)
    scen = sc.load(args.scenario, list(args.set or []))
    for name, v, lo, hi in (("--reply-timeout", args.reply_timeout, 0.01, 1000.0),
                            ("--reply-window", args.reply_window, 0.05, 0.9)):
        if not lo <= v <= hi:
            raise ConfigError(name, f"must be between {lo:g} and {hi:g} (got {v:g})")
    if not 0 <= args.retries <= 10:
        raise ConfigError("--retries", f"must be 0-10 (got {args.retries})")
    timing = Timing(reply_margin=args.reply_timeout * 1e-3, retries=args.retries,
                    reply_window=args.reply_window)
    clock = args.clock or ("wall" if args.bus else "lockstep")
    # One line, before any folder is made or anything printed. The run's scenario.toml
    # holds the robot's plant: the folder's identity is that one.
    ran, _f, _b = preflight(scen, clock, args.wire, args.baud, args.speed, args.robot,
                            args.bus, args.sensors, args.faults or "", timing)
    out = outdir.prepare(args.out, scen.name, "run", [ran], force=args.force,
                         source=_source_dir(args.scenario), suffix="_realtime", log=_say)
    _note_compile([scen])
    where = (f"devices {args.bus}" + (f", {args.sensors}" if args.sensors else "")
             if args.bus else f"robot: {args.robot}")
    pace = f", speed {args.speed:g}" if clock == "wall" else ""
    print(f"omms: real-time run of '{scen.name}' ({where}; clock {clock}{pace}) -> {out}",
          file=sys.stderr)
    summary = run_realtime(scen, out, duration=args.duration, speed=args.speed,
                           faults=args.faults or "", robot=args.robot,
                           figures=not args.no_figures, compare=not args.no_compare,
                           clock=clock, wire=args.wire, baud=args.baud, timing=timing,
                           bus=args.bus, sensors=args.sensors,
                           progress=None if args.quiet else _realtime_progress(sys.stderr))
    if not args.quiet and sys.stderr.isatty():
        sys.stderr.write("\n")
    tm = summary["timing"]
    line = (f"omms: {summary['status']}; {tm['ticks']} ticks ({tm['skipped_ticks']} skipped); "
            f"missing answers {tm['missing_replies']['status']} STATUS, "
            f"{tm['missing_replies']['report']} reports; watchdog trips "
            f"{tm['watchdog_trips_during_run']} during the run")
    if clock == "wall" and tm["wall_period_s"]["p50"] is not None:
        p = tm["wall_period_s"]
        line += (f"; period p50 {p['p50'] * 1e3:.2f} ms, p99 {p['p99'] * 1e3:.2f} ms, "
                 f"max {p['max'] * 1e3:.2f} ms")
    print(line, file=sys.stderr)
    ag = summary.get("agreement")
    if ag is not None:
        bad = [r["signal"] for r in ag["section_5_2"] if not r["holds"]]
        print("omms: against the offline run: "
              + (("every column identical to the bit" if ag["equal"]["worst"] == 0 else
                  f"every column within {ag['equal']['worst']:.2g} of its scale") + "; "
                 if ag.get("equal") else "")
              + "Section 5.2 bounds "
              + ("hold" if not bad else "broken for " + ", ".join(bad))
              + {None: "", True: "; max |e| after 10 s within the margin",
                 False: "; max |e| after 10 s outside the margin"}[ag["holds_margin"]]
              + " (agreement.md)", file=sys.stderr)
    print(out)
    return exit_code(summary["status"])


def _cmd_scenarios(args) -> int:
    from .. import scenario as sc
    names = sc.builtin_names()
    width = max(len(n) for n in names)
    for name in names:
        print(f"{name:<{width}}  {sc.load(name).description}")
    return 0


def _cmd_show(args) -> int:
    from .. import scenario as sc
    print(sc.dumps(sc.load(args.name, args.set or [])), end="")
    return 0


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("omms")
    except PackageNotFoundError:     # run from a source tree that is not installed
        from .._version import __version__
        return __version__


#: ``--force`` (run, compare, realtime): omms.io.outdir's rule.
FORCE_HELP = ("write into --out (or runs/NAME) even if it holds another run or files omms "
              "did not write: omms's own files there are removed first, others are kept")


def _html_argument(p, where: str) -> None:
    """``--html``, the same on every command that writes a folder (omms.html)."""
    p.add_argument("--html", action="store_true",
                   help=f"also write report.html into {where}: one offline HTML page "
                   "(omms report)")


def _parallel_arguments(p) -> None:
    """The options ``omms batch`` and ``omms tune`` share: where the runs go, and how long."""
    p.add_argument("--workers", type=int, metavar="W",
                   help="local worker processes (default: the cores; 1: in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask distributed scheduler address, e.g. tcp://host:8786")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="how long to try to reach --scheduler, s (default: %(default)g)")
    p.add_argument("--duration", type=float, metavar="S",
                   help="simulated time per run, s (default, or 0: the path's duration)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="omms", description=(
        "Simulate the tracking control of a three-wheeled omnidirectional mobile manipulator."))
    ap.add_argument("--version", action="version", version=f"omms {_version()}")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario and write its results", description=(
        "Run a scenario and write its folder (README, 'What a run writes'). Without --out, "
        "runs/NAME, or runs/NAME-2, -3... if that holds another run or the scenario file "
        "being rerun. Exit status: 0 completed, 1 stopped early (or an output could not be "
        "written), 2 bad input."))
    run.add_argument("scenario", nargs="?", default="paper",
                     help="built-in scenario name or TOML file (default: %(default)s)")
    run.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="override a scenario value, e.g. --set seed=3 (repeatable)")
    run.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME)")
    run.add_argument("--duration", type=float, metavar="S",
                     help="simulated time in s (default, or 0: the path's duration)")
    run.add_argument("--force", action="store_true", help=FORCE_HELP)
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument("--figure-format", metavar="FMT[,FMT...]",
                     help="file formats of the figures: png (200 dpi), svg, pdf, "
                     "comma-separated (default: png)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    _html_argument(run, "the run's folder")
    run.add_argument("--parquet", action="store_true",
                     help="also write timeseries.parquet (column units in its metadata; "
                     f"needs pyarrow: {install_hint('data')})")
    run.set_defaults(func=_cmd_run)
    bt = sub.add_parser("batch", help="run N variants of a scenario in parallel",
                        description="Run N variants of a scenario into DIR/runs.csv, one row "
                        "per run. Rerun the same command to resume. Exit status: 0 every run "
                        "has a row, 1 some failed or the batch stopped (e.g. a full disk), "
                        "2 bad input or DIR in use by another batch.")
    bt.add_argument("scenario", nargs="?", default="paper",
                    help="built-in scenario name or TOML file (default: %(default)s)")
    bt.add_argument("--runs", type=int, required=True, metavar="N", help="number of runs")
    bt.add_argument("--set", action="append", metavar="KEY=VALUE", help="override for all runs")
    bt.add_argument("--vary", action="append", metavar="KEY=SPEC",
                    help="vary a key (repeatable): uniform(a,b), loguniform(a,b), normal(m,s), "
                         "lognormal(m,s), "
                         "choice(...), grid(a,b,n), values(...); choice/values take numbers, "
                         "true/false and strings, quoted or bare: choice(random,binary) or "
                         "choice('random','binary'); run i also gets seed + i")
    bt.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME_batch)")
    _parallel_arguments(bt)
    bt.add_argument("--quiet", action="store_true", help="no progress bar")
    _html_argument(bt, "DIR")
    bt.set_defaults(func=_cmd_batch)
    tn = sub.add_parser(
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
    tn.add_argument("scenario", nargs="?", default="realistic",
                    help="built-in scenario name or TOML file (default: %(default)s)")
    tn.add_argument("--trials", type=int, required=True, metavar="N",
                    help="the study's total number of trials")
    tn.add_argument("--seeds", type=int, default=3, metavar="K",
                    help="tuning seeds per trial: seed+0..seed+K-1 (default: %(default)s)")
    tn.add_argument("--vary", action="append", metavar="KEY=SPEC",
                    help="a key to search (repeatable): uniform(a,b), loguniform(a,b) (0 < a), "
                    "choice(...); KEY[i] for one component")
    tn.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="override a scenario value (repeatable)")
    tn.add_argument("--objective", default="worst_ratio", metavar="NAME",
                    help="worst_ratio or quantile_ratio (default: %(default)s; below)")
    tn.add_argument("--saturation-weight", type=float, default=0.5, metavar="W",
                    help="weight of the saturated fraction of the run (default: %(default)g)")
    tn.add_argument("--chattering-weight", type=float, default=0.05, metavar="W",
                    help="weight of the chattering index, s (default: %(default)g)")
    tn.add_argument("--transient", type=float, default=10.0, metavar="S",
                    help="errors are judged from this time on, s (default: %(default)g)")
    tn.add_argument("--bounds", metavar="E1,E2,...",
                    help="the bounds the objective takes the worst of (default: "
                    "e1,e2,e3,e4,e5,e6; the validation reports all six; on the MuJoCo twin "
                    "also theta1,theta2,theta3, against the analytic plant)")
    tn.add_argument("--sampler", default="tpe", metavar="NAME",
                    help="tpe or cmaes (default: %(default)s)")
    tn.add_argument("--holdout", type=int, metavar="H",
                    help="held-out seeds for the best trial, after the tuning ones "
                    "(default: max(2K, 5); 0: none)")
    tn.add_argument("--prune", action="store_true",
                    help="stop what cannot beat the best trial (worst_ratio only): the "
                    "seed that the best did worst on runs first, and a run stops once a "
                    "ratio passes the best objective; the trial ends PRUNED")
    tn.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME_tune)")
    _parallel_arguments(tn)
    tn.add_argument("--quiet", action="store_true", help="no progress line")
    _html_argument(tn, "DIR")
    tn.set_defaults(func=_cmd_tune)
    cp = sub.add_parser("compare", help="run several scenarios and compare them in one table",
                        description="Run several scenarios and write comparison.md, "
                        "comparison.json and overlaid figures. Scenarios are labelled by name; "
                        "a second, different scenario of the same name becomes NAME#2.")
    cp.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                    help="built-in names or TOML files (two or more make sense)")
    cp.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="override a value in every scenario (repeatable)")
    cp.add_argument("--out", metavar="DIR",
                    help="output folder (default: runs/compare_A_B...)")
    cp.add_argument("--duration", type=float, metavar="S",
                    help="simulated time in s (default, or 0: each path's duration)")
    cp.add_argument("--force", action="store_true", help=FORCE_HELP)
    cp.add_argument("--no-figures", action="store_true", help="skip the overlaid figures")
    _html_argument(cp, "the comparison's folder")
    cp.set_defaults(func=_cmd_compare)
    rp = sub.add_parser("report", help="write one self-contained HTML report of a run, a "
                        "batch, a comparison, a tuning study or several runs",
                        description="Write one HTML file that works offline (plotly.js "
                        "embedded): the scenario, the claims, interactive plots of every "
                        "figure's signals and the top view; for a batch folder the "
                        "distribution of each metric and the worst runs; for a comparison "
                        "its table; for a tuning study (omms tune) its history, parameters, "
                        "importance and validation; for several run folders their signals "
                        "overlaid. Prints the file's path.")
    rp.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                    help="a folder written by omms run, batch or compare; or several run "
                    "folders (overlaid)")
    rp.add_argument("--out", metavar="FILE",
                    help="the HTML file (default: report.html in the first RUN_DIR)")
    rp.set_defaults(func=_cmd_report)
    an = sub.add_parser("animate", help="animate a finished run (GIF or MP4)")
    an.add_argument("run_dir", help="a folder written by omms run")
    an.add_argument("--view", default="top", choices=("top", "twin"),
                    help="top: 2D, from the time series; twin: the MuJoCo model posed from it "
                    "(needs mujoco; without a screen omms sets MUJOCO_GL=egl, or osmesa, if "
                    "MUJOCO_GL is unset) (default: %(default)s)")
    an.add_argument("--speedup", type=float, default=20.0, metavar="S",
                    help="simulated s per s of video, > 0 (default: %(default)g)")
    an.add_argument("--fps", type=float, default=10.0, metavar="F",
                    help="frames per s of video, > 0; at most 10,000 frames in all "
                    "(default: %(default)g)")
    an.add_argument("--format", default="gif", choices=("gif", "mp4"),
                    help="gif (held in memory, at most 1 GiB of frames) or mp4 (needs "
                    "imageio-ffmpeg) (default: %(default)s)")
    an.add_argument("--quiet", action="store_true", help="no progress lines")
    an.set_defaults(func=_cmd_animate)
    rt = sub.add_parser("realtime", help="run a scenario on the control system of Section "
                        "4.4: master, slave firmware, robot, serial links (docs/control-system.md)")
    rt.add_argument("scenario", nargs="?", default="realistic",
                    help="built-in scenario name or TOML file (default: %(default)s)")
    rt.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="override a scenario value (repeatable)")
    rt.add_argument("--duration", type=float, metavar="S",
                    help="simulated time in s (default, or 0: the path's duration)")
    rt.add_argument("--clock", choices=("lockstep", "wall"),
                    help="lockstep: the robot advances only as the master's messages say, the "
                    "same run on any host (default); wall: real time at --speed (the default "
                    "with --bus)")
    rt.add_argument("--robot", default="sim", choices=("sim", "twin"),
                    help="the robot's plant: the analytic plant or the MuJoCo twin "
                    "(default: %(default)s)")
    rt.add_argument("--speed", type=float, default=1.0, metavar="X",
                    help="with --clock wall: run X times faster than real time "
                    "(default: %(default)g)")
    rt.add_argument("--wire", default="ideal", choices=("ideal", "bytes"),
                    help="the simulated line: ideal (frames take no time) or bytes (every "
                    "byte timed at --baud, the bus shared) (default: %(default)s)")
    rt.add_argument("--baud", type=float, metavar="N",
                    help="the line's baud rate, 8N1, no flow control (default 2,000,000: "
                    "docs/protocol.md)")
    rt.add_argument("--bus", metavar="DEV",
                    help="run the master alone against a serial device (e.g. /dev/ttyUSB0): "
                    "no simulated robot; the run folder is the master's own log")
    rt.add_argument("--sensors", metavar="DEV", help="with --bus: the sensor board's device")
    rt.add_argument("--faults", metavar="SPEC", help="faults to inject, e.g. "
                    "loss=0.05,corrupt=1e-4,truncate=0.01,garbage=0.01,latency=0.002,"
                    "jitter=0.001,cut_at=5,slave_reset=3@4,master_stall=4@0.2,sensor_stop=6 "
                    "(docs/control-system.md)")
    rt.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME_realtime)")
    rt.add_argument("--force", action="store_true", help=FORCE_HELP)
    rt.add_argument("--reply-timeout", type=float, default=1.0, metavar="MS",
                    help="how long beyond an answer's own time on the line the master waits "
                    "for it before asking again (default: %(default)g ms)")
    rt.add_argument("--retries", type=int, default=2, metavar="N",
                    help="how many times a request without an answer is sent again within a "
                    "tick (default: %(default)s)")
    rt.add_argument("--reply-window", type=float, default=0.5, metavar="F",
                    help="polling ends this fraction of a period after the tick "
                    "(default: %(default)g)")
    rt.add_argument("--no-compare", action="store_true",
                    help="skip the offline run of the same scenario (agreement.md)")
    rt.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    rt.add_argument("--quiet", action="store_true", help="no live progress")
    rt.set_defaults(func=_cmd_realtime)
    ls = sub.add_parser("scenarios", help="list the built-in scenarios")
    ls.set_defaults(func=_cmd_scenarios)
    show = sub.add_parser("show", help="print a scenario, fully resolved, as TOML")
    show.add_argument("name", help="built-in scenario name or TOML file")
    show.add_argument("--set", action="append", metavar="KEY=VALUE",
                      help="override a scenario value (repeatable)")
    show.set_defaults(func=_cmd_show)
    return ap


#: Exit status when stdout's reader went away: the shell's for a death by SIGPIPE.
EXIT_PIPE = 141


def _stdout_gone() -> bool:
    """Whether stdout is a pipe (or socket) whose reader has closed it."""
    try:
        poll = select.poll()
        poll.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & select.POLLERR for _fd, ev in poll.poll(0))
    except (AttributeError, OSError, ValueError):
        return False


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()    # a closed pipe shows here, not in the interpreter's last flush
        return code
    except ConfigError as exc:
        print(f"omms: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("omms: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        if not _stdout_gone():
            raise                                 # another pipe broke: not ours to hide
        # `omms scenarios | head`: stop quietly, as tools killed by SIGPIPE do; what is
        # still buffered goes to /dev/null, not to a second BrokenPipeError at exit.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_PIPE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
