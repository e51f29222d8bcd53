"""The robot process: the plant, its motors' slaves (C firmware), the sensor board, the lines.

``python -m omms.system.robot CONFIG.json`` (started by omms.system.realtime). It holds the
robot's end of the two links (docs/protocol.md) and simulates, in integer nanoseconds of
simulated time:

* **the lines** (omms.system.wire.Wire): every frame, the master's and the devices', leaves
  its sender at a time and reaches the other parties on its link when the wire says, with
  the faults of the run;
* **the devices**: the six slaves (the C firmware through omms.system.firmware.CSlave,
  each given the bytes that reach it with its encoder's count at that moment, and stepped at
  its servo period with its count) and the sensor board (omms.system.board.Board); a device answers
  at once (after its turnaround on a byte-timed line);
* **the plant** over each servo period with the slaves' outputs held: the analytic plant
  (RK4, omms.kernels.plant, with the same time arguments and step sizes as omms.simulate)
  or the MuJoCo twin (omms.twin.plant.TwinPlant.hold). It stands still until the master's
  first SYNC leaves; from then on its time is the simulated time since.

An encoder read between two servo samples reads the plant as it was at the last sample (the
plant is advanced a servo period at a time). Events at the same instant go: the master's
frames, arrivals, then the servo sample.

**Lockstep** (``mode = "lockstep"``): the master has no clock; it sends its frames and then
WAIT(until) on each link; the robot puts the frames on the lines at the master's time, runs
the world until a frame reaches the master (stopping before the servo sample of that
instant) or ``until`` comes, and answers TIME(now, n) with the n bytes that reached the
master on each link. **Wall** (``mode = "wall"``): the simulated time is the monotonic
clock's times the run's speed; the robot sleeps in ``select(2)`` until its next event or a
byte from the master, and measures how far it falls behind ("lost real time").

It ends on the master's BYE (after ``COAST_S`` more of simulated time, in which the slaves
stop their motors), when the master's process ends (its life pipe closes, or the
parent-death signal), when its ports close, on SIGTERM, SIGINT or SIGHUP, or when the plant
diverges; it then writes its log (``robot.npz``: the servo periods, the SYNCs, the
watchdog trips, the counters and its status).
"""
from __future__ import annotations

import ctypes
import gc
import json
import os
import select
import signal
import sys
import time

import numpy as np

from ..model.kinds import RunStatus
from .. import engine
from ..sim import pack, plants
from ..kernels import adc
from ..kernels.records import Command, Input
from ..scenario import load
from . import protocol as pr
from .faults import parse_faults
from .board import Board
from .firmware import CSlave, slave_config
from .link import FdPort, inter_byte_ns
from .wire import IDEAL, Wire, byte_ns

__all__ = ["Board", "Robot", "main", "COAST_S", "samples_per_tick", "slave_configs"]

#: Simulated time the robot runs on after the master's BYE (s): the slaves' watchdogs (50 ms)
#: and the broadcast RESET have stopped every motor by then.
COAST_S = 0.1
#: The longest a wall-mode robot sleeps at once (s): it looks at its life pipe that often.
_NAP = 0.05


def samples_per_tick(scenario, twin: bool) -> int:
    """The slaves' servo samples per master period: the hierarchy's ``slave_steps``; without
    it the slaves pass the command through and step as omms.simulate integrates the period
    (``sim.substeps`` RK4 steps; once a period on the twin), so that a lockstep run takes
    the same steps."""
    if scenario.hierarchy.enabled:
        return int(scenario.hierarchy.slave_steps)
    return 1 if twin else int(scenario.sim.substeps)


class Robot:
    """The simulated robot of a real-time run (module docstring)."""

    def __init__(self, cfg: dict):
        self.cfg = cfg
        self.scenario = s = load(cfg["scenario"])
        self.mode = cfg.get("mode", "lockstep")
        self.speed = float(cfg.get("speed", 1.0))
        self.duration = float(cfg["duration"])
        self.faults = parse_faults(cfg.get("faults", ""))
        self.T = s.sim.dt_control
        self.n = int(round(self.duration / self.T))
        self.K = engine.get(s.engine)
        backend = plants.backend(s.plant)
        run, x0, _st = pack.run_records(s, self.n + 1, friction=backend.friction_formula)
        self.run = run
        self.sensing = run.sensing
        self.true = run.plant.robot
        # The same draws as the simulation's (omms.sim.pack.sensing_records): the same offset.
        self.pot_codes = pack.startup_pot_codes(s, x0, np.random.default_rng([s.seed, 1]))
        self.pot_rng = np.random.default_rng([s.seed, 3])
        self.twin = backend.open(s, x0)
        self.x0 = x0 if self.twin is None else self.twin.state()
        self.x = self.x_prev = self.x0
        self.per_tick = samples_per_tick(s, self.twin is not None)
        self.T_ns = int(round(self.T * 1e9))
        self.dt_ns = self.T_ns // self.per_tick
        if self.dt_ns * self.per_tick != self.T_ns:
            raise SystemExit(f"robot: {self.per_tick} samples do not divide the period")
        self.dt = self.T / self.per_tick
        sv = run.servo
        self.nsub = max(1, run.substeps // sv.slaves.steps) if sv.slaves.on else 1
        self.h = sv.dt / self.nsub if sv.slaves.on else run.T / run.substeps
        self.stride = (self.twin._stride if self.twin is not None else 0)
        self.slaves = [CSlave(**c) for c in slave_configs(sv, self.dt, self.T)]
        self.count_base = [0] * 6      # a slave's encoder counter restarts with it
        self.before_restart = []       # the counters of slaves that restarted
        self.trips_seen = [0] * 6
        self.trips = []                # (t, addr) of each watchdog trip
        self.board = Board(self)
        rng = np.random.default_rng([s.seed, 2])
        baud = cfg.get("baud") if cfg.get("wire", IDEAL) != IDEAL else None
        bauds = {"bus": baud, "sensors": cfg.get("sensors_baud", baud) if baud else None}
        self.wires = {name: Wire(name, self.faults, rng, bauds[name]) for name in bauds}
        self.turnaround = {name: int(round(2 * byte_ns(b))) for name, b in bauds.items()}
        self.t_ib = {name: inter_byte_ns(b) for name, b in bauds.items()}
        self.ports = {"bus": FdPort(cfg["bus_fd"]), "sensors": FdPort(cfg["sensors_fd"])}
        self.life = cfg.get("life_fd")
        self.sniff = {name: pr.Parser() for name in self.ports}   # the master's frames
        self.split = pr.Parser()                                  # a device's answers
        self.master_rx = {name: pr.Parser() for name in self.ports}  # the master's receiver
        self.master_idle = {name: None for name in self.ports}
        self.to_master = {name: bytearray() for name in self.ports}
        self.dev_idle = {}             # device -> ns at which its inter-byte timeout fires
        self.dev_last = {}
        self.t = 0                     # simulated ns now
        self.next_sample = 0           # ns of the next servo sample not yet run
        self.started = False
        self.k0 = 0                    # the tick of the master's first SYNC
        self.t_start = 0               # ns of the plant's sample 0
        self.j = 0                     # samples since the plant started
        self.bye = False
        self.stop = ""                 # why the robot stops early ("" while it runs)
        self.status = RunStatus.COMPLETED.value
        self.periods = []              # (t, *State, u1..tau3, clip1..clip6) per sample
        self.syncs = []                # (tick, plant t, wall s): each SYNC the master sent
        self.events = []
        self.resets_done = set()
        self.lag_max = 0.0             # wall mode: how far behind the wall clock (s)
        self.lag_t = 0.0
        self.late_periods = 0
        self.waits = 0
        self.warm()

    def warm(self) -> None:
        """Run the compiled kernels of a period once, results discarded: a kernel's first
        call loads its machine code (tens of ms), which must not happen on the schedule."""
        x = self.x
        if self.sensing.touch:
            self.K.sensing.raw_readings(0, x, self.sensing, self.true)
        if self.twin is None:
            z = (0.0, 0.0, 0.0)
            self.K.plant.rk4(0.0, x, Input(z, z, z, z), self.run.plant, self.h, self.nsub)
            self.K.loop.finite(x)

    # -- the plant's sensors ------------------------------------------------------------

    def _state_at(self, t_ns: int):
        """The plant as an encoder read at ``t_ns`` sees it: at the last sample <= t."""
        return self.x if t_ns >= self.next_sample else self.x_prev

    def _counts(self, x) -> list:
        sn = self.sensing
        kj, kw = sn.k_joint, sn.k_wheel
        th = (x.theta1, x.theta2, x.theta3)
        w = (x.wheel1, x.wheel2, x.wheel3)
        wheels = [adc.encoder_count(w[i], sn.wheel_ref[i], kw, sn.phase_wheel[i])
                  for i in range(3)]
        joints = [adc.encoder_count(th[i], sn.theta_ref[i], kj, sn.phase_joint[i])
                  for i in range(3)]
        # The counters are int32 and wrap (a diverging plant can turn a wheel that far).
        return [((int(c) - b + 2 ** 31) % 2 ** 32) - 2 ** 31
                for c, b in zip(wheels + joints, self.count_base)]

    def plant_time(self, t_ns: int) -> float:
        """The plant's clock (s) at simulated ``t_ns`` (0 until it starts)."""
        return max(0.0, (t_ns - self.t_start) * 1e-9) if self.started else 0.0

    # -- the master's frames -----------------------------------------------------------

    def _from_master(self, name: str, data: bytes, hold: list | None = None) -> tuple:
        """The master's bytes on link ``name``: frames on the line (at ``self.t``; into
        ``hold`` instead, if given, for :meth:`_put` to send in a fixed order), and its
        lockstep markers ``(until or None, bye)``."""
        until, bye = None, False
        for fr in self.sniff[name].feed(data):
            if fr.addr == pr.SIMULATOR:
                if fr.type == pr.WAIT:
                    until = pr.unpack(pr.WAIT, fr.payload)[0]
                elif fr.type == pr.BYE:
                    bye = True
                continue
            if name == "bus" and fr.type == pr.SYNC and len(fr.payload) == 4:
                tick = pr.unpack(pr.SYNC, fr.payload)[0]
                if not self.started:
                    # The plant's clock starts as the master's first SYNC leaves, at the next
                    # servo sample (the same instant in lockstep: ticks are on the grid).
                    self.started = True
                    self.k0 = tick
                    self.t_start = self.next_sample
                self.syncs.append((tick, self.plant_time(self.t), time.perf_counter()))
            if hold is None:
                self.wires[name].send(self.t, "master", fr.raw, self.plant_time(self.t))
            else:
                hold.append(fr.raw)
        return until, bye

    def _put(self, held: dict) -> None:
        """The master's frames of one instant on the lines, link by link in a fixed order:
        the fault generator draws for them in the same order in every run (the order in
        which the two ports were read is the host's)."""
        for name in self.ports:
            for raw in held[name]:
                self.wires[name].send(self.t, "master", raw, self.plant_time(self.t))

    # -- the world's events ------------------------------------------------------------

    def _next_event(self) -> int:
        times = [self.next_sample]
        times += [w.next_arrival() for w in self.wires.values() if w.next_arrival() is not None]
        times += [t for t in self.dev_idle.values() if t is not None]
        if self.mode == "lockstep":
            times += [t for t in self.master_idle.values() if t is not None]
        return min(times)

    def _deliver(self, name: str, sender, data: bytes, t: int) -> bool:
        """``data`` reaching every party on link ``name`` but its sender, at ``t``; True if
        it reached the master."""
        to_master = sender != "master"
        if to_master:
            self.to_master[name].extend(data)
            mirror = self.master_rx[name]
            mirror.feed(data)
            self.master_idle[name] = t + self.t_ib[name] if mirror.partial else None
        if name == "bus":
            x = self._state_at(t)
            counts = self._counts(x)
            for i, sl in enumerate(self.slaves):
                a = i + 1
                if a == sender:
                    continue
                sl.rx(data, counts[i])
                self.dev_last[a] = t
                self.dev_idle[a] = t + self.t_ib[name] if sl.partial else None
                self._answers(name, a, sl.tx(), t)
        elif sender != pr.BOARD:
            out = self.board.rx(data, self._state_at(t))
            self.dev_idle[pr.BOARD] = t + self.t_ib[name] if self.board.parser.partial else None
            if self.plant_time(t) < self.faults.sensor_stop:
                self._answers(name, pr.BOARD, b"".join(out), t)
        return to_master

    def _answers(self, name: str, dev: int, data: bytes, t: int) -> None:
        if not data:
            return
        for fr in self.split.feed(data):
            self.wires[name].send(t + self.turnaround[name], dev, fr.raw, self.plant_time(t))

    def _device_timeout(self, dev: int, t: int) -> None:
        self.dev_idle[dev] = None
        if dev == pr.BOARD:
            out = self.board.timeout(self._state_at(t))
            if self.plant_time(t) < self.faults.sensor_stop:
                self._answers("sensors", pr.BOARD, b"".join(out), t)
            return
        sl = self.slaves[dev - 1]
        while sl.partial:
            sl.rx_timeout()
        self._answers("bus", dev, sl.tx(), t)

    def _instant(self, t: int) -> bool:
        """Everything but the servo sample at ``t``: arrivals, the devices' timeouts, and
        the answers they cause at the same instant. True if a frame reached the master."""
        reached = False
        while True:
            done = True
            for name, w in self.wires.items():
                for arrival, sender, data in w.due(t):
                    reached |= self._deliver(name, sender, data, arrival)
                    done = False
            for dev, ti in list(self.dev_idle.items()):
                if ti is not None and ti <= t:
                    self._device_timeout(dev, ti)
                    done = False
            if done:
                return reached

    def _sample(self) -> bool:
        """The servo sample at ``next_sample``; False once the run must end (diverged)."""
        t_ns = self.next_sample
        t = self.plant_time(t_ns)
        for t_reset, addr in self.faults.slave_reset:
            if self.started and t >= t_reset and (t_reset, addr) not in self.resets_done:
                self.resets_done.add((t_reset, addr))
                sl = self.slaves[addr - 1]
                self.before_restart.append(sl.counters())
                sl.restart()
                self.trips_seen[addr - 1] = 0
                self.count_base[addr - 1] = 0
                self.count_base[addr - 1] = self._counts(self.x)[addr - 1]
                self.events.append((t, f"slave {addr} restarted"))
        counts = self._counts(self.x)
        out = [sl.step(c) for sl, c in zip(self.slaves, counts)]
        for i, sl in enumerate(self.slaves):
            n = sl.watchdog_trips
            if n > self.trips_seen[i]:
                self.trips_seen[i] = n
                self.trips.append((t, i + 1))
                self.events.append((t, f"slave {i + 1}: watchdog tripped, output 0"))
        self.next_sample += self.dt_ns
        if not self.started or t_ns < self.t_start:
            return True                    # the plant stands still until the first SYNC
        clip = [float(sl.last_clipped) for sl in self.slaves]
        self.periods.append((t, *self.x, *out, *clip))
        run = self.run
        k = min(self.j // self.per_tick + self.k0, self.n)
        jj = self.j % self.per_tick
        cmd = Command((out[0], out[1], out[2]), (out[3], out[4], out[5]))
        self.x_prev = self.x
        if self.twin is None:
            smp = run.samples
            u = Input(cmd.u, cmd.tau, (smp[k, 0], smp[k, 1], smp[k, 2]),
                      (smp[k, 3], smp[k, 4], smp[k, 5]))
            # The time arguments and steps of omms.kernels.loop.advance: the same floats.
            t_rk = run.tk[k] + jj * (run.servo.dt if run.servo.slaves.on else self.h)
            x = self.K.plant.rk4(t_rk, self.x, u, run.plant, self.h, self.nsub)
            if not self.K.loop.finite(x):
                self.status = f"stopped after t = {t:.3f} s: plant state diverged"
                return False
            self.x = x
        else:
            ok = self.twin.hold(cmd, run.tk[k], jj * self.stride, self.stride,
                                run.plant.disturbance)
            if not ok or not self.twin.finite():
                self.status = f"stopped after t = {t:.3f} s: plant state diverged"
                return False
            self.x = self.twin.state()
        self.j += 1
        return True

    def advance(self, until: int, stop_at_master: bool) -> None:
        """Run the world to ``until`` (ns): every event before it, the arrivals at it, not
        the servo sample at it. With ``stop_at_master`` (lockstep), stop at the first
        instant at which a frame reaches the master (or the master's inter-byte timeout
        fires), before that instant's servo sample."""
        while not self.stop:
            t = self._next_event()
            if t > until:
                self.t = max(self.t, until)
                return
            self.t = max(self.t, t)
            if stop_at_master:
                idle = [n for n, ti in self.master_idle.items() if ti is not None and ti <= t]
                if idle:
                    for n in idle:
                        self.master_idle[n] = None
                        self.master_rx[n].timeout()
                    return
            if self._instant(t) and stop_at_master:
                return
            if self.next_sample == t and t < until:
                if not self._sample():
                    self.stop = "diverged"
                    return
                if self.mode == "wall":
                    self._lag(t)
            elif self.next_sample == t:
                self.t = until
                return

    def _envelopes(self) -> None:
        """Lockstep: TIME(now, n) and the n bytes that reached the master, on each link."""
        for name, port in self.ports.items():
            data = bytes(self.to_master[name])
            self.to_master[name].clear()
            port.write(pr.encode(pr.SIMULATOR, pr.TIME, 0, pr.pack(pr.TIME, self.t, len(data)))
                       + data)

    # -- the two modes ------------------------------------------------------------------

    def _read_until_markers(self):
        """Lockstep: the master's frames up to its WAIT (or BYE) on each link, blocking.
        Returns ``until`` (ns), or None when the run is over."""
        want = set(self.ports)
        until, bye = None, False
        held = {name: [] for name in self.ports}
        fds = {p.fileno(): n for n, p in self.ports.items()}
        if self.life is not None:
            fds[self.life] = "life"
        while want and not self.stop:
            r, _, _ = select.select(list(fds), [], [], 1.0)
            for fd in r:
                name = fds[fd]
                if name == "life":
                    if not os.read(self.life, 64):
                        self.stop = "master gone"
                        self.status = "the master's process ended (its life pipe closed)"
                    continue
                data = self.ports[name].read()
                if self.ports[name].closed:
                    self.stop = "ports closed"
                    self.status = "the master closed its links"
                    break
                u, b = self._from_master(name, data, held[name])
                if u is not None or b:
                    want.discard(name)
                    until = u if u is not None else until
                    bye |= b
        self._put(held)
        if self.stop:
            return None
        if bye:
            self.bye = True
            return None
        return until

    def loop_lockstep(self) -> None:
        while not self.stop:
            until = self._read_until_markers()
            if until is None:
                break
            self.waits += 1
            self.advance(max(until, self.t), stop_at_master=True)
            self._envelopes()
        if self.bye:
            self.advance(self.t + int(COAST_S * 1e9), stop_at_master=False)

    def _wall_now(self) -> int:
        return int((time.perf_counter_ns() - self.epoch) * self.speed)

    def _lag(self, t_sample: int) -> None:
        lag = (self._wall_now() - t_sample) * 1e-9
        if lag > self.lag_max:
            self.lag_max, self.lag_t = lag, self.plant_time(t_sample)
        self.late_periods += lag > self.dt

    def loop_wall(self) -> None:
        if self.cfg.get("realtime"):
            from .clock import realtime_setup
            self.realtime = realtime_setup()
        self.epoch = time.perf_counter_ns()
        fds = {p.fileno(): n for n, p in self.ports.items()}
        if self.life is not None:
            fds[self.life] = "life"
        end = None
        while not self.stop:
            now = self._wall_now()
            if end is not None and now >= end:
                break
            if self.started and self.plant_time(now) > self.duration + 2.0:
                break                       # the master should have said BYE by now
            self.t = max(self.t, now)
            for name, port in self.ports.items():
                data = port.read()
                if port.closed:
                    self.stop = "ports closed"
                    self.status = "the master closed its links"
                if data:
                    _u, bye = self._from_master(name, data)
                    if bye and end is None:
                        self.bye = True
                        end = now + int(COAST_S * 1e9)
            self.advance(now + 1, stop_at_master=False)
            for name, port in self.ports.items():
                if self.to_master[name]:
                    port.write(bytes(self.to_master[name]))
                    self.to_master[name].clear()
                port.flush()
            wait = (self._next_event() - self._wall_now()) / self.speed * 1e-9
            if wait > 0:
                if self.j % 1000 == 0 and wait > 0.3 * self.dt / self.speed:
                    gc.collect(0)
                r, _, _ = select.select(list(fds), [], [], min(wait, _NAP))
                if self.life in r and not os.read(self.life, 64):
                    self.stop = "master gone"
                    self.status = "the master's process ended (its life pipe closed)"

    def serve(self) -> None:
        """The robot's life: lockstep or wall, until it ends (module docstring)."""
        gc.disable()
        try:
            if self.mode == "lockstep":
                self.loop_lockstep()
            else:
                self.loop_wall()
        finally:
            gc.enable()

    def log(self, path: str) -> None:
        slaves = [sl.counters() for sl in self.slaves] + self.before_restart
        counters = {"wires": {k: w.counters() for k, w in self.wires.items()},
                    "slaves": slaves, "board": self.board.counters(),
                    "status": self.status, "events": self.events, "k0": self.k0,
                    "lag_max_s": self.lag_max, "lag_at_s": self.lag_t,
                    "late_periods": self.late_periods, "mode": self.mode,
                    "per_tick": self.per_tick, "waits": self.waits,
                    "realtime": getattr(self, "realtime", None),
                    "sim_time_s": self.t * 1e-9}
        np.savez(path, periods=np.array(self.periods, dtype=float).reshape(-1, 28),
                 syncs=np.array(self.syncs, dtype=float).reshape(-1, 3),
                 trips=np.array(self.trips, dtype=float).reshape(-1, 2),
                 counters=json.dumps(counters))


def slave_configs(servo, dt: float, T: float) -> list[dict]:
    """The six slaves' configurations (omms.system.firmware.CSlave keywords).

    ``servo`` is the run's Servo record (omms.sim.pack.servo_record), ``dt`` the slaves' period
    (s) and ``T`` the master's. Without the hierarchy the slaves pass the master's command
    through (``kp = ki = 0``: the paper's single-rate loop, the command held over the
    period). The watchdog is five master periods (docs/protocol.md).
    """
    p = servo.slaves
    if not p.on:
        z = (0.0, 0.0, 0.0)
        p = p._replace(joint_kp=z, joint_ki=z, wheel_kp=z, wheel_ki=z, ramp=False)
    sv = servo._replace(dt=dt, slaves=p)
    return [slave_config(sv, ch, watchdog=5 * T) for ch in range(6)]


def _die_with_parent(parent: int) -> None:
    """SIGTERM to this process when its parent ends (Linux's parent-death signal), and an
    end at once if the parent has already gone."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        pass                                  # not Linux: the life pipe still ends it
    if os.getppid() != parent:
        sys.exit(0)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    with open(argv[0]) as fh:
        cfg = json.load(fh)
    if cfg.get("parent"):
        _die_with_parent(int(cfg["parent"]))
    robot = None

    def on_signal(signum, _frame):
        if robot is not None:
            robot.stop = "signal"
            robot.status = f"stopped by signal {signal.Signals(signum).name}"
        else:
            sys.exit(0)

    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, on_signal)
    robot = Robot(cfg)
    try:
        robot.serve()
    finally:
        robot.log(cfg["log"])
        # Power off: whatever the end, the slaves hold no more drive.
        for sl in robot.slaves:
            sl.restart()
    return 0


if __name__ == "__main__":
    sys.exit(main())
