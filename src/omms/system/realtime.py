"""``omms realtime``: the control system run as processes that talk only through bytes.

:func:`run_realtime` opens two pseudo-terminal pairs (the ``bus`` and ``sensors`` links of
docs/protocol.md), starts the robot process (omms.system.robot: the plant, the six slaves'
C firmware, the sensor board and the lines) with their robot-side ends, and runs the master
(omms.system.master) here on the device paths, as it would open ``/dev/ttyUSB0``. With
``bus=DEV`` it runs the master alone against serial devices (a board, a USB adapter, another
program on a pseudo-terminal), and the run folder is the master's own log.

Clocks: ``lockstep`` (the default) runs the robot in simulated time, advanced only as the
master's messages say (docs/protocol.md, "Lockstep"): the same run on any host, at any load,
and on an ideal wire the same numbers as ``omms run``. ``wall`` runs both on the monotonic
clock at the run's speed, as a real-time system.

Lifetimes: the robot ends when the master does (its life pipe closes; on Linux also the
parent-death signal), before or after the first SYNC; SIGTERM and SIGHUP are Ctrl-C to the
master; a port that fails is "link lost"; whatever ends the run, the master's log and the
robot's (if it wrote one) are merged into the run folder, and the status names the first
cause.

The time series of a run with a robot: the true robot is the robot's state at each tick's
time, the command what the slaves applied at the tick (their outputs at the tick's servo
sample, as omms.simulate logs the command its slaves apply), the law's log and the measured
errors the master's; each row is written by omms.kernels.tick.write_row, as in the
simulation.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np

from ..model.kinds import Plant, RunStatus
from .. import engine
from ..config import ConfigError
from ..kernels.records import COLUMNS, Command, PaperLog, State, Status
from ..sim.laws import NAN_LOG
from ..scenario import dumps
from ..sim.simulation import SimulationResult, run_steps
from . import protocol as pr
from .agreement import agreement, agreement_markdown, offline
from .clock import LockstepClock, WallClock, realtime_end, realtime_setup
from .faults import parse_faults
from .link import BUS_BAUD, Link, LinkLost, SerialPort, open_pty
from .master import Master, MasterError, Timing
from .wire import BYTES, IDEAL, byte_ns

__all__ = ["ROBOTS", "CLOCKS", "WIRES", "check", "preflight", "budget", "budget_table",
           "run_realtime", "merge",
           "timing_json", "exit_code"]

#: ``--robot``: the plant the robot process runs.
ROBOTS = {"sim": Plant.ANALYTIC.value, "twin": Plant.MUJOCO.value}
CLOCKS = ("lockstep", "wall")
WIRES = (IDEAL, BYTES)
#: Signals the master takes as a request to stop, and the exit codes they end with.
SIGNALS = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
#: How long (wall s) the robot may take to end after the master, beyond its coast.
ROBOT_END_S = 30.0


def check(scenario) -> None:
    """ConfigError (one line) for a scenario the control system cannot run."""
    if scenario.sensors.mode != "hardware":
        raise ConfigError("sensors.mode", "the control system measures through its sensors: "
                          "it needs 'hardware' (try the 'realistic' scenario)")
    if scenario.controller.disturbance == "known":
        raise ConfigError("controller.disturbance", "a real master cannot be handed the true "
                          "disturbance: use 'observer' or 'unknown'")
    if scenario.actuators.delay_steps:
        raise ConfigError("actuators.delay_steps", "the control system's delay is the real one "
                          "(set it to 0)")
    if scenario.sensors.tape.on:
        raise ConfigError("sensors.tape.on", "the sensor link (docs/protocol.md) does not "
                          "carry the tape's reading yet: run it with omms run")
    from .robot import samples_per_tick
    twin = scenario.plant == Plant.MUJOCO
    per_tick = samples_per_tick(scenario, twin)
    T_ns = int(round(scenario.sim.dt_control * 1e9))
    if T_ns % per_tick:
        raise ConfigError("sim.dt_control", f"{scenario.sim.dt_control:g} s is not a whole "
                          f"number of ns in each of its {per_tick} servo samples")
    if twin:
        from ..scenario import divides
        from ..twin.runtime import require_mujoco
        require_mujoco("--robot", "--robot twin")
        dt = scenario.sim.dt_control / per_tick
        if not divides(scenario.twin.timestep, dt):
            raise ConfigError("twin.timestep", f"{scenario.twin.timestep:g} s does not divide "
                              f"the slaves' period ({dt:g} s): the robot steps the twin a whole "
                              "number of times a slave period")


def budget(baud: float, T: float, timing: Timing = Timing()) -> dict:
    """A clean tick's time on the bus at ``baud`` (docs/protocol.md, "Budget"), s: the bytes
    (``line_s``), with the answers' turnarounds (``tick_s``), and whether it fits the reply
    and set-point windows (``fits``)."""
    nb = pr.tick_bytes()
    b = byte_ns(baud) * 1e-9
    line = nb["bus"] * b
    turn = nb["bus_answers"] * (timing.turnaround + 2 * b)
    polls = pr.frame_bytes(pr.SYNC) + len(pr.SLAVES) * (pr.frame_bytes(pr.POLL)
                                                        + pr.frame_bytes(pr.STATUS))
    poll_s = polls * b + len(pr.SLAVES) * (timing.turnaround + 2 * b)
    return {"baud": baud, "bytes": nb["bus"], "line_s": line, "tick_s": line + turn,
            "polls_s": poll_s, "fits": bool(poll_s <= timing.reply_window * T
                                            and line + turn <= timing.setpoint_window * T)}


#: The baud rates of docs/protocol.md's "Budget" table.
BUDGET_BAUDS = (115_200, 1_000_000, 2_000_000)


def budget_table(T: float = 0.01) -> str:
    """docs/protocol.md's "Budget" table (markdown), from :func:`budget`: the document
    quotes it (tests/test_protocol.py checks that it does, to the character)."""
    lines = ["| bus baud | bytes of a tick on the line | with the 12 turnarounds (50 us + 2 "
             "characters each) | polling ends | fits a 10 ms tick |", "|---|---|---|---|---|"]
    for baud in BUDGET_BAUDS:
        b = budget(baud, T)
        lines.append(f"| {baud:,} | {b['line_s'] * 1e3:.3g} ms | {b['tick_s'] * 1e3:.3g} ms | "
                     f"{b['polls_s'] * 1e3:.3g} ms | {'yes' if b['fits'] else 'no'} |")
    return "\n".join(lines) + "\n"


def _validate(clock, wire, baud, speed, robot, bus, sensors) -> None:
    if clock not in CLOCKS:
        raise ConfigError("--clock", f"must be one of {', '.join(CLOCKS)} (got {clock!r})")
    if wire not in WIRES:
        raise ConfigError("--wire", f"must be one of {', '.join(WIRES)} (got {wire!r})")
    if baud is not None and not (isinstance(baud, (int, float)) and 300 <= baud <= 20e6):
        raise ConfigError("--baud", f"must be between 300 and 20,000,000 (got {baud!r})")
    if not speed > 0 or not math.isfinite(speed):
        raise ConfigError("--speed", "must be a finite number > 0")
    if robot not in ROBOTS:
        raise ConfigError("--robot", f"must be one of {', '.join(ROBOTS)} (got {robot!r})")
    if bus is None and sensors is not None:
        raise ConfigError("--sensors", "needs --bus (the master alone against devices)")
    if bus is not None and clock != "wall":
        raise ConfigError("--clock", "real devices keep their own time: use --clock wall "
                          "with --bus")


def preflight(scenario, clock: str = "lockstep", wire: str = IDEAL, baud=None,
              *, speed: float = 1.0, robot: str = "sim", bus=None, sensors=None, faults: str = "",
              timing: Timing = Timing()):
    """Everything :func:`run_realtime` refuses, checked before anything is made: one
    ConfigError line. Returns ``(scenario on the robot's plant, FaultSpec, the line's baud
    or None)``."""
    _validate(clock, wire, baud, speed, robot, bus, sensors)
    scenario = dataclasses.replace(scenario, plant=ROBOTS[robot])
    check(scenario)
    fspec = parse_faults(faults)
    if bus is not None and not fspec.clean:
        raise ConfigError("--faults", "faults are injected by the simulated robot: none with "
                          "--bus")
    line_baud = (baud or BUS_BAUD) if (wire == BYTES or bus is not None) else None
    if line_baud is not None:
        b = budget(line_baud, scenario.sim.dt_control, timing)
        if not b["fits"]:
            raise ConfigError("--baud", f"{line_baud:,.0f} baud takes {b['tick_s'] * 1e3:.1f} "
                              f"ms for a tick's {b['bytes']} bytes and answers on the bus: "
                              f"more than the {scenario.sim.dt_control * 1e3:g} ms period "
                              f"allows (docs/protocol.md, 'Budget'; use {BUS_BAUD:,} baud)")
    return scenario, fspec, line_baud


def exit_code(status: str) -> int:
    """The exit code of a run's status: 0 completed, 128 + the signal's number for a run
    stopped by a signal (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP), 1 otherwise."""
    kind = RunStatus.of(status)
    if kind is RunStatus.COMPLETED:
        return 0
    if kind is RunStatus.INTERRUPTED:
        for sig, code in SIGNALS.items():
            if f"({sig.name})" in status:
                return code
        return 130
    return 1


def run_realtime(scenario, out: str, duration: float | None = None, speed: float = 1.0,
                 *, faults: str = "", robot: str = "sim", law=None, figures: bool = True,
                 progress=None, compare: bool = True, clock: str = "lockstep",
                 wire: str = IDEAL, baud: float | None = None, timing: Timing = Timing(),
                 bus: str | None = None, sensors: str | None = None,
                 realtime: bool = True) -> dict:
    """Run ``scenario`` on the control system; write ``out``; return the summary.

    Parameters
    ----------
    duration : float, optional
        Simulated seconds (default: the scenario's, the path's duration).
    speed : float
        Wall-clock speed-up of ``clock="wall"`` (1: real time).
    faults : str
        A ``--faults`` SPEC (omms.system.faults).
    robot : {"sim", "twin"}
        The robot process's plant: the analytic plant or the MuJoCo twin.
    law : object, optional
        A Python law (omms.sim.laws) for the master.
    progress : callable, optional
        ``progress(master, k)`` after each tick.
    compare : bool
        Also run the scenario offline (``omms run``, same seed and duration) and write
        ``agreement.json`` and ``agreement.md`` (omms.system.agreement).
    clock : {"lockstep", "wall"}
    wire : {"ideal", "bytes"}
        The simulated line (omms.system.wire); ``bytes`` at ``baud`` (default 2,000,000).
    timing : Timing
        The master's reply timeouts, retries and windows.
    bus, sensors : str, optional
        Serial devices: the master alone against them (no robot process).
    realtime : bool
        With the wall clock, ask for SCHED_FIFO and locked memory.
    """
    scenario, fspec, line_baud = preflight(scenario, clock, wire, baud, speed=speed, robot=robot, bus=bus,
                                           sensors=sensors, faults=faults, timing=timing)
    if law is None and scenario.controller.law:
        from ..sim import laws
        law = laws.load(scenario.controller.law)
    n = run_steps(scenario, duration)
    duration = n * scenario.sim.dt_control
    os.makedirs(out, exist_ok=True)
    scen_path = os.path.join(out, "scenario.toml")
    with open(scen_path, "w") as fh:
        fh.write(dumps(scenario))
    wall0 = time.perf_counter()
    rt = {"sched_fifo": "not asked", "mlockall": "not asked"}
    stopped = {"signal": 0}
    master = proc = None
    log_path = os.path.join(out, "robot.npz")
    if os.path.exists(log_path):
        os.unlink(log_path)
    previous = {}

    def on_signal(signum, _frame):
        stopped["signal"] = signum
        if master is not None:
            master.stop_signal = signum

    for sig in SIGNALS:
        previous[sig] = signal.signal(sig, on_signal)
    life_w = None
    try:
        if bus is None:
            bus_fd, bus_path = open_pty()
            sen_fd, sen_path = open_pty()
            life_r, life_w = os.pipe()
            cfg = {"scenario": scen_path, "speed": speed, "duration": duration,
                   "faults": faults, "mode": clock, "wire": wire, "baud": line_baud,
                   "realtime": bool(realtime),
                   "bus_fd": bus_fd, "sensors_fd": sen_fd, "life_fd": life_r,
                   "parent": os.getpid(), "log": log_path}
            cfg_path = os.path.join(out, "robot.json")
            with open(cfg_path, "w") as fh:
                json.dump(cfg, fh)
            # Its own session: Ctrl-C at a terminal reaches the master only, which ends the
            # run in order; the robot ends with the master (the life pipe, the parent-death
            # signal) whatever way the master ends.
            proc = subprocess.Popen([sys.executable, "-m", "omms.system.robot", cfg_path],
                                    pass_fds=(bus_fd, sen_fd, life_r), start_new_session=True)
            os.close(bus_fd)
            os.close(sen_fd)
            os.close(life_r)
            ports = {"bus": SerialPort(bus_path, BUS_BAUD, "bus"),
                     "sensors": SerialPort(sen_path, BUS_BAUD, "sensors")}
        else:
            ports = {"bus": SerialPort(bus, int(baud or BUS_BAUD), "bus")}
            if sensors is not None:
                ports["sensors"] = SerialPort(sensors, int(baud or BUS_BAUD), "sensors")
        links = {name: Link(p, name, line_baud, host=clock == "wall")
                 for name, p in ports.items()}
        clk = (LockstepClock(links) if clock == "lockstep" else
               WallClock(links, speed, simulator=bus is None))
        master = Master(scenario, links, clk, duration, law=law, faults=fspec, timing=timing)
        if stopped["signal"]:
            master.stop_signal = stopped["signal"]
        master.warm()
        # The robot compiles its kernels first (tens of seconds on a cold cache).
        master.start(timeout=60.0 if bus is None else 5.0)
        if clock == "wall" and realtime:
            rt = realtime_setup()
        try:
            master.run_loop(progress)
            master.finish()
        finally:
            if clock == "wall" and realtime:
                realtime_end()
    except MasterError as exc:
        raise ConfigError("realtime", str(exc)) from None
    except LinkLost as exc:
        if master is None:
            raise ConfigError("--bus", str(exc)) from None
        master.stop_reason = master.stop_reason or f"link lost: {exc}"
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)
        if life_w is not None:
            os.close(life_w)        # the robot's life pipe: it ends now if it has not
        if proc is not None:
            try:
                proc.wait(timeout=ROBOT_END_S)
            except subprocess.TimeoutExpired:
                proc.terminate()
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        if master is not None:
            master.close()
    wall = time.perf_counter() - wall0
    rlog = _robot_log(log_path) if bus is None else None
    result = merge(scenario, master, rlog, robot=bus is None)
    result = dataclasses.replace(result, wall_time=wall)
    tm = timing_json(master, rlog, speed, fspec, clock=clock, wire=wire, baud=line_baud, rt=rt)
    from ..report import json_text, write_result         # strict JSON: null if undefined
    if rlog is None or result.t.size == 0:
        summary = _master_only(result, out, master)
    else:
        summary = write_result(result, out, figures=figures)
    with open(os.path.join(out, "timing.json"), "w") as fh:
        fh.write(json_text(tm))
    summary["timing"] = tm
    if compare and rlog is not None and result.t.size > 1:
        off = offline(result)
        ag = agreement(result, off)
        with open(os.path.join(out, "agreement.json"), "w") as fh:
            fh.write(json_text(ag))
        with open(os.path.join(out, "agreement.md"), "w") as fh:
            fh.write(agreement_markdown(ag, scenario.name))
        summary["agreement"] = ag
    return summary


def _robot_log(path: str) -> dict | None:
    """The robot's log, or None if it wrote none (it was killed)."""
    try:
        with np.load(path) as z:
            return {"periods": z["periods"], "syncs": z["syncs"], "trips": z["trips"],
                    "counters": json.loads(str(z["counters"]))}
    except (OSError, ValueError, KeyError):
        return None


def _status(scenario, master: Master, rlog: dict | None, n_rows: int, last_t: float,
            robot: bool = True) -> str:
    """The run's status: the first cause (module docstring). ``robot``: a robot process
    was to write its log (not so against real devices)."""
    T = scenario.sim.dt_control
    c = rlog["counters"] if rlog is not None else {}
    notes = []
    if robot and rlog is None and master.stop_reason != "interrupted":
        notes.append("the robot process wrote no log (it was killed): the true errors are "
                     "unknown")
    lag = c.get("lag_max_s", 0.0)
    lost_time = (f"the robot process ran {lag * 1e3:.0f} ms behind the wall clock at t = "
                 f"{c.get('lag_at_s', 0.0):.3f} s (more than a master period; "
                 f"{c.get('late_periods', 0)} servo periods late): this host cannot run the "
                 f"plant at speed {getattr(master.clock, 'speed', 1.0):g}; try a lower "
                 "--speed or --clock lockstep")
    robot_status = c.get("status", RunStatus.COMPLETED.value)
    if master.stop_reason == "interrupted":
        sig = signal.Signals(master.stop_signal).name if master.stop_signal else "SIGINT"
        head = f"interrupted at t = {last_t:.3f} s ({sig})"
    elif master.stop_reason:
        head = f"stopped at t = {last_t:.3f} s: {master.stop_reason}"
        if robot_status.startswith("stopped after"):
            # The plant diverged first; the master then lost its measurements.
            head = f"{robot_status} (the master then: {master.stop_reason})"
    elif master.code == Status.COMPLETED and n_rows == master.n + 1:
        head = RunStatus.COMPLETED.value
    elif RunStatus.of(robot_status) is not RunStatus.COMPLETED:
        head = robot_status
    else:
        head = f"interrupted at t = {last_t:.3f} s"
    if lag > T:
        head = (f"{RunStatus.LOST_REAL_TIME}: " + lost_time) if head == RunStatus.COMPLETED else (
            f"{head}; {lost_time}")
    if notes:
        head = f"{head}; {'; '.join(notes)}"
    return head


def merge(scenario, master: Master, rlog: dict | None, robot: bool = True) -> SimulationResult:
    """The run's SimulationResult from the master's log and the robot's (module docstring);
    without the robot's log, its true columns are NaN (the master's own log). ``robot``:
    whether a robot process ran (not against real devices)."""
    K = engine.get(scenario.engine)
    run = master.run
    T = scenario.sim.dt_control
    by_k = {e["k"]: e for e in master.log}
    last = max(list(by_k) + master.skipped, default=-1)
    periods = rlog["periods"] if rlog is not None else np.zeros((0, 28))
    per_tick = rlog["counters"].get("per_tick", 1) if rlog is not None else 1
    k0 = rlog["counters"].get("k0", 0) if rlog is not None else 0
    if rlog is not None:
        # Ticks the robot's plant reached (a run cut short by the robot ends there).
        last = min(last, k0 + (len(periods) - 1) // per_tick) if len(periods) else -1
    n = last + 1
    out = np.full((len(COLUMNS), max(n, 1)), np.nan)
    rb = run.plant.robot
    nan_kin = _nan_kinematics(K)
    nan_state = State(*([math.nan] * len(State._fields)))
    for k in range(n):
        e = by_k.get(k)
        j = (k - k0) * per_tick
        if rlog is not None and 0 <= j < len(periods):
            row = periods[j]
            x = State(*row[1:16])
            cmd = Command((row[16], row[17], row[18]), (row[19], row[20], row[21]))
            nsat = int(np.sum(row[22:28]))
        else:
            x = nan_state
            c = e["cmd"] if e is not None else None
            cmd = c if c is not None else Command((math.nan,) * 3, (math.nan,) * 3)
            nsat = 0
        t = run.tk[k]
        ref = K.tick.reference(run.ref, k)
        nM = (run.samples[k, 0], run.samples[k, 1], run.samples[k, 2])
        nA = (run.samples[k, 3], run.samples[k, 4], run.samples[k, 5])
        fd = K.plant.disturbance_vector(x, nM, nA, run.plant)
        taud = (K.plant.arm_disturbance(t, run.plant.disturbance) if rlog is not None
                else (math.nan,) * 3)
        kin = e["kin"] if e is not None else nan_kin
        log = e["log"] if e is not None and isinstance(e["log"], PaperLog) else NAN_LOG
        K.tick.write_row(out, k, t, x, ref, kin, cmd, nsat, fd, taud, log, rb, run.p_P, False)
    data = out[:, :n].T
    last_t = (n - 1) * T if n else 0.0
    return SimulationResult(scenario, data, _status(scenario, master, rlog, n, last_t, robot))


def _nan_kinematics(K):
    nan3 = (math.nan,) * 3
    return K.endeffector.kinematics(nan3, nan3, nan3, nan3, nan3, 1.0, 1.0, 1.0, nan3)


def _stats(v) -> dict:
    v = np.asarray(v, dtype=float)
    if v.size == 0:
        return {"min": None, "p50": None, "p99": None, "max": None}
    return {"min": float(v.min()), "p50": float(np.percentile(v, 50)),
            "p99": float(np.percentile(v, 99)), "max": float(v.max())}


def timing_json(master: Master, rlog: dict | None, speed: float, faults, *, clock: str,
                wire: str, baud, rt: dict) -> dict:
    """``timing.json`` (docs/control-system.md, "What a run writes"). Times in simulated
    seconds; in a wall-clock run the wall-clock figures (``wall_*``) too."""
    log = master.log
    T = master.T
    sched = np.array([e["sched"] for e in log], dtype=float) * 1e-9
    start = np.array([e["start"] for e in log], dtype=float) * 1e-9
    replies = np.array([e["replies"] for e in log], dtype=float) * 1e-9
    end = np.array([e["end"] for e in log], dtype=float) * 1e-9
    late = start - sched
    t_last = log[-1]["k"] * T if log else 0.0
    c = rlog["counters"] if rlog is not None else {}
    links = {}
    for name, link in master.links.items():
        m = link.counters()
        entry = {"master_sent": m["sent"], "master_resent": m["resent"],
                 "master_received": m["received"], "corrupted_at_master": m["corrupted"],
                 "timed_out_at_master": m["timed_out"], "rejected_at_master": m["rejected"],
                 "device_frames_missed": m["device_frames_missed"]}
        if rlog is not None:
            w = c["wires"][name]
            entry["wire"] = w
            for key in ("lost", "cut", "corrupted", "truncated", "garbage", "collided"):
                entry[key] = w["to_devices"][key] + w["to_master"][key]
            if name == "bus":
                sl = c["slaves"]
                entry["corrupted_at_slaves"] = int(sum(s["corrupted"] + s["oversize"]
                                                       for s in sl))
                entry["timed_out_at_slaves"] = int(sum(s.get("timed_out", 0) for s in sl))
                entry["rejected_at_slaves"] = int(sum(s["rejected"] for s in sl))
            else:
                b = c["board"]
                entry["corrupted_at_board"] = b["corrupted"]
                entry["timed_out_at_board"] = b["timed_out"]
                entry["rejected_at_board"] = b["rejected"]
        links[name] = entry
    trips = rlog["trips"] if rlog is not None else np.zeros((0, 2))
    out = {
        "clock": clock, "speed": speed if clock == "wall" else None, "wire": wire,
        "baud": baud, "dt_control_s": T, "faults": faults.text(),
        "ticks": len(log), "skipped_ticks": len(master.skipped),
        "skipped": master.skipped[:100],
        "lateness_s": _stats(late),
        "missed_deadlines": int(np.sum(late > 0.5 * T)) + int(np.sum(end[:-1] > sched[1:])),
        "polling_s": _stats(replies - start),
        "tick_s": _stats(end - start),
        "missing_replies": dict(master.missing),
        "status_per_slave": {str(a): n for a, n in master.answered.items()},
        "not_polled": {str(a): n for a, n in master.not_asked.items()},
        "stale_status": master.stale, "late_replies": master.late,
        "unanswered": dict(master.unanswered), "device_errors": master.errors,
        "links": links,
        "watchdog_trips": int(sum(s["watchdog_trips"] for s in c.get("slaves", []))),
        # Trips while the master ran, and after its last tick (its broadcast RESET stops the
        # motors at the end: none trips then unless the RESET did not reach it).
        "watchdog_trips_during_run": int(np.sum(trips[:, 0] <= t_last)),
        "watchdog_trips_after_run": int(np.sum(trips[:, 0] > t_last)),
        "watchdog_trip_times_s": [[float(t), int(a)] for t, a in trips],
        "resets_sent": master.resets,
        "devices": {f"{a:#04x}": d for a, d in master.devices.items()},
        "events": [list(e) for e in master.events] + c.get("events", []),
        "robot_status": c.get("status", None),
        "realtime": rt,
        "robot_realtime": c.get("realtime"),
    }
    if clock == "wall":
        ws = np.array([e["wall_start"] for e in log])
        we = np.array([e["wall_end"] for e in log])
        out["wall_period_s"] = _stats(np.diff(ws))
        out["wall_tick_s"] = _stats(we - ws)
        out["robot_lag_max_s"] = c.get("lag_max_s")
        out["robot_late_periods"] = c.get("late_periods")
    return out


def _master_only(result: SimulationResult, out: str, master: Master) -> dict:
    """The run folder of a master alone (``--bus``): its own log, the true errors unknown."""
    from ..io import outdir
    from ..report import json_text
    result.to_csv(os.path.join(out, "timeseries.csv"))
    meas = {}
    for name in ("e1", "e2", "e3", "e4", "e5", "e6"):
        v = result[f"{name}_meas"]
        scale, unit = (1e3, "mm") if name in ("e1", "e2", "e4", "e5") else (180 / math.pi,
                                                                             "deg")
        finite = v[np.isfinite(v)]
        meas[name] = {"max_abs": float(np.max(np.abs(finite)) * scale) if finite.size else None,
                      "unit": unit}
    summary = {"scenario": result.scenario.name, "status": result.status,
               "steps": int(result.t.size),
               "true_errors": "unknown: no robot's log (real devices, or a robot process that "
                              "was killed): the run folder is the master's own log (the "
                              "measured errors, commands, links and timing)",
               "measured": meas, "wall_time_s": result.wall_time}
    with open(os.path.join(out, "summary.json"), "w") as fh:
        fh.write(json_text(summary))
    outdir.mark(out, "run", [result.scenario], complete=True)
    return summary
