"""The line of one link, as the robot process simulates it: bytes in time, faults, collisions.

Every frame sent on a link, by the master or by a device, is put on the :class:`Wire` at the
simulated time it leaves its sender (integer nanoseconds); the wire says when it arrives and
as what bytes. It reaches every other party on the link: on the multi-drop bus the master
and the other slaves, on the point-to-point sensor link the other end.

Two models of the line (``omms realtime --wire``):

* ``ideal``: a frame arrives the instant it leaves (plus the ``latency`` and ``jitter`` of
  the faults). With no faults, a lockstep run then equals ``omms run``.
* ``bytes``: the line runs at ``baud`` (8N1: 10 bits a byte). A frame occupies the line
  from when its sender starts it to its last bit; a sender's frames follow one another
  (its UART sends them back to back), and two senders whose frames overlap on the line
  **collide**: both arrive as garbage (counted). A frame arrives with its last byte.

The faults (omms.system.faults) act on each frame on the line, drawn from the run's fault
generator in the order the frames are sent: ``loss`` (the frame reaches nobody), ``corrupt``
(each bit flips), ``truncate`` (the frame loses its tail from a uniformly drawn byte on:
a sender reset in the middle of it), ``garbage`` (a burst of 1-16 random bytes on the line
just before the frame), ``latency`` and ``jitter`` (added to the arrival; a sender's
frames keep their order), ``cut_at``
(nothing passes once the plant's clock has reached it).
"""
from __future__ import annotations

import heapq

import numpy as np

__all__ = ["Wire", "IDEAL", "BYTES", "BITS_PER_BYTE", "byte_ns"]

IDEAL, BYTES = "ideal", "bytes"
#: A byte on the line at 8N1: a start bit, 8 data bits, a stop bit.
BITS_PER_BYTE = 10
#: The longest burst of garbage the ``garbage`` fault puts on the line, bytes.
GARBAGE_MAX = 16


def byte_ns(baud: float | None) -> float:
    """The time one byte takes on a line at ``baud`` (ns); 0 without a baud rate."""
    return 0.0 if not baud else BITS_PER_BYTE * 1e9 / baud


class Wire:
    """One link's line (module docstring).

    Parameters
    ----------
    name : str
        ``"bus"`` or ``"sensors"`` (for the counters).
    faults : FaultSpec
    rng : numpy.random.Generator
        The run's fault generator (shared by the links, drawn in sending order).
    baud : float, optional
        The line's rate for the ``bytes`` model; None for ``ideal``.
    """

    def __init__(self, name: str, faults, rng: np.random.Generator, baud: float | None = None):
        self.name = name
        self.f = faults
        self.rng = rng
        self.baud = baud
        self.byte = byte_ns(baud)
        self._queue = []             # (arrival ns, order, sender, bytearray, key)
        self._order = 0
        self._busy = {}              # sender -> ns at which its last frame ends on the line
        self._last = {}              # sender -> ns at which its last frame arrives
        self._on_line = []           # [start, end, sender, key] of frames not yet over
        self._frames = {}            # key -> [bytearray, collided]
        self.counts = {d: {"carried": 0, "lost": 0, "cut": 0, "corrupted": 0, "truncated": 0,
                           "garbage": 0, "collided": 0} for d in ("to_master", "to_devices")}
        self.line_ns = 0             # the time frames occupied the line, summed

    @property
    def ideal(self) -> bool:
        return self.baud is None

    def send(self, t_ns: int, sender, frame: bytes, t_plant: float = 0.0) -> None:
        """``frame`` leaves ``sender`` (``"master"`` or a device's address) at ``t_ns``;
        ``t_plant`` is the plant's clock then (s), for ``cut_at``."""
        d = "to_devices" if sender == "master" else "to_master"
        c = self.counts[d]
        f = self.f
        if t_plant >= f.cut_at:
            c["cut"] += 1
            return
        data = bytearray(frame)
        lost = bool(f.loss) and self.rng.random() < f.loss
        if f.truncate and self.rng.random() < f.truncate:
            data = data[:int(self.rng.integers(1, len(data)))]
            c["truncated"] += 1
        if f.corrupt:
            bits = np.unpackbits(np.frombuffer(bytes(data), dtype=np.uint8))
            flips = self.rng.random(bits.size) < f.corrupt
            if flips.any():
                data = bytearray(np.packbits(bits ^ flips).tobytes())
                c["corrupted"] += 1
        if f.garbage and self.rng.random() < f.garbage:
            n = int(self.rng.integers(1, GARBAGE_MAX + 1))
            data = bytearray(self.rng.integers(0, 256, n, dtype=np.uint8).tobytes()) + data
            c["garbage"] += 1
        delay = f.latency + (self.rng.uniform(0.0, f.jitter) if f.jitter else 0.0)
        if lost:
            c["lost"] += 1
            return
        start = max(t_ns, self._busy.get(sender, t_ns))
        end = start + int(round(len(data) * self.byte))
        self._busy[sender] = end
        self._order += 1
        key = self._order
        self._frames[key] = [data, False, d]
        if not self.ideal:
            self.line_ns += end - start
            self._on_line = [e for e in self._on_line if e[1] > t_ns]
            for other in self._on_line:
                if other[2] != sender and other[0] < end and start < other[1]:
                    self._collide(other[3])
                    self._collide(key)
            self._on_line.append([start, end, sender, key])
        # A line keeps the order of a sender's bytes: jitter delays a frame, never lets the
        # next one overtake it.
        arrival = max(end + int(round(delay * 1e9)), self._last.get(sender, 0))
        self._last[sender] = arrival
        heapq.heappush(self._queue, (arrival, key, sender))
        c["carried"] += 1

    def _collide(self, key: int) -> None:
        fr = self._frames.get(key)
        if fr is None or fr[1]:
            return
        fr[1] = True
        self.counts[fr[2]]["collided"] += 1
        # Two drivers on one line: the receivers read noise for the frame's length.
        fr[0] = bytearray(self.rng.integers(0, 256, len(fr[0]), dtype=np.uint8).tobytes())

    def next_arrival(self) -> int | None:
        """The time (ns) of the next arrival, or None."""
        return self._queue[0][0] if self._queue else None

    def due(self, t_ns: int) -> list:
        """The frames arriving by ``t_ns``, in order: ``[(arrival ns, sender, bytes)]``."""
        out = []
        while self._queue and self._queue[0][0] <= t_ns:
            arrival, key, sender = heapq.heappop(self._queue)
            data = self._frames.pop(key)[0]
            out.append((arrival, sender, bytes(data)))
        return out

    def counters(self) -> dict:
        return {"baud": self.baud, "line_s": self.line_ns * 1e-9,
                **{d: dict(c) for d, c in self.counts.items()}}
