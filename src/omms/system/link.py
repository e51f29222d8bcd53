"""Serial links of the control system: the ports, the master's end of a link, its counters.

The master opens a link by its device path (:class:`SerialPort`: a pseudo-terminal here,
``/dev/ttyUSB0`` or ``/dev/ttyAMA0`` on a robot) with the serial settings of
docs/protocol.md; the robot process holds the other end of a pseudo-terminal
(:class:`FdPort`). :class:`Link` sends frames, numbers them, parses what arrives with the
inter-byte timeout, and turns a port that fails (``EIO``: the other end is gone, a USB
adapter pulled out) into :class:`LinkLost`, which the master ends its run on ("link lost").
The line itself, with its faults, is simulated by omms.system.wire in the robot process.
"""
from __future__ import annotations

import errno
import os
import select

from . import protocol as pr
from .wire import byte_ns

__all__ = ["FdPort", "SerialPort", "Link", "LinkLost", "open_pty", "inter_byte_ns",
           "SERIAL_SETTINGS", "BUS_BAUD"]

#: The bus's baud rate docs/protocol.md recommends (a real device's default).
BUS_BAUD = 2_000_000
#: The settings of every link (docs/protocol.md, "Serial settings").
SERIAL_SETTINGS = {"bytesize": 8, "parity": "N", "stopbits": 1, "xonxoff": False,
                   "rtscts": False, "dsrdtr": False}
#: The inter-byte timeout on a link without a baud rate (a pseudo-terminal), ns.
PTY_INTER_BYTE_NS = 500_000
#: The least inter-byte timeout of a reader on the wall clock behind an operating system
#: (a USB adapter delivers bytes in packets, a pseudo-terminal in the writer's chunks,
#: each when the reader is scheduled), ns; a device's UART times 3.5 characters itself.
HOST_INTER_BYTE_NS = 2_000_000


def inter_byte_ns(baud: float | None) -> int:
    """The inter-byte timeout of a link (docs/protocol.md, "Receiving"), ns: 3.5 character
    times at ``baud``, or 0.5 ms without one."""
    return int(round(3.5 * byte_ns(baud))) if baud else PTY_INTER_BYTE_NS


class LinkLost(RuntimeError):
    """A link's port failed (the other end closed, the device went away); one line."""

    def __init__(self, name: str, why: str):
        super().__init__(f"the {name} link's port failed ({why})")
        self.link = name


def _why(exc: OSError) -> str:
    code = errno.errorcode.get(exc.errno or 0, "")
    return f"{code}: {exc.strerror}" if code else str(exc)


def _drain(fd: int) -> tuple[bytes, OSError | None]:
    """Every byte a non-blocking descriptor holds now, and the error that ended the read
    (None: it had no more)."""
    chunks = []
    while True:
        try:
            b = os.read(fd, 65536)
        except (BlockingIOError, InterruptedError):
            return b"".join(chunks), None
        except OSError as exc:
            return b"".join(chunks), exc
        if not b:
            return b"".join(chunks), None
        chunks.append(b)


class FdPort:
    """One end of a byte stream by file descriptor, non-blocking (the robot's end of a pty).

    ``read`` returns b"" when nothing is there; :attr:`closed` turns true when the other
    end has gone (``EIO`` on a pseudo-terminal whose other side nobody holds open).
    """

    def __init__(self, fd: int):
        self.fd = fd
        os.set_blocking(fd, False)
        self._pending = bytearray()
        self.closed = False

    def fileno(self) -> int:
        return self.fd

    def read(self) -> bytes:
        data, err = _drain(self.fd)
        if err is not None:          # the other end closed
            self.closed = True
        return data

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
                self.closed = True
                return
            del self._pending[:n]

    def close(self) -> None:
        try:
            os.close(self.fd)
        except OSError:
            pass


class SerialPort:
    """A serial device by path (the master's end), non-blocking, 8N1, no flow control.

    pyserial sets the device up (its baud rate, ``SERIAL_SETTINGS``; on a pseudo-terminal
    the rate is accepted and has no effect); the bytes then go through the file descriptor
    directly, so that an I/O error is seen as one (pyserial's ``in_waiting`` raised a bare
    ``OSError`` from an ioctl). ``read``/``write`` raise :class:`LinkLost` on a failing port.
    """

    def __init__(self, path: str, baud: int = BUS_BAUD, name: str = "link"):
        import serial
        self.name = name
        self.path = path
        try:
            self.serial = serial.Serial(path, baudrate=baud, timeout=0, write_timeout=0,
                                        exclusive=True, **SERIAL_SETTINGS)
        except (OSError, ValueError, serial.SerialException) as exc:
            raise LinkLost(name, f"cannot open {path} at {baud} baud: {exc}") from None
        self.fd = self.serial.fileno()
        os.set_blocking(self.fd, False)
        self._pending = bytearray()
        self._poll = select.poll()
        self._poll.register(self.fd, select.POLLIN)

    def fileno(self) -> int:
        return self.fd

    def read(self) -> bytes:
        data, err = _drain(self.fd)
        if err is not None:
            raise LinkLost(self.name, _why(err))
        if not data:
            # A raw terminal reads nothing both when it has nothing and when its other end
            # has gone (a pseudo-terminal's other side closed): poll(2) tells them apart.
            ev = self._poll.poll(0)
            if ev and ev[0][1] & (select.POLLHUP | select.POLLERR):
                raise LinkLost(self.name, "the other end hung up")
        return data

    def write(self, data: bytes) -> None:
        self._pending.extend(data)
        while self._pending:
            try:
                n = os.write(self.fd, self._pending)
            except (BlockingIOError, InterruptedError):
                return               # the device's buffer is full: the rest waits
            except OSError as exc:
                raise LinkLost(self.name, _why(exc)) from None
            del self._pending[:n]

    def close(self) -> None:
        try:
            self.serial.close()
        except Exception:            # noqa: BLE001 - closing a device that went away
            pass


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
    """The master's end of one link: frames out (numbered), frames in (with the inter-byte
    timeout), counters.

    Parameters
    ----------
    port : SerialPort or FdPort
    name : str
        ``"bus"`` or ``"sensors"``.
    baud : float, optional
        The line's baud rate (for the reply timeouts and the inter-byte timeout); None for a
        line without one (a pseudo-terminal with the ideal wire).
    host : bool
        The link is read on the wall clock through the operating system: its inter-byte
        timeout is at least :data:`HOST_INTER_BYTE_NS` (in lockstep the simulated line's
        own, as docs/protocol.md gives it).
    """

    def __init__(self, port, name: str, baud: float | None = None, host: bool = False):
        self.port = port
        self.name = name
        self.baud = baud
        self.byte_ns = byte_ns(baud)
        self.t_ib = inter_byte_ns(baud)
        if host:
            self.t_ib = max(self.t_ib, HOST_INTER_BYTE_NS)
        self.parser = pr.Parser()
        self.seq = 0
        self.sent = 0
        self.resent = 0
        self.received = 0
        self.rejected = 0
        self.markers = 0             # lockstep markers sent and received (not on a real line)
        self.device_seq: dict[int, int] = {}
        self.missed = 0              # gaps in the devices' sequence numbers
        self._last_rx = None         # the time (ns) the last bytes arrived

    def fileno(self) -> int:
        return self.port.fileno()

    def send(self, addr: int, mtype: int, payload: bytes = b"", seq: int | None = None) -> int:
        """Send one frame; returns its seq. A resend passes the original's ``seq``."""
        if seq is None:
            # 1..255: the master never sends seq 0, which a STATUS's setpoint_seq uses for
            # "no SETPOINT since power-up" (docs/protocol.md).
            self.seq = self.seq % 255 + 1
            seq = self.seq
            self.sent += 1
        else:
            self.resent += 1
        self.port.write(pr.encode(addr, mtype, seq, payload))
        return seq

    def marker(self, mtype: int, payload: bytes = b"") -> None:
        """A lockstep message to the simulator (docs/protocol.md, "Lockstep"): seq 0, not
        counted as a frame on the line."""
        self.markers += 1
        self.port.write(pr.encode(pr.SIMULATOR, mtype, 0, payload))

    def receive(self, now_ns: int) -> list:
        """The frames that have arrived by ``now_ns`` (the clock's time), the inter-byte
        timeout applied: a partial frame with no byte since ``t_ib`` before ``now_ns`` or
        more is dropped. (New bytes are taken as the frame's continuation: a reader cannot
        tell when bytes it reads late arrived; a lockstep simulator wakes the master when
        the timeout passes, docs/protocol.md.)"""
        data = self.port.read()
        if not data:
            return self.idle(now_ns)
        self._last_rx = now_ns
        frames = self.parser.feed(data)
        self.received += len(frames)
        return frames

    def idle(self, now_ns: int) -> list:
        """The inter-byte timeout's check alone (no read): the frames it completes."""
        if (self.parser.partial and self._last_rx is not None
                and now_ns - self._last_rx >= self.t_ib):
            frames = self.parser.timeout()
            self.received += len(frames)
            return frames
        return []

    def note_device_seq(self, fr) -> None:
        """Count the gaps in a device's sequence numbers (answers that never reached us)."""
        last = self.device_seq.get(fr.addr)
        if last is not None:
            self.missed += (fr.seq - last - 1) & 0xFF
        self.device_seq[fr.addr] = fr.seq

    def counters(self) -> dict:
        p = self.parser
        return {"sent": self.sent, "resent": self.resent, "received": self.received,
                "corrupted": p.corrupted + p.oversize, "timed_out": p.timed_out,
                "rejected": self.rejected, "device_frames_missed": self.missed}
