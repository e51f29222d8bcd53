"""Serial links of the control system: the two ends, their counters, and the faulty wire.

The master opens a link by its device path (:class:`SerialPort`, pyserial: a pseudo-terminal
here, ``/dev/ttyUSB0`` on a robot); the robot process holds the other end of the
pseudo-terminal (:class:`FdPort`). :class:`Link` sends frames and parses what arrives.
:class:`Wire`, at the robot's end, is the cable: it delays, loses and corrupts frames in both
directions as a :class:`~omms.system.faults.FaultSpec` says.
"""
from __future__ import annotations

import heapq
import os

import numpy as np

from . import protocol as pr

__all__ = ["FdPort", "SerialPort", "Link", "Wire", "open_pty"]


class FdPort:
    """One end of a byte stream by file descriptor, non-blocking (the robot's end of a pty)."""

    def __init__(self, fd: int):
        self.fd = fd
        os.set_blocking(fd, False)
        self._pending = bytearray()

    def fileno(self) -> int:
        return self.fd

    def read(self) -> bytes:
        chunks = []
        while True:
            try:
                b = os.read(self.fd, 65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:          # the other end closed
                break
            if not b:
                break
            chunks.append(b)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        self._pending.extend(data)
        self.flush()

    def flush(self) -> None:
        while self._pending:
            try:
                n = os.write(self.fd, self._pending)
            except (BlockingIOError, InterruptedError):
                return               # the pty's buffer is full: the rest waits
            except OSError:
                self._pending.clear()
                return
            del self._pending[:n]

    def close(self) -> None:
        try:
            os.close(self.fd)
        except OSError:
            pass


class SerialPort:
    """A serial device by path, through pyserial, non-blocking (the master's end)."""

    def __init__(self, path: str):
        import serial
        self.serial = serial.Serial(path, baudrate=115200, timeout=0, write_timeout=0.1)

    def fileno(self) -> int:
        return self.serial.fileno()

    def read(self) -> bytes:
        n = self.serial.in_waiting
        return self.serial.read(n) if n else b""

    def write(self, data: bytes) -> None:
        self.serial.write(data)

    def close(self) -> None:
        self.serial.close()


def open_pty() -> tuple[int, str]:
    """A pseudo-terminal pair in raw mode: ``(fd of the robot's end, path of the other end)``."""
    import tty
    master_fd, slave_fd = os.openpty()
    tty.setraw(master_fd)
    tty.setraw(slave_fd)
    path = os.ttyname(slave_fd)
    os.close(slave_fd)       # the master process opens it again by its path
    return master_fd, path


class Link:
    """Frames over a port: ``send`` one, ``receive`` what has arrived; counters per link."""

    def __init__(self, port, name: str):
        self.port = port
        self.name = name
        self.parser = pr.Parser()
        self.seq = 0
        self.sent = 0
        self.received = 0
        self.rejected = 0

    def send(self, addr: int, mtype: int, payload: bytes = b"") -> bytes:
        # 1..255: the master never sends seq 0, which a STATUS's setpoint_seq uses for
        # "no SETPOINT since power-up" (docs/protocol.md).
        self.seq = self.seq % 255 + 1
        frame = pr.encode(addr, mtype, self.seq, payload)
        self.port.write(frame)
        self.sent += 1
        return frame

    def receive(self) -> list:
        data = self.port.read()
        frames = self.parser.feed(data) if data else []
        self.received += len(frames)
        return frames

    def counters(self) -> dict:
        return {"sent": self.sent, "received": self.received,
                "corrupted": self.parser.corrupted + self.parser.oversize,
                "rejected": self.rejected}


class Wire:
    """The cable of one link, at the robot's end: frames either way pass through :meth:`carry`.

    Each frame is lost with probability ``loss``, delayed by ``latency`` plus a uniform
    ``[0, jitter]``, and has each bit flipped with probability ``corrupt``; after ``cut_at``
    nothing passes. ``now`` is the wire's clock (s, the robot's wall clock times the run's
    speed: it runs before the plant starts, during the handshake), ``t`` the run's
    simulated time (for ``cut_at``). ``rng`` is the run's fault generator.
    """

    def __init__(self, faults, rng: np.random.Generator, name: str):
        self.f = faults
        self.rng = rng
        self.name = name
        self._queue = []            # (release time, order, direction, bytes)
        self._order = 0
        self.lost = {"to_master": 0, "to_robot": 0}
        self.cut = {"to_master": 0, "to_robot": 0}
        self.corrupted = {"to_master": 0, "to_robot": 0}
        self.carried = {"to_master": 0, "to_robot": 0}

    def carry(self, now: float, direction: str, frame: bytes, t: float = 0.0) -> None:
        """Put one frame on the wire at ``now``, going ``direction`` ("to_master"/"to_robot")."""
        f = self.f
        if t >= f.cut_at:
            self.cut[direction] += 1
            return
        if f.loss and self.rng.random() < f.loss:
            self.lost[direction] += 1
            return
        if f.corrupt:
            bits = np.unpackbits(np.frombuffer(frame, dtype=np.uint8))
            flips = self.rng.random(bits.size) < f.corrupt
            if flips.any():
                frame = np.packbits(bits ^ flips).tobytes()
                self.corrupted[direction] += 1
        delay = f.latency + (self.rng.uniform(0.0, f.jitter) if f.jitter else 0.0)
        self._order += 1
        heapq.heappush(self._queue, (now + delay, self._order, direction, frame))
        self.carried[direction] += 1

    def due(self, now: float, direction: str) -> bytes:
        """The bytes that arrive by ``now`` going ``direction``, in order."""
        out = []
        keep = []
        while self._queue and self._queue[0][0] <= now:
            item = heapq.heappop(self._queue)
            if item[2] == direction:
                out.append(item[3])
            else:
                keep.append(item)
        for item in keep:
            heapq.heappush(self._queue, item)
        return b"".join(out)

    def counters(self) -> dict:
        return {"lost": dict(self.lost), "cut": dict(self.cut),
                "corrupted_on_the_wire": dict(self.corrupted), "carried": dict(self.carried)}
