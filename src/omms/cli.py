"""Command line: ``omms run | scenarios | show``.

``main()`` only parses, loads, runs and writes; errors in the input end in one
line on stderr naming the field and the reason, and exit status 2.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

from .config import ConfigError

__all__ = ["main"]


def _progress_printer(stream):
    state = {"last": -1, "t0": time.perf_counter()}
    tty = stream.isatty()

    def show(frac: float) -> None:
        pct = int(frac * 100)
        step = 1 if tty else 10
        if pct // step == state["last"] // step and pct != 100:
            return
        state["last"] = pct
        bar = "#" * (pct // 4)
        el = time.perf_counter() - state["t0"]
        msg = f"simulating [{bar:<25}] {pct:3d}%  {el:5.1f} s"
        if tty:
            stream.write("\r" + msg + ("\n" if pct == 100 else ""))
        else:
            stream.write(msg + "\n")
        stream.flush()
    return show


def _cmd_run(args) -> int:
    from . import scenario as sc
    from .report import write_run

    overrides = list(args.set or [])
    if args.duration is not None:
        overrides.append(f"sim.duration={args.duration!r}")
    scen = sc.load(args.scenario, overrides)
    out = args.out or os.path.join("runs", scen.name)
    print(f"omms: running scenario '{scen.name}' -> {out}", file=sys.stderr)
    summary = write_run(scen, out, figures=not args.no_figures,
                        progress=None if args.quiet else _progress_printer(sys.stderr))
    assessed = [c for c in summary["claims"] if c["holds"] is not None]
    held = sum(1 for c in assessed if c["holds"])
    skipped = len(summary["claims"]) - len(assessed)
    note = f" ({skipped} not assessed)" if skipped else ""
    print(f"omms: {summary['status']}; {summary['steps']} steps in "
          f"{summary['wall_time_s']:.1f} s; claims holding: {held}/{len(assessed)}{note}",
          file=sys.stderr)
    print(out)
    return 0 if summary["status"] == "completed" else 1


def _cmd_batch(args) -> int:
    from . import scenario as sc
    from .batch import run_batch

    scen = sc.load(args.scenario, list(args.set or []))
    out = args.out or os.path.join("runs", f"{scen.name}_batch")
    print(f"omms: batch of {args.runs} runs of '{scen.name}' -> {out}", file=sys.stderr)
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()

    def show(done: int, total: int) -> None:
        el = time.perf_counter() - t0
        bar = "#" * int(25 * done / total)
        msg = f"runs [{bar:<25}] {done}/{total}  {el:6.1f} s"
        if tty:
            sys.stderr.write("\r" + msg + ("\n" if done == total else ""))
        elif done == total or done % max(1, total // 10) == 0:
            sys.stderr.write(msg + "\n")
        sys.stderr.flush()

    rows = run_batch(scen, args.runs, out, vary=args.vary or [], workers=args.workers,
                     scheduler=args.scheduler, duration=args.duration,
                     progress=None if args.quiet else show)
    bad = sum(1 for r in rows if r["status"] != "completed")
    el = time.perf_counter() - t0
    print(f"omms: {len(rows)} runs in {out}/runs.csv ({bad} stopped early); {el:.1f} s",
          file=sys.stderr)
    print(os.path.join(out, "runs.csv"))
    return 0


def _cmd_compare(args) -> int:
    from . import scenario as sc
    from .compare import compare, comparison_markdown

    scens = [sc.load(name, list(args.set or [])) for name in args.scenarios]
    names = [s.name for s in scens]
    if len(set(names)) != len(names):
        raise ConfigError("compare", f"scenario names must differ (got {', '.join(names)})")
    out = args.out or os.path.join("runs", "compare_" + "_".join(names))
    print(f"omms: comparing {', '.join(names)} -> {out}", file=sys.stderr)
    rows = compare(scens, out, figures=not args.no_figures, duration=args.duration)
    print(comparison_markdown(rows), end="")
    return 0


def _cmd_animate(args) -> int:
    from .animate import animate_run
    out = animate_run(args.run_dir, view=args.view, speedup=args.speedup, fps=args.fps,
                      fmt=args.format)
    print(out)
    return 0


def _realtime_progress(stream):
    """Live progress of ``omms realtime``: time, the measured errors, period, link errors."""
    state = {"last": 0.0}
    tty = stream.isatty()

    def show(master, k):
        now = time.perf_counter()
        if now - state["last"] < (0.25 if tty else 2.0) and k != master.n:
            return
        state["last"] = now
        log = master.log
        kin = log[-1]["kin"]
        starts = [e["sync"] for e in log[-200:]]
        periods = [b - a for a, b in zip(starts, starts[1:])]
        worst = max(periods) * 1e3 if periods else 0.0
        errs = sum(link.parser.corrupted + link.parser.oversize + link.rejected
                   for link in master.links.values())
        msg = (f"t {k * master.T:7.2f} s  e1 {kin.e_o[0] * 1e3:7.3f} e2 {kin.e_o[1] * 1e3:7.3f} mm"
               f"  e4 {kin.e[0] * 1e3:7.3f} mm  period max {worst:5.2f} ms  missing "
               f"{master.missing['status'] + master.missing['report']}  link errors {errs}")
        stream.write(("\r" + msg) if tty else (msg + "\n"))
        stream.flush()
    return show


def _cmd_realtime(args) -> int:
    from . import scenario as sc
    from .system.realtime import run_realtime

    scen = sc.load(args.scenario, list(args.set or []))
    out = args.out or os.path.join("runs", f"{scen.name}_realtime")
    print(f"omms: real-time run of '{scen.name}' (robot: {args.robot}, speed {args.speed:g})"
          f" -> {out}", file=sys.stderr)
    summary = run_realtime(scen, out, duration=args.duration, speed=args.speed,
                           faults=args.faults or "", robot=args.robot,
                           figures=not args.no_figures, compare=not args.no_compare,
                           reply_window=args.reply_window, copies=args.setpoint_copies,
                           progress=None if args.quiet else _realtime_progress(sys.stderr))
    if not args.quiet and sys.stderr.isatty():
        sys.stderr.write("\n")
    tm = summary["timing"]
    p = tm["period_s"]
    print(f"omms: {summary['status']}; {tm['ticks']} ticks; period p50 {p['p50'] * 1e3:.2f} ms, "
          f"p99 {p['p99'] * 1e3:.2f} ms, max {p['max'] * 1e3:.2f} ms; missed deadlines "
          f"{tm['missed_deadlines']}; watchdog trips {tm['watchdog_trips_during_run']} during "
          f"the run, {tm['watchdog_trips_after_run']} after it", file=sys.stderr)
    ag = summary.get("agreement")
    if ag is not None:
        bad = [r["signal"] for r in ag["section_5_2"] if not r["holds"]]
        print("omms: against the offline run: Section 5.2 bounds "
              + ("hold" if not bad else "broken for " + ", ".join(bad))
              + {None: "", True: "; max |e| after 10 s within the margin",
                 False: "; max |e| after 10 s outside the margin"}[ag["holds_margin"]]
              + {None: "", True: ", and within Section 5.2's X",
                 False: ", and not within Section 5.2's X"}[ag["holds_bounds"]]
              + " (agreement.md)", file=sys.stderr)
    print(out)
    if summary["status"].startswith("interrupted"):
        return 130                         # Ctrl-C: the shell's convention (128 + SIGINT)
    return 0 if summary["status"] == "completed" else 1


def _cmd_scenarios(args) -> int:
    from . import scenario as sc
    names = sc.builtin_names()
    width = max(len(n) for n in names)
    for name in names:
        print(f"{name:<{width}}  {sc.load(name).description}")
    return 0


def _cmd_show(args) -> int:
    from . import scenario as sc
    print(sc.dumps(sc.load(args.name, args.set or [])), end="")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="omms", description=(
        "Simulate the tracking control of a three-wheeled omnidirectional mobile manipulator."))
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario and write its results")
    run.add_argument("scenario", nargs="?", default="paper",
                     help="built-in scenario name or TOML file (default: paper)")
    run.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="override a scenario value, e.g. --set seed=3 (repeatable)")
    run.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME)")
    run.add_argument("--duration", type=float, metavar="S",
                     help="simulated time in s (default: the path's duration)")
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=_cmd_run)
    bt = sub.add_parser("batch", help="run N variants of a scenario in parallel")
    bt.add_argument("scenario", nargs="?", default="paper")
    bt.add_argument("--runs", type=int, required=True, metavar="N", help="number of runs")
    bt.add_argument("--set", action="append", metavar="KEY=VALUE", help="override for all runs")
    bt.add_argument("--vary", action="append", metavar="KEY=SPEC",
                    help="vary a key: uniform(a,b), normal(m,s), lognormal(m,s), choice(...), "
                         "grid(a,b,n), values(...); run i also gets seed + i")
    bt.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME_batch)")
    bt.add_argument("--workers", type=int, metavar="W", help="local processes (default: cores)")
    bt.add_argument("--scheduler", metavar="ADDRESS", help="Dask distributed scheduler address")
    bt.add_argument("--duration", type=float, metavar="S", help="simulated time per run, s")
    bt.add_argument("--quiet", action="store_true")
    bt.set_defaults(func=_cmd_batch)
    cp = sub.add_parser("compare", help="run several scenarios and compare them in one table")
    cp.add_argument("scenarios", nargs="+", help="built-in names or TOML files")
    cp.add_argument("--set", action="append", metavar="KEY=VALUE", help="override for all")
    cp.add_argument("--out", metavar="DIR", help="output folder (default: runs/compare_...)")
    cp.add_argument("--duration", type=float, metavar="S", help="simulated time, s")
    cp.add_argument("--no-figures", action="store_true")
    cp.set_defaults(func=_cmd_compare)
    an = sub.add_parser("animate", help="animate a finished run (GIF or MP4)")
    an.add_argument("run_dir", help="a folder written by omms run")
    an.add_argument("--view", default="top", help="top (2D, from the time series) or twin "
                    "(the MuJoCo model posed from it; set MUJOCO_GL=egl without a screen)")
    an.add_argument("--speedup", type=float, default=20.0, help="simulated s per real s")
    an.add_argument("--fps", type=float, default=10.0, help="frames per second")
    an.add_argument("--format", default="gif", help="gif or mp4 (mp4 needs imageio-ffmpeg)")
    an.set_defaults(func=_cmd_animate)
    rt = sub.add_parser("realtime", help="run a scenario on the control system of Section "
                        "4.4 in real time: master, slave firmware, robot, serial links")
    rt.add_argument("scenario", nargs="?", default="realistic",
                    help="built-in scenario name or TOML file (default: realistic)")
    rt.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a value")
    rt.add_argument("--duration", type=float, metavar="S",
                    help="simulated time in s (default: the path's duration)")
    rt.add_argument("--robot", default="sim", choices=("sim", "twin"),
                    help="the robot's plant: the analytic plant or the MuJoCo twin (default: sim)")
    rt.add_argument("--speed", type=float, default=1.0, metavar="X",
                    help="run X times faster than real time (default: 1)")
    rt.add_argument("--faults", metavar="SPEC", help="faults to inject, e.g. "
                    "loss=0.05,corrupt=1e-4,latency=0.002,jitter=0.001,cut_at=5,"
                    "slave_reset=3@4,master_stall=4@0.2,sensor_stop=6 (docs/control-system.md)")
    rt.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME_realtime)")
    rt.add_argument("--reply-window", type=float, default=0.5, metavar="F",
                    help="how long the master waits for a tick's answers, as a fraction of its "
                    "period (default: 0.5)")
    rt.add_argument("--setpoint-copies", type=int, default=2, metavar="N",
                    help="send each SETPOINT N times a tick (1-3; default 2: the bus has no "
                    "acknowledgement, docs/control-system.md)")
    rt.add_argument("--no-compare", action="store_true",
                    help="skip the offline run of the same scenario (agreement.md)")
    rt.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    rt.add_argument("--quiet", action="store_true", help="no live progress")
    rt.set_defaults(func=_cmd_realtime)
    ls = sub.add_parser("scenarios", help="list the built-in scenarios")
    ls.set_defaults(func=_cmd_scenarios)
    show = sub.add_parser("show", help="print a scenario, fully resolved, as TOML")
    show.add_argument("name", help="built-in scenario name or TOML file")
    show.add_argument("--set", action="append", metavar="KEY=VALUE")
    show.set_defaults(func=_cmd_show)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"omms: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("omms: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
