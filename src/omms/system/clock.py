"""The master's clocks: the wall clock of a real-time loop, or the simulator's (lockstep).

The master's logic (omms.system.master) asks its clock two things: :meth:`now` (simulated
time, integer ns) and :meth:`wait` (until a frame arrives on a link or a deadline, and the
frames that came). Two clocks answer:

* :class:`WallClock` (``omms realtime --clock wall``, and against real devices): the time
  is the monotonic clock's since the run's start, times the run's speed; a wait sleeps in
  ``select(2)`` on the links until a byte comes or the deadline, without spinning. A
  process may also get the real-time scheduler and locked memory (:func:`realtime_setup`).
* :class:`LockstepClock` (``--clock lockstep``): the master has no time of its own. A wait
  sends WAIT(deadline) on each link and reads the simulator's answer, TIME(now, length) and
  the line's bytes that reached the master at ``now`` (docs/protocol.md, "Lockstep"); the
  master's time is then ``now``. The host's speed and load change nothing in the run.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import select
import time

from . import protocol as pr
from .link import LinkLost

__all__ = ["WallClock", "LockstepClock", "realtime_setup", "realtime_end",
           "SIMULATOR_SILENCE_S"]

#: How long (wall s) a lockstep master waits for the simulator's answer before it calls the
#: link lost (the simulator died without closing its end, or hangs).
SIMULATOR_SILENCE_S = 120.0


class WallClock:
    """Simulated time from the monotonic clock (module docstring).

    Parameters
    ----------
    links : dict of Link
    speed : float
        Simulated seconds per wall second.
    simulator : bool
        The links lead to a simulated robot (omms.system.robot), which is told BYE at the end.
    """

    lockstep = False

    def __init__(self, links: dict, speed: float = 1.0, simulator: bool = False):
        self.links = links
        self.speed = float(speed)
        self.simulator = simulator      # the other ends are a simulated robot (it gets BYE)
        self._epoch = time.perf_counter_ns()

    def now(self) -> int:
        """Simulated ns since the clock started."""
        return int((time.perf_counter_ns() - self._epoch) * self.speed)

    def wall(self, t_ns: int) -> float:
        """The ``time.perf_counter()`` value (s) at which it is ``t_ns`` of simulated time."""
        return (self._epoch + t_ns / self.speed) * 1e-9

    def wait(self, deadline_ns: int) -> list:
        """Until a byte arrives on a link or ``deadline_ns``: ``[(link name, Frame)]``.

        One ``select(2)`` (it wakes at the first byte), then every link read; a deadline in
        the past reads without waiting.
        """
        left = (deadline_ns - self.now()) / self.speed * 1e-9
        if left > 0:
            try:
                select.select([lk.fileno() for lk in self.links.values()], [], [], left)
            except InterruptedError:      # a signal: the caller looks at its flag
                pass
        now = self.now()
        out = []
        for name, lk in self.links.items():
            out += [(name, fr) for fr in lk.receive(now)]
        return out

    def stall(self, d_ns: int) -> list:
        """The master stops for ``d_ns`` of simulated time (a fault): it reads nothing (what
        arrives meanwhile waits in the port, read after the stall). Returns []."""
        time.sleep(d_ns / self.speed * 1e-9)
        return []

    def bye(self) -> None:
        """The run is over: BYE to a simulated robot (a real device gets nothing)."""
        if not self.simulator:
            return
        for lk in self.links.values():
            try:
                lk.marker(pr.BYE)
            except LinkLost:
                pass


class LockstepClock:
    """The simulator's time (module docstring); ``links`` by name, as the master's."""

    lockstep = True

    def __init__(self, links: dict):
        self.links = links
        self.t = 0
        self.waits = 0
        self._env = {name: pr.Parser() for name in links}
        self._raw = {name: bytearray() for name in links}

    def now(self) -> int:
        return self.t

    def wait(self, deadline_ns: int) -> list:
        """WAIT(``deadline_ns``) on each link, then the simulator's TIME and bytes on each:
        ``[(link name, Frame)]`` that reached the master at the new :meth:`now`."""
        deadline_ns = max(int(deadline_ns), self.t)
        payload = pr.pack(pr.WAIT, deadline_ns)
        for lk in self.links.values():
            lk.marker(pr.WAIT, payload)
        self.waits += 1
        got = {name: self._envelope(name) for name in self.links}
        times = {t for t, _ in got.values()}
        if len(times) != 1:
            raise LinkLost("lockstep", f"the simulator's links disagree on the time: {times}")
        self.t = times.pop()
        out = []
        for name, (_t, data) in got.items():
            lk = self.links[name]
            if data:
                lk._last_rx = self.t
                frames = lk.parser.feed(data)
                lk.received += len(frames)
            else:
                frames = lk.idle(self.t)
            out += [(name, fr) for fr in frames]
        return out

    def _envelope(self, name: str) -> tuple[int, bytes]:
        """One TIME(now, length) and its ``length`` bytes from link ``name`` (blocking)."""
        lk, env, raw = self.links[name], self._env[name], self._raw[name]
        end = time.monotonic() + SIMULATOR_SILENCE_S
        head = None
        while True:
            if head is None:
                # The envelope's header is a whole frame: look for it at the front.
                if len(raw) >= pr.frame_bytes(pr.TIME):
                    n = pr.frame_bytes(pr.TIME)
                    frames = env.feed(bytes(raw[:n]))
                    if (len(frames) != 1 or frames[0].addr != pr.SIMULATOR
                            or frames[0].type != pr.TIME):
                        raise LinkLost(name, "the simulator's stream is out of step "
                                             f"(expected TIME, got {bytes(raw[:n]).hex()})")
                    del raw[:n]
                    head = pr.unpack(pr.TIME, frames[0].payload)
                    lk.markers += 1
            if head is not None and len(raw) >= head[1]:
                data = bytes(raw[:head[1]])
                del raw[:head[1]]
                return head[0], data
            left = end - time.monotonic()
            if left <= 0:
                raise LinkLost(name, f"no answer from the simulator within "
                                     f"{SIMULATOR_SILENCE_S:g} s")
            try:
                r, _, _ = select.select([lk.fileno()], [], [], min(left, 1.0))
            except InterruptedError:
                r = []
            if r:
                # A closed other end is EIO (LinkLost, from the port); an empty read is
                # what a raw terminal (VMIN = VTIME = 0) gives when it has nothing.
                raw.extend(lk.port.read())

    def stall(self, d_ns: int) -> list:
        """The master stops for ``d_ns`` (a fault): the simulated world goes on; returns what
        reached the master meanwhile (``[(link name, Frame)]``), for it to read after."""
        end = self.t + d_ns
        pending = []
        while self.t < end:
            pending += self.wait(end)
        return pending

    def bye(self) -> None:
        """BYE on each link: the simulator ends the run."""
        for lk in self.links.values():
            try:
                lk.marker(pr.BYE)
            except LinkLost:
                pass


def realtime_setup(priority: int = 50) -> dict:
    """Ask for the real-time scheduler (``SCHED_FIFO`` at ``priority``) and locked memory
    (``mlockall``) for this process; ``{"sched_fifo": ..., "mlockall": ...}``, each True or
    the reason it was refused (a process without CAP_SYS_NICE / CAP_IPC_LOCK gets neither,
    and runs as an ordinary process)."""
    out = {}
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        out["sched_fifo"] = True
    except (OSError, AttributeError) as exc:
        out["sched_fifo"] = f"refused: {exc}"
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        MCL_CURRENT, MCL_FUTURE = 1, 2
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            out["mlockall"] = True
        else:
            out["mlockall"] = f"refused: {os.strerror(ctypes.get_errno())}"
    except OSError as exc:
        out["mlockall"] = f"refused: {exc}"
    return out


def realtime_end() -> None:
    """Back to an ordinary process (after the loop: what follows, the merge and the offline
    run, must not run at real-time priority)."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass
    try:
        ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").munlockall()
    except OSError:
        pass
