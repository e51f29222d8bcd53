"""The master: the omms control tick every ``dt_control``, over the links (docs/protocol.md).

The master of Section 4.4 (a PIC18F452) runs the laws about every 10 ms. It knows only what
comes over its two links: the slaves' encoder counts and mean outputs (STATUS) and the sensor
board's ADC codes (SENSOR_REPORT). Each tick (docs/protocol.md, "A tick") it

1. sends SYNC(k) on both links (every device latches) and polls each slave for its STATUS
   and the board for its report, one request outstanding per link, until the reply window;
2. computes **the same control tick as omms.simulate** (omms.kernels.tick.master_tick:
   the sensors' processing, the measurement record, the law, the singularity and finite
   checks) and applies the same loss-of-tracking rule (omms.sim.simulation.LostWatch) to the
   errors it measures;
3. sends each slave its set-point (the wheels' computed from the platform's through Eq. 6
   at the measured heading, omms.kernels.slaves.motor_setpoints) and waits for its ACK,
   resending within the tick; a slave that reported a watchdog trip or a restart gets RESET
   first.

Its time comes from a clock (omms.system.clock): the wall clock of a real-time loop, which
skips a tick that is late rather than running it in a burst, or the simulator's in a
lockstep run. It records each tick for the time series and ``timing.json``.

(Longer than 600 lines: :class:`Master` is one state machine, start-up and calibration, the
exchange with its resends, the tick and the loop, over one state: the links, the requests
outstanding, the encoder tracks and the log. Split into modules, each part would take all of
that state as arguments.)
"""
from __future__ import annotations

import gc
import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..model.kinds import Plant
from .. import engine
from ..sim import laws as laws_mod
from ..sim import pack, plants
from ..kernels.records import Applied, Estimator, Readings, SensorState, Status
from ..sensors import calibration
from ..sim.simulation import LostWatch
from . import protocol as pr
from .counts import EncoderTrack
from .link import LinkLost

__all__ = ["Master", "MasterError", "Timing", "LINK_TIMEOUT_TICKS"]

#: Ticks without a valid frame from a slave after which it is lost and the run ends.
LINK_TIMEOUT_TICKS = 10
#: The wait between two HELLOs at power-up (s).
HELLO_EVERY = 0.05
#: What the master reads of each slave's configuration (docs/protocol.md, CONFIG items).
CONFIG_ITEMS = tuple(range(len(pr.CONFIG_ITEMS)))


class MasterError(RuntimeError):
    """The master cannot start (a device does not answer, or is not what it should be)."""


@dataclass(frozen=True)
class Timing:
    """The master's timing rules (docs/protocol.md, "Who talks when" and "A tick").

    reply_margin : float
        s added to an answer's own time on the line (its bytes at the baud and the device's
        turnaround) before a request is given up and sent again.
    retries : int
        How many times a request without an answer is sent again (same seq).
    reply_window : float
        Polling ends this fraction of a period after the tick.
    setpoint_window : float
        Set-points (and their resends) end this fraction of a period after the tick.
    turnaround : float
        s, a device's longest time to start its answer, beyond two character times.
    """
    reply_margin: float = 1e-3
    retries: int = 2
    reply_window: float = 0.5
    setpoint_window: float = 0.9
    turnaround: float = 50e-6


class _Request:
    """One request of an exchange and what answers it."""
    __slots__ = ("addr", "mtype", "payload", "answer", "accept", "tries", "seq", "sent",
                 "reply", "timeout")

    def __init__(self, addr, mtype, payload=b"", answer=None, *, accept=None):
        self.addr, self.mtype, self.payload = addr, mtype, payload
        self.answer = answer           # the answer's type (for its length on the line)
        self.accept = accept           # frame -> bool; default: from addr, of type answer
        self.tries = 0
        self.seq = None
        self.sent = 0
        self.reply = None
        self.timeout = 0


class Master:
    """The master process's logic over two links (module docstring).

    Parameters
    ----------
    scenario : Scenario
    links : dict
        ``{"bus": Link, "sensors": Link}`` (omms.system.link); ``sensors`` may be missing
        (a master against a bus alone: the touch sensor is then read as lost).
    clock : WallClock or LockstepClock
    duration : float
        Simulated seconds to run (``n = duration / dt_control`` ticks after tick 0).
    law : object, optional
        A Python law (omms.sim.laws) instead of the scenario's built-in.
    faults : FaultSpec, optional
        The master's own faults (``master_stall``).
    timing : Timing
    """

    def __init__(self, scenario, links: dict, clock, duration: float, *, law=None, faults=None,
                 timing: Timing = Timing()):
        self.s = scenario
        self.links = links
        self.clock = clock
        self.timing = timing
        self.T = scenario.sim.dt_control
        self.T_ns = int(round(self.T * 1e9))
        self.n = int(round(duration / self.T))
        self.faults = faults
        self.K = engine.get(scenario.engine)
        # The friction formula as the plant has it (the twin's friction is its contacts'):
        # the master never reads it, the run folder's fd columns do (omms.system.realtime).
        friction = plants.backend(scenario.plant).friction_formula
        run, _x0, st = pack.run_records(scenario, self.n + 1, friction=friction)
        self.run = run
        self.law_state = st.law
        self.sensor_state = st.sensors
        self.slot = laws_mod.LawSlot(law, scenario, run) if law is not None else None
        self._tick_fn = engine.master_tick(scenario.engine, law=self.slot is not None)
        self.slaves_on = scenario.hierarchy.enabled
        self.watch = LostWatch(scenario.sim, self.T)
        self.status = {a: None for a in pr.SLAVES}      # the latest STATUS fields of each
        self.status_tick = {a: None for a in pr.SLAVES}
        self.tracks = {a: EncoderTrack() for a in pr.SLAVES}
        self.boot_seen = {a: False for a in pr.SLAVES}
        self.heard = {a: 0 for a in pr.SLAVES}            # ticks since a valid frame
        self.not_asked = {a: 0 for a in pr.SLAVES}        # polls the window left out
        self.answered = {a: 0 for a in pr.SLAVES}         # ticks with a fresh STATUS
        self.report = None
        self.devices = {}                                 # addr -> {"version", "config"}
        self.log = []                                     # per tick: what it saw and did
        self.events = []
        self.skipped = []                                 # ticks skipped (late)
        self.missing = {"status": 0, "report": 0}
        self.stale = 0                                    # STATUS of an older SYNC
        self.late = 0                                     # answers after their timeout
        self.errors = 0                                   # ERROR frames from devices
        self.unanswered = {"poll": 0, "report": 0, "setpoint": 0, "reset": 0}
        self.resets = 0
        self.sent = {}                  # tick -> the six commands sent (u1..u3 V, tau1..3 N m)
        self.code = Status.RUNNING
        self.stop_reason = ""
        self.stop_signal = 0            # a signal's number, set by the process's handler
        self.board_silent = 0
        self.theta0 = None
        self.t0_ns = 0
        self._k = 0

    # -- frames as they come --------------------------------------------------------

    def _dispatch(self, name: str, fr) -> None:
        """Whatever arrives, whenever: STATUS and SENSOR_REPORT are data (late or not)."""
        link = self.links[name]
        if fr.addr == pr.SIMULATOR or fr.type not in pr.DEVICE_TYPES:
            link.rejected += 1
            return
        link.note_device_seq(fr)
        if fr.addr in self.heard:
            self.heard[fr.addr] = 0
        try:
            fields = pr.unpack(fr.type, fr.payload)
        except Exception:                    # noqa: BLE001 - a wrong length: rejected
            link.rejected += 1
            return
        if fr.type == pr.STATUS and fr.addr in self.status:
            self._observe(fr.addr, fields)
        elif fr.type == pr.SENSOR_REPORT and fr.addr == pr.BOARD:
            if fields[0] == (self._k & 0xFFFFFFFF):
                self.report = fields
        elif fr.type == pr.ERROR:
            self.errors += 1
            if len(self.events) < 1000:
                self.events.append((self.clock.now() * 1e-9,
                                    f"{name}: ERROR {fields} from {fr.addr:#04x}"))

    def _observe(self, a: int, st: tuple) -> None:
        """A STATUS of slave ``a`` (its snapshot of the SYNC of ``st[0]``)."""
        tick = st[0]
        if tick == pr.NO_TICK:
            return
        k = self._k
        # The tick field is the SYNC's 32-bit tick: the most recent tick <= k with it.
        tick = k - ((k - tick) & 0xFFFFFFFF)
        if tick != k:
            self.stale += 1                 # the slave missed this tick's SYNC (or is late)
        if self.status_tick[a] is not None and tick <= self.status_tick[a]:
            return                          # a snapshot already seen (a repeated POLL)
        self.status[a], self.status_tick[a] = st, tick
        restarted = False
        if st[3] & pr.FLAG_BOOT:
            restarted = bool(self.tracks[a].known) and not self.boot_seen[a]
            self.boot_seen[a] = True
            if restarted:
                self.events.append((tick * self.T, f"slave {a} restarted: its count re-based"))
        else:
            self.boot_seen[a] = False
        self.tracks[a].observe(tick, int(st[1]), restarted)

    # -- requests ---------------------------------------------------------------------

    def _timeout_ns(self, link, req: _Request) -> int:
        """The reply timeout of ``req`` on ``link``: the answer's bytes and the request's at
        the line's baud, the turnaround (plus two characters), the margin."""
        tm = self.timing
        nbytes = pr.frame_bytes(req.mtype) + (pr.frame_bytes(req.answer) if req.answer else 0)
        return int(round((tm.turnaround + tm.reply_margin) * 1e9
                         + (nbytes + 2) * link.byte_ns))

    def _exchange(self, plan: dict, deadline_ns: int, retries: int | None = None) -> None:
        """Run the requests of ``plan`` (``{link name: [requests]}``): each link's in turn,
        one outstanding at a time, the links side by side, until all are answered or given
        up, or ``deadline_ns``. Each request's ``reply`` is its answer (or None)."""
        retries = self.timing.retries if retries is None else retries
        queues = {name: deque(reqs) for name, reqs in plan.items() if reqs}
        active = {}
        clock = self.clock
        while queues or active:
            now = clock.now()
            if now >= deadline_ns:
                break
            for name in list(queues):
                if name not in active:
                    req = queues[name].popleft()
                    if not queues[name]:
                        del queues[name]
                    link = self.links[name]
                    req.timeout = req.timeout or self._timeout_ns(link, req)
                    req.seq = link.send(req.addr, req.mtype, req.payload)
                    req.tries, req.sent = 1, now
                    active[name] = req
            idle = False
            for name, req in list(active.items()):
                if now >= req.sent + req.timeout:
                    if req.tries <= retries:
                        self.links[name].send(req.addr, req.mtype, req.payload, seq=req.seq)
                        req.tries += 1
                        req.sent = now
                    else:
                        del active[name]
                        self._given_up(req)
                        idle |= name in queues   # its next request goes out at once
            if not active and not queues:
                break
            if idle:
                continue
            wake = min([r.sent + r.timeout for r in active.values()] + [deadline_ns])
            for name, fr in clock.wait(wake):
                self._dispatch(name, fr)
                req = active.get(name)
                if req is not None and self._answers(req, fr):
                    req.reply = fr
                    if clock.now() > req.sent + req.timeout:
                        self.late += 1
                    del active[name]
            self._check_signal()
        for req in active.values():
            self._given_up(req)
        for reqs in queues.values():
            for req in reqs:
                self._given_up(req)

    @staticmethod
    def _answers(req: _Request, fr) -> bool:
        if fr.addr != req.addr:
            return False
        if req.accept is not None:
            return req.accept(fr)
        if fr.type == pr.ERROR:
            return True
        if fr.type != req.answer:
            return False
        if fr.type == pr.ACK:
            return len(fr.payload) == 3 and fr.payload[0] == req.seq
        return True

    def _given_up(self, req: _Request) -> None:
        kind = {pr.POLL: "poll", pr.SENSOR_REQUEST: "report", pr.SETPOINT: "setpoint",
                pr.RESET: "reset"}.get(req.mtype)
        if kind is not None and req.reply is None:
            self.unanswered[kind] += 1

    def _check_signal(self) -> None:
        if self.stop_signal and not self.stop_reason:
            self.stop_reason = "interrupted"

    # -- power-up ---------------------------------------------------------------------

    def start(self, timeout: float = 5.0) -> None:
        """HELLO, VERSION, CONFIG, RESET and the potentiometers' calibration
        (docs/protocol.md, "A tick", power-up). A device that does not answer HELLO within
        ``timeout`` s (HELLO again every 50 ms), or is of the wrong kind, is a MasterError."""
        sensors = "sensors" in self.links
        every = int(HELLO_EVERY * 1e9)
        tries = max(1, int(timeout / HELLO_EVERY))
        hello = pr.pack(pr.HELLO, pr.VERSION)
        plan = {"bus": [self._req(a, pr.HELLO, hello, pr.HELLO_ACK, every) for a in pr.SLAVES]}
        if sensors:
            plan["sensors"] = [self._req(pr.BOARD, pr.HELLO, hello, pr.HELLO_ACK, every)]
        end = self.clock.now() + int(timeout * 1e9) * (len(pr.SLAVES) + 1)
        self._exchange(plan, end, retries=tries)
        missing = [r.addr for reqs in plan.values() for r in reqs
                   if r.reply is None or r.reply.type != pr.HELLO_ACK]
        if missing:
            raise MasterError("no HELLO_ACK from " + ", ".join(f"{a:#04x}" for a in missing)
                              + f" within {timeout:g} s")
        for reqs in plan.values():
            for r in reqs:
                version, kind = pr.unpack(pr.HELLO_ACK, r.reply.payload)
                want = (pr.KIND_BOARD if r.addr == pr.BOARD else
                        pr.KIND_WHEEL if r.addr in pr.WHEELS else pr.KIND_JOINT)
                if kind != want:
                    raise MasterError(f"device {r.addr:#04x} says it is of kind {kind}, "
                                      f"not {want} (0 wheel, 1 joint, 2 sensor board)")
                self.devices[r.addr] = {"protocol": version, "kind": kind}
        # What each device is: its firmware's version and (slaves) its configuration.
        plan = {"bus": [self._req(a, pr.VERSION_READ, b"", pr.VERSION_REPLY)
                        for a in pr.SLAVES]
                + [self._req(a, pr.CONFIG_READ, pr.pack(pr.CONFIG_READ, i), pr.CONFIG)
                   for a in pr.SLAVES for i in CONFIG_ITEMS]}
        if sensors:
            plan["sensors"] = [self._req(pr.BOARD, pr.VERSION_READ, b"", pr.VERSION_REPLY)]
        self._exchange(plan, self.clock.now() + int(timeout * 1e9))
        for reqs in plan.values():
            for r in reqs:
                if r.reply is None or r.reply.type == pr.ERROR:
                    continue
                d = self.devices[r.addr]
                if r.mtype == pr.VERSION_READ:
                    v = pr.unpack(pr.VERSION_REPLY, r.reply.payload)
                    d["firmware"] = f"{v[2]}.{v[3]}.{v[4]}"
                else:
                    item, value = pr.unpack(pr.CONFIG, r.reply.payload)
                    d.setdefault("config", {})[pr.CONFIG_ITEMS[item]] = value
        self._check_configs()
        self._reset_all()
        self._calibrate(timeout)

    def _check_configs(self) -> None:
        """Each slave's configuration as read against the one the scenario's slaves have
        (omms.system.robot.slave_configs): a difference is an event, not a stop."""
        from .robot import samples_per_tick, slave_configs
        sv = self.run.servo
        dt = self.T / samples_per_tick(self.s, self.s.plant == Plant.MUJOCO)
        for want in slave_configs(sv, dt, self.T):
            a = want["address"]
            got = self.devices.get(a, {}).get("config")
            if got is None:
                self.events.append((0.0, f"slave {a}: its configuration could not be read"))
                continue
            for key, value in want.items():
                if key == "address" or key not in got:
                    continue
                v = float(value)
                if not math.isclose(got[key], v, rel_tol=1e-12, abs_tol=1e-15):
                    self.events.append((0.0, f"slave {a} is configured with {key} = "
                                             f"{got[key]:g}; the scenario's slaves with {v:g}"))

    def _req(self, addr, mtype, payload, answer, timeout_ns: int = 0) -> _Request:
        r = _Request(addr, mtype, payload, answer)
        r.timeout = timeout_ns
        return r

    def _reset_all(self) -> None:
        plan = {"bus": [self._req(a, pr.RESET, b"", pr.ACK) for a in pr.SLAVES]}
        self._exchange(plan, self.clock.now() + int(1e9))

    def _calibrate(self, timeout: float) -> None:
        """The joints' absolute angles: the pots at rest, averaged (docs/sensors.md)."""
        K = self.K
        sn = self.run.sensing
        if "sensors" in self.links:
            chans = self.s.sensors.joint.pot_channels()
            reads = []
            for _ in range(self.s.sensors.pot_startup_samples):
                r = self._req(pr.BOARD, pr.SENSOR_REQUEST, pr.pack(pr.SENSOR_REQUEST, 1),
                              pr.SENSOR_REPORT, int(HELLO_EVERY * 1e9))
                self._exchange({"sensors": [r]}, self.clock.now() + int(timeout * 1e9),
                               retries=max(1, int(timeout / HELLO_EVERY)))
                if r.reply is None or r.reply.type != pr.SENSOR_REPORT:
                    raise MasterError(f"no SENSOR_REPORT of the potentiometers within "
                                      f"{timeout:g} s")
                rep = pr.unpack(pr.SENSOR_REPORT, r.reply.payload)
                from ..kernels import adc
                reads.append([adc.pot_value(float(rep[4 + i]), chans[i]) for i in range(3)])
            theta0 = tuple(float(v) for v in np.mean(np.array(reads), axis=0))
        else:
            theta0 = tuple(float(v) for v in self.s.theta0)
        if calibration.draw(self.s).fixture or "sensors" not in self.links:
            # Homed in a fixture (omms.sensors.calibration): its angles are the absolute
            # ones; the pots were read all the same, as the offline run reads them.
            theta0 = tuple(float(v) for v in self.s.theta0)
        sn = sn._replace(theta0=theta0)
        self.run = self.run._replace(sensing=sn)
        # At rest at power-up: the encoders read 0, the estimators start there.
        zero = (0.0, 0.0, 0.0)
        th_hat, w_hat = K.sensing.encoder_angles(Readings(zero, zero, False, 0.0, 0.0, 0.0), sn)
        ss = self.sensor_state
        self.sensor_state = SensorState(ss.q_WC, w_hat, Estimator(th_hat, zero),
                                        Estimator(w_hat, zero))
        self.theta0 = theta0

    def warm(self) -> None:
        """Run the compiled kernels of a tick once, results discarded: a kernel's first call
        loads its machine code (tens of ms), which must not happen on the schedule."""
        z = (0.0, 0.0, 0.0)
        rd = Readings(z, z, True, 512.0, 512.0, 0.0)
        if self.slot is None:
            self._tick_fn(0, rd, self.sensor_state, Applied(z, z, (False,) * 6),
                          self.law_state, self.run, 0)
        from ..kernels.records import Setpoints
        self.K.slaves.motor_setpoints(Setpoints(z, z, z, z), 0.0, 1.0, 1.0)

    # -- one tick -----------------------------------------------------------------------

    def _applied(self, k: int, a: int) -> float:
        """What slave ``a`` applied over the period before tick ``k`` (V or N m), on average.

        Its STATUS of tick ``k`` says it. Without it (lost, late), the latest STATUS's mean
        shifted by how much the master's own command for the period changed since the
        period that mean covers: the slave's feedback part taken as unchanged, its
        feed-forward as the master sent it (the disturbance observer reads these).
        """
        st = self.status[a]
        if st is None:
            return 0.0
        j = self.status_tick[a]
        i = pr.SLAVES.index(a)
        if j == k:
            return float(st[2])
        now, then = self.sent.get(k - 1), self.sent.get(j - 1)
        if now is None or then is None:
            return float(st[2])
        return float(st[2]) + now[i] - then[i]

    def tick(self, k: int) -> None:
        """Tick ``k`` at its time (docs/protocol.md, "A tick"); appends to :attr:`log`."""
        clock, tm = self.clock, self.timing
        self._k = k
        t_start = clock.now()
        wall_start = time.perf_counter()
        t_sched = self.t0_ns + k * self.T_ns
        sensors = "sensors" in self.links
        self.report = None
        sync = pr.pack(pr.SYNC, k & 0xFFFFFFFF)
        for name in self.links:
            self.links[name].send(pr.BROADCAST, pr.SYNC, sync)
        # Each tick starts with the next slave: where the window cannot hold six polls (a
        # link with a long round trip), every slave is still asked every few ticks.
        order = pr.SLAVES[k % 6:] + pr.SLAVES[:k % 6]
        polls = [self._req(a, pr.POLL, b"", pr.STATUS) for a in order]
        plan = {"bus": polls}
        if sensors:
            plan["sensors"] = [self._req(pr.BOARD, pr.SENSOR_REQUEST,
                                         pr.pack(pr.SENSOR_REQUEST, 0), pr.SENSOR_REPORT)]
        self._exchange(plan, t_sched + int(tm.reply_window * self.T_ns))
        t_replies = clock.now()
        for r in polls:
            if r.tries == 0:
                self.not_asked[r.addr] += 1
        fresh = sum(self.status_tick[a] == k for a in pr.SLAVES)
        for a in pr.SLAVES:
            self.answered[a] += self.status_tick[a] == k
        self.missing["status"] += len(pr.SLAVES) - fresh
        for a in pr.SLAVES:
            self.heard[a] += 1
        rep = self.report
        if rep is None:
            self.missing["report"] += 1
            if self.board_silent == 0:
                self.events.append((k * self.T, "no SENSOR_REPORT: the touch sensor is read "
                                                "as lost"))
            self.board_silent += 1
        elif self.board_silent:
            self.events.append((k * self.T, f"SENSOR_REPORT back after {self.board_silent} "
                                            "ticks"))
            self.board_silent = 0
        counts = [self.tracks[a].predict(k) for a in pr.SLAVES]
        flags = [int(self.status[a][3]) if self.status[a] is not None else pr.FLAG_NO_SETPOINT
                 for a in pr.SLAVES]
        means = [self._applied(k, a) for a in pr.SLAVES]
        clipped = tuple(bool(f & pr.FLAG_CLIPPED) for f in flags)
        rd = Readings((counts[3], counts[4], counts[5]), (counts[0], counts[1], counts[2]),
                      bool(rep is not None and rep[3]), float(rep[1]) if rep else 0.0,
                      float(rep[2]) if rep else 0.0, 0.0)
        applied = Applied((means[0], means[1], means[2]), (means[3], means[4], means[5]),
                          clipped)
        y, ref, kin, cmd, sp, self.sensor_state, self.law_state, log, code = self._tick_fn(
            k, rd, self.sensor_state, applied, self.law_state, self.run, self.slot or 0)
        lost = [a for a in pr.SLAVES if self.heard[a] >= LINK_TIMEOUT_TICKS]
        errors = np.array([[kin.e_o[0]], [kin.e_o[1]], [kin.e[0]], [kin.e[1]]])
        lost_row = (self.watch.feed_rows(errors, np.array([kin.detJ]), k)
                    if self.s.sim.stop_on_lost else -1)
        acks = {}
        if code == Status.SINGULAR:
            self.code, self.stop_reason = code, "arm Jacobian singular"
        elif code == Status.BAD_COMMAND:
            self.code, self.stop_reason = code, "non-finite control command"
        elif lost:
            who = ("any slave" if len(lost) == len(pr.SLAVES) else
                   ", ".join(f"slave {a}" for a in lost))
            why = ("the watchdogs stop the motors" if not any(self.not_asked[a] for a in lost)
                   else "the reply window ended before some polls: the link's round trip "
                        "is too long for six in it (docs/protocol.md, 'Budget')")
            self.stop_reason = (f"link lost: no answer from {who} for {LINK_TIMEOUT_TICKS} "
                                f"ticks ({why})")
        elif lost_row >= 0:
            self.stop_reason = f"lost tracking (the measured errors): {self.watch.reason}"
        else:
            acks = self._setpoints(k, cmd, sp, y.q_WC[2], flags, t_sched)
            self.sent[k] = (*cmd.u, *cmd.tau)
            self.sent.pop(k - 20, None)
        self.log.append({"k": k, "sched": t_sched, "start": t_start, "replies": t_replies,
                         "end": clock.now(), "wall_start": wall_start,
                         "wall_end": time.perf_counter(), "fresh": fresh,
                         "report": rep is not None, "kin": kin, "cmd": cmd, "log": log,
                         "means": means, "flags": flags, "acks": acks})

    def _setpoints(self, k: int, cmd, sp, phi: float, flags: list, t_sched: int) -> dict:
        """RESET where a slave reported a trip or a restart, then the six SETPOINTs, each
        acknowledged (docs/protocol.md); ``{addr: ACK result or None}``."""
        if self.slaves_on:
            m = self.run.controller.model
            rate, slope = self.K.slaves.motor_setpoints(sp, phi, m.L, m.r)
        else:
            rate = slope = (0.0,) * 6
        ff = (*cmd.u, *cmd.tau)
        reqs = []
        setpoint = {}
        for a in pr.SLAVES[k % 6:] + pr.SLAVES[:k % 6]:       # as the polls: none starved
            i = pr.SLAVES.index(a)
            if flags[i] & (pr.FLAG_WATCHDOG | pr.FLAG_BOOT) and self.status_tick[a] == k:
                # Back from a watchdog trip, or from a restart: RESET first, for the SETPOINT
                # that follows to be taken (a slave in its safe state ignores set-points;
                # RESET clears BOOT).
                reqs.append(self._req(a, pr.RESET, b"", pr.ACK))
                self.resets += 1
                why = "a watchdog trip" if flags[i] & pr.FLAG_WATCHDOG else "a restart"
                self.events.append((k * self.T, f"RESET to slave {a} (it reported {why})"))
            r = self._req(a, pr.SETPOINT, pr.pack(pr.SETPOINT, ff[i], rate[i], slope[i]),
                          pr.ACK)
            setpoint[a] = r
            reqs.append(r)
        self._exchange({"bus": reqs}, t_sched + int(self.timing.setpoint_window * self.T_ns))
        out = {}
        for a, r in setpoint.items():
            if r.reply is not None and r.reply.type == pr.ACK:
                out[a] = pr.unpack(pr.ACK, r.reply.payload)[1]
            else:
                out[a] = None
        return out

    # -- the run ------------------------------------------------------------------------

    def run_loop(self, progress=None) -> None:
        """Ticks ``0 .. n``, each at its time; a tick whose successor is already due is
        skipped (counted), never run late in a burst. Ends early on a stop (the law's
        checks, a loss of tracking, a lost link, a signal)."""
        clock = self.clock
        stalls = list(self.faults.master_stall) if self.faults is not None else []
        k = 0
        # No garbage collection on the schedule: a full collection walks every object of
        # the tick log, tens of ms at a random tick (a 46 ms gap, three ticks skipped and
        # every watchdog tripped in a 60 s run at real time, benchmarks/realtime.py). What
        # is there now is frozen out of the collector (before the schedule starts: this
        # first collection takes tens of ms itself); the young generation is collected in a
        # tick's idle time; reference cycles wait for the end.
        gc.collect()
        gc.freeze()
        gc.disable()
        # The ticks' times: on the clock's grid of periods, from the next after now.
        self.t0_ns = -(-clock.now() // self.T_ns) * self.T_ns
        try:
            while k <= self.n:
                due = self.t0_ns + k * self.T_ns
                now = clock.now()
                if now >= due + self.T_ns:
                    # Late by a whole period or more: the ticks that have passed are skipped.
                    k_now = min(self.n + 1, (now - self.t0_ns) // self.T_ns)
                    self.skipped.extend(range(k, k_now))
                    k = k_now
                    continue
                if not clock.lockstep and due - clock.now() > 0.4 * self.T_ns:
                    gc.collect(0)
                while clock.now() < due:
                    for name, fr in clock.wait(due):
                        self._dispatch(name, fr)
                    self._check_signal()
                    if self.stop_reason:
                        break
                if self.stop_reason:
                    break
                for t_stall, d in stalls:
                    if k * self.T >= t_stall:
                        stalls.remove((t_stall, d))
                        self.events.append((k * self.T, f"master stalls for {d:g} s"))
                        for name, fr in clock.stall(int(round(d * 1e9))):
                            self._dispatch(name, fr)
                        break
                if clock.now() >= due + self.T_ns:
                    continue                  # the stall made it late: skip it
                self.tick(k)
                if progress is not None:
                    progress(self, k)
                self._check_signal()
                if self.code != Status.RUNNING or self.stop_reason:
                    break
                k += 1
            else:
                self.code = Status.COMPLETED
        except LinkLost as exc:
            self.stop_reason = f"link lost: {exc}"
        except KeyboardInterrupt:
            self.stop_reason = "interrupted"
        finally:
            gc.enable()
            gc.unfreeze()

    def finish(self) -> None:
        """The end of a run: a broadcast RESET (every motor stops at its next sample; the
        watchdogs stop any the RESET does not reach), then, to a simulated robot, BYE. A run
        that completed holds its last tick's set-points over that tick's period first, as
        omms.simulate applies its last command."""
        try:
            if self.code == Status.COMPLETED:
                end = self.t0_ns + (self.n + 1) * self.T_ns
                while self.clock.now() < end and not self.stop_signal:
                    for name, fr in self.clock.wait(end):
                        self._dispatch(name, fr)
            self.links["bus"].send(pr.BROADCAST, pr.RESET)
        except LinkLost:
            pass
        self.clock.bye()

    def close(self) -> None:
        for link in self.links.values():
            link.port.close()
