"""``omms realtime``: a scenario on the control system of Sections 4.3-4.4 (omms.system,
docs/control-system.md)."""
from __future__ import annotations

import sys

from ..config import ConfigError
from ..io import outdir
from .common import FORCE_HELP, check_duration, note_compile, say, scenario_arguments, source_dir
from .progress import Line


def add_parser(sub) -> None:
    p = sub.add_parser("realtime", help="run a scenario on the control system of Section "
                        "4.4: master, slave firmware, robot, serial links (docs/control-system.md)")
    scenario_arguments(p, "realistic", "override a scenario value (repeatable)")
    p.add_argument("--duration", type=float, metavar="S",
                    help="simulated time in s (default, or 0: the path's duration)")
    p.add_argument("--clock", choices=("lockstep", "wall"),
                    help="lockstep: the robot advances only as the master's messages say, the "
                    "same run on any host (default); wall: real time at --speed (the default "
                    "with --bus)")
    p.add_argument("--robot", default="sim", choices=("sim", "twin"),
                    help="the robot's plant: the analytic plant or the MuJoCo twin "
                    "(default: %(default)s)")
    p.add_argument("--speed", type=float, default=1.0, metavar="X",
                    help="with --clock wall: run X times faster than real time "
                    "(default: %(default)g)")
    p.add_argument("--wire", default="ideal", choices=("ideal", "bytes"),
                    help="the simulated line: ideal (frames take no time) or bytes (every "
                    "byte timed at --baud, the bus shared) (default: %(default)s)")
    p.add_argument("--baud", type=float, metavar="N",
                    help="the line's baud rate, 8N1, no flow control (default 2,000,000: "
                    "docs/protocol.md)")
    p.add_argument("--bus", metavar="DEV",
                    help="run the master alone against a serial device (e.g. /dev/ttyUSB0): "
                    "no simulated robot; the run folder is the master's own log")
    p.add_argument("--sensors", metavar="DEV", help="with --bus: the sensor board's device")
    p.add_argument("--faults", metavar="SPEC", help="faults to inject, e.g. "
                    "loss=0.05,corrupt=1e-4,truncate=0.01,garbage=0.01,latency=0.002,"
                    "jitter=0.001,cut_at=5,slave_reset=3@4,master_stall=4@0.2,sensor_stop=6 "
                    "(docs/control-system.md)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/NAME_realtime)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument("--reply-timeout", type=float, default=1.0, metavar="MS",
                    help="how long beyond an answer's own time on the line the master waits "
                    "for it before asking again (default: %(default)g ms)")
    p.add_argument("--retries", type=int, default=2, metavar="N",
                    help="how many times a request without an answer is sent again within a "
                    "tick (default: %(default)s)")
    p.add_argument("--reply-window", type=float, default=0.5, metavar="F",
                    help="polling ends this fraction of a period after the tick "
                    "(default: %(default)g)")
    p.add_argument("--no-compare", action="store_true",
                    help="skip the offline run of the same scenario (agreement.md)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no live progress")
    p.set_defaults(func=command)


def _progress(stream):
    """Live progress of ``omms realtime``: time, the measured errors, the link's misses,
    four times a second on a terminal, every 2 s otherwise."""
    line = Line(stream, min_interval=0.25 if stream.isatty() else 2.0)

    def show(master, k):
        kin = master.log[-1]["kin"]
        errs = sum(link.parser.corrupted + link.parser.oversize + link.parser.timed_out
                   + link.rejected for link in master.links.values())
        msg = (f"t {k * master.T:7.2f} s  e1 {kin.e_o[0] * 1e3:7.3f} e2 {kin.e_o[1] * 1e3:7.3f} mm"
               f"  e4 {kin.e[0] * 1e3:7.3f} mm  missing "
               f"{master.missing['status'] + master.missing['report']}  skipped "
               f"{len(master.skipped)}  link errors {errs}")
        line.show(msg, final=k == master.n)
    return show


def command(args) -> int:
    from .. import scenario as sc
    from ..system.master import Timing
    from ..system.realtime import exit_code, preflight, run_realtime

    check_duration(args.duration)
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
    ran, _f, _b = preflight(scen, clock, args.wire, args.baud, speed=args.speed, robot=args.robot,
                            bus=args.bus, sensors=args.sensors, faults=args.faults or "",
                             timing=timing)
    out = outdir.prepare(args.out, scen.name, "run", [ran], force=args.force,
                         source=source_dir(args.scenario), suffix="_realtime", log=say)
    note_compile([scen])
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
                           progress=None if args.quiet else _progress(sys.stderr))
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
