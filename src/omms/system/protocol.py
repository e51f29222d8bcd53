"""The wire protocol of the control system (docs/protocol.md, version 2): frames, messages.

A frame is ``0x7E addr type len seq payload crc_hi crc_lo``; the CRC is
CRC-16/CCITT-FALSE over ``addr .. payload``. :class:`Parser` turns any byte stream into
frames and counts what it had to reject, with the inter-byte timeout of the document
(:meth:`Parser.timeout`); :func:`encode` builds a frame. The payloads are little-endian
``struct`` layouts, one per message type (:data:`LAYOUTS`). :func:`frame_bytes` and
:func:`tick_bytes` give the sizes the document's budget is made of.
"""
from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass, field

__all__ = ["VERSION", "FIRMWARE_VERSION", "START", "MAX_PAYLOAD", "OVERHEAD", "MASTER",
           "WHEELS", "JOINTS", "SLAVES", "BOARD", "SIMULATOR", "BROADCAST", "HELLO",
           "HELLO_ACK", "SYNC", "STATUS", "POLL", "SETPOINT", "RESET", "ACK", "SENSOR_REQUEST",
           "SENSOR_REPORT", "VERSION_READ", "VERSION_REPLY", "CONFIG_READ", "CONFIG", "ERROR",
           "WAIT", "TIME", "BYE", "LAYOUTS", "NAMES", "DEVICE_TYPES", "FLAG_CLIPPED",
           "FLAG_WATCHDOG", "FLAG_SAFE", "FLAG_NO_SETPOINT", "FLAG_BOOT", "ACK_TAKEN",
           "ACK_DUPLICATE", "ACK_SAFE", "ERR_VERSION", "ERR_LENGTH", "ERR_TYPE", "ERR_ITEM",
           "ERR_VALUE", "CONFIG_ITEMS", "NO_TICK", "KIND_WHEEL", "KIND_JOINT", "KIND_BOARD",
           "crc16", "encode", "pack", "unpack", "frame_bytes", "tick_bytes", "Frame", "Parser"]

VERSION = 2
#: The version (major, minor, patch) of omms's slave firmware and sensor board.
FIRMWARE_VERSION = (2, 0, 0)
START = 0x7E
MAX_PAYLOAD = 32
#: Bytes of a frame around its payload: start, addr, type, len, seq and the CRC's two.
OVERHEAD = 7

# Addresses.
MASTER = 0x00
WHEELS = (0x01, 0x02, 0x03)
JOINTS = (0x04, 0x05, 0x06)
SLAVES = WHEELS + JOINTS
BOARD = 0x10
SIMULATOR = 0xFE       # lockstep runs only (docs/protocol.md, "Lockstep")
BROADCAST = 0xFF

# Message types.
HELLO, HELLO_ACK, SYNC, STATUS, POLL = 0x01, 0x02, 0x03, 0x04, 0x05
SETPOINT, RESET, ACK = 0x10, 0x11, 0x12
SENSOR_REQUEST, SENSOR_REPORT = 0x20, 0x21
VERSION_READ, VERSION_REPLY, CONFIG_READ, CONFIG = 0x30, 0x31, 0x32, 0x33
WAIT, TIME, BYE = 0x40, 0x41, 0x42
ERROR = 0x7F

#: The payload layout of each message type (struct format, little-endian).
LAYOUTS = {HELLO: "<B", HELLO_ACK: "<BB", SYNC: "<I", STATUS: "<IidBBHH", POLL: "<",
           SETPOINT: "<ddd", RESET: "<", ACK: "<BBB", SENSOR_REQUEST: "<B",
           SENSOR_REPORT: "<IHHBHHH", VERSION_READ: "<", VERSION_REPLY: "<BBBBB",
           CONFIG_READ: "<B", CONFIG: "<Bd", ERROR: "<BB", WAIT: "<Q", TIME: "<QI", BYE: "<"}
NAMES = {HELLO: "HELLO", HELLO_ACK: "HELLO_ACK", SYNC: "SYNC", STATUS: "STATUS", POLL: "POLL",
         SETPOINT: "SETPOINT", RESET: "RESET", ACK: "ACK", SENSOR_REQUEST: "SENSOR_REQUEST",
         SENSOR_REPORT: "SENSOR_REPORT", VERSION_READ: "VERSION_READ",
         VERSION_REPLY: "VERSION", CONFIG_READ: "CONFIG_READ", CONFIG: "CONFIG",
         ERROR: "ERROR", WAIT: "WAIT", TIME: "TIME", BYE: "BYE"}
#: The device-to-master types: a device never answers one (docs/protocol.md, "Addresses").
DEVICE_TYPES = frozenset({HELLO_ACK, STATUS, ACK, SENSOR_REPORT, VERSION_REPLY, CONFIG, ERROR})

# STATUS (and ACK) flags.
FLAG_CLIPPED, FLAG_WATCHDOG, FLAG_SAFE, FLAG_NO_SETPOINT = 0x01, 0x02, 0x04, 0x08
FLAG_BOOT = 0x10  # from power-up until a RESET (the encoder count started again from 0)
# ACK results.
ACK_TAKEN, ACK_DUPLICATE, ACK_SAFE = 0, 1, 2
# ERROR codes.
ERR_VERSION, ERR_LENGTH, ERR_TYPE, ERR_ITEM, ERR_VALUE = 1, 2, 3, 4, 5
#: CONFIG items (docs/protocol.md, "VERSION and CONFIG").
CONFIG_ITEMS = ("kind", "counts_per_rad", "dt", "kp", "ki", "gain", "limit", "watchdog",
                "ramp", "valid")
#: The ``tick`` of a snapshot before the first SYNC.
NO_TICK = 0xFFFFFFFF
# Kinds (HELLO_ACK, VERSION).
KIND_WHEEL, KIND_JOINT, KIND_BOARD = 0, 1, 2


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: polynomial 0x1021, initial 0xFFFF (``crc16(b"123456789") == 0x29B1``).

    ``binascii.crc_hqx`` is this CRC (the CCITT polynomial, unreflected, no final XOR) with
    the initial value given; in C, it costs about a microsecond a frame where a bitwise loop
    in Python costs tens (tests/test_protocol.py checks it against a bitwise division).
    """
    return binascii.crc_hqx(data, 0xFFFF)


def pack(mtype: int, *values) -> bytes:
    """The payload of a message of type ``mtype`` from its fields (docs/protocol.md)."""
    return struct.pack(LAYOUTS[mtype], *values)


def unpack(mtype: int, payload: bytes) -> tuple:
    """The fields of a message's payload; raises ``struct.error`` if the length is wrong
    and ``KeyError`` if the type is unknown."""
    return struct.unpack(LAYOUTS[mtype], payload)


def encode(addr: int, mtype: int, seq: int, payload: bytes = b"") -> bytes:
    """One frame (docs/protocol.md) of ``payload`` (at most :data:`MAX_PAYLOAD` bytes)."""
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes (at most {MAX_PAYLOAD})")
    body = bytes((addr & 0xFF, mtype & 0xFF, len(payload), seq & 0xFF)) + payload
    crc = crc16(body)
    return bytes((START,)) + body + bytes((crc >> 8, crc & 0xFF))


def frame_bytes(mtype: int) -> int:
    """The length in bytes of a frame of type ``mtype``."""
    return OVERHEAD + struct.calcsize(LAYOUTS[mtype])


def tick_bytes() -> dict:
    """The bytes a clean tick puts on each link (docs/protocol.md, "Budget"):
    ``{"bus": n, "sensors": n, "bus_answers": 12}`` (the bus's answers, each a turnaround)."""
    n = len(SLAVES)
    bus = (frame_bytes(SYNC) + n * (frame_bytes(POLL) + frame_bytes(STATUS))
           + n * (frame_bytes(SETPOINT) + frame_bytes(ACK)))
    sensors = frame_bytes(SYNC) + frame_bytes(SENSOR_REQUEST) + frame_bytes(SENSOR_REPORT)
    return {"bus": bus, "sensors": sensors, "bus_answers": 2 * n}


@dataclass(frozen=True)
class Frame:
    """A frame that passed its CRC; ``raw`` is its bytes as they were on the wire."""
    addr: int
    type: int
    seq: int
    payload: bytes
    raw: bytes = b""


@dataclass
class Parser:
    """Frames out of any byte stream (docs/protocol.md, "Receiving").

    ``feed(data)`` returns the frames completed by ``data``, in order; ``timeout()``, called
    when the line has been idle for the inter-byte timeout, rejects a partial frame and
    returns the frames found in the bytes after its start. Counters: ``corrupted`` (CRC
    mismatch), ``oversize`` (a length over the maximum), ``timed_out`` (a partial frame
    dropped by :meth:`timeout`), ``bytes``. It never raises on input; a rejected frame makes
    it search again one byte after the rejected start byte.
    """
    corrupted: int = 0
    oversize: int = 0
    timed_out: int = 0
    bytes: int = 0
    _buf: bytearray = field(default_factory=bytearray)

    @property
    def partial(self) -> bool:
        """Whether part of a frame is held (what :meth:`timeout` would drop)."""
        return bool(self._buf)

    def feed(self, data: bytes) -> list[Frame]:
        self.bytes += len(data)
        self._buf.extend(data)
        return self._scan()

    def timeout(self) -> list[Frame]:
        """The line idle for the inter-byte timeout: drop the partial frame's start byte and
        search the rest (its own bytes may hold a whole frame); a part of a frame found
        again is dropped the same way (the line is still idle). Returns the whole frames
        found."""
        out = []
        while self._buf:
            self.timed_out += 1
            del self._buf[:1]
            out += self._scan()
        return out

    def _scan(self) -> list[Frame]:
        buf = self._buf
        out = []
        i = 0
        n = len(buf)
        while True:
            j = buf.find(START, i)
            if j < 0:
                i = n
                break
            if n - j < 5:
                i = j
                break
            length = buf[j + 3]
            if length > MAX_PAYLOAD:
                self.oversize += 1
                i = j + 1
                continue
            end = j + OVERHEAD + length
            if n < end:
                i = j
                break
            body = bytes(buf[j + 1:j + 5 + length])
            crc = (buf[end - 2] << 8) | buf[end - 1]
            if crc16(body) != crc:
                self.corrupted += 1
                i = j + 1
                continue
            out.append(Frame(body[0], body[1], body[3], body[4:], bytes(buf[j:end])))
            i = end
        del buf[:i]
        return out
