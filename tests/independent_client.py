"""A second implementation of omms's wire protocol, written from docs/protocol.md alone.

Nothing here comes from omms: no import of omms, and none of omms.system's sources were read
to write it. Every rule below cites the section of docs/protocol.md (version 2) it follows;
where the document left a point open the comment says "(doc open: ...)" and what was assumed.

Parts:

- framing and CRC ("Framing"): :func:`crc16`, :func:`encode_frame`, :data:`PAYLOAD_FORMAT`;
- a receiver with the document's rules, the inter-byte timeout included ("Receiving"):
  :class:`Receiver`, and :class:`Link`, a receiver on a file descriptor;
- encoders and decoders of every message ("Messages"): ``encode_*`` / :func:`decode`;
- a small master ("Who talks when", "A tick", "Sequence numbers"): :class:`Master`;
- a small sensor board, address 0x10 ("SENSOR_REPORT", "SYNC and what a device latches"):
  :class:`SensorBoard`.
"""

from __future__ import annotations

import collections
import errno
import math
import os
import select
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Tuple

# ---------------------------------------------------------------------------------------
# Framing

START = 0x7E
MAX_PAYLOAD = 32
OVERHEAD = 7  # start, addr, type, len, seq, crc hi, crc lo: "A frame is 7 bytes plus its payload"
PROTOCOL_VERSION = 2


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE from its definition: polynomial 0x1021, initial 0xFFFF, MSB first
    (no reflection), no final XOR."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            if crc & 0x8000:
                crc = ((crc << 1) ^ 0x1021) & 0xFFFF
            else:
                crc = (crc << 1) & 0xFFFF
    return crc


CRC_CHECK_VALUE = 0x29B1  # the document's: crc16(b"123456789")

# Addresses ("Addresses")
MASTER = 0x00
WHEELS = (0x01, 0x02, 0x03)
JOINTS = (0x04, 0x05, 0x06)
SLAVES = WHEELS + JOINTS
BOARD = 0x10
SIMULATOR = 0xFE
BROADCAST = 0xFF

# Message types ("Messages")
HELLO = 0x01
HELLO_ACK = 0x02
SYNC = 0x03
STATUS = 0x04
POLL = 0x05
SETPOINT = 0x10
RESET = 0x11
ACK = 0x12
SENSOR_REQUEST = 0x20
SENSOR_REPORT = 0x21
VERSION_READ = 0x30
VERSION = 0x31
CONFIG_READ = 0x32
CONFIG = 0x33
ERROR = 0x7F
WAIT = 0x40
TIME = 0x41
BYE = 0x42

TYPE_NAMES = {
    HELLO: "HELLO", HELLO_ACK: "HELLO_ACK", SYNC: "SYNC", STATUS: "STATUS", POLL: "POLL",
    SETPOINT: "SETPOINT", RESET: "RESET", ACK: "ACK", SENSOR_REQUEST: "SENSOR_REQUEST",
    SENSOR_REPORT: "SENSOR_REPORT", VERSION_READ: "VERSION_READ", VERSION: "VERSION",
    CONFIG_READ: "CONFIG_READ", CONFIG: "CONFIG", ERROR: "ERROR", WAIT: "WAIT", TIME: "TIME",
    BYE: "BYE",
}

# The payload of each type, little-endian ("Fields are little-endian").
PAYLOAD_FORMAT = {
    HELLO: "<B",             # u8 version
    HELLO_ACK: "<BB",        # u8 version, u8 kind
    SYNC: "<I",              # u32 tick
    POLL: "<",               # none
    STATUS: "<IidBBHH",      # u32 tick, i32 count, f64 mean_output, u8 flags, u8 setpoint_seq,
                             # u16 bad_frames, u16 watchdog_trips
    SETPOINT: "<ddd",        # f64 feedforward, f64 rate, f64 slope
    RESET: "<",              # none
    ACK: "<BBB",             # u8 seq, u8 result, u8 flags
    SENSOR_REQUEST: "<B",    # u8 what
    SENSOR_REPORT: "<IHHBHHH",  # u32 tick, u16 slider, u16 bar, u8 touch_ok, u16 pot1..3
    VERSION_READ: "<",       # none
    VERSION: "<BBBBB",       # u8 protocol, u8 kind, u8 major, u8 minor, u8 patch
    CONFIG_READ: "<B",       # u8 item
    CONFIG: "<Bd",           # u8 item, f64 value
    ERROR: "<BB",            # u8 code, u8 detail
    WAIT: "<Q",              # u64 until (ns)
    TIME: "<QI",             # u64 now (ns), u32 length
    BYE: "<",                # none
}
PAYLOAD_LENGTH = {t: struct.calcsize(f) for t, f in PAYLOAD_FORMAT.items()}
KNOWN_TYPES = frozenset(PAYLOAD_FORMAT)
# "from -> to" column: the types a device sends (a device ignores them whatever their address)
DEVICE_TO_MASTER = frozenset({HELLO_ACK, STATUS, ACK, SENSOR_REPORT, VERSION, CONFIG, ERROR,
                              TIME})
MASTER_TO_DEVICE = KNOWN_TYPES - DEVICE_TO_MASTER

# kinds (HELLO_ACK, VERSION, CONFIG item 0)
KIND_WHEEL, KIND_JOINT, KIND_BOARD = 0, 1, 2

# STATUS / ACK flags
CLIPPED = 1 << 0
WATCHDOG = 1 << 1
SAFE = 1 << 2
NO_SETPOINT = 1 << 3
BOOT = 1 << 4

# ACK results
TAKEN, DUPLICATE, RESULT_SAFE = 0, 1, 2

# ERROR codes
E_VERSION, E_LENGTH, E_TYPE, E_ITEM, E_VALUE = 1, 2, 3, 4, 5

# CONFIG items
CONFIG_ITEMS = ("kind", "counts_per_rad", "dt", "kp", "ki", "gain", "limit", "watchdog", "ramp",
                "valid")

NO_TICK = 0xFFFFFFFF  # the snapshot's tick before the first SYNC

# "Receiving", 5: t_ib is 3.5 character times (35 bits), 0.5 ms without a baud rate.
T_IB_PTY = 0.5e-3


def t_ib(baud: Optional[float]) -> float:
    return T_IB_PTY if not baud else 35.0 / baud


def frame_size(msg_type: int) -> int:
    return OVERHEAD + PAYLOAD_LENGTH[msg_type]


def encode_frame(addr: int, msg_type: int, seq: int, payload: bytes = b"") -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise ValueError("payload longer than 32 bytes")
    body = bytes((addr & 0xFF, msg_type & 0xFF, len(payload), seq & 0xFF)) + bytes(payload)
    crc = crc16(body)
    return bytes((START,)) + body + bytes((crc >> 8, crc & 0xFF))


def pack(msg_type: int, *values) -> bytes:
    return struct.pack(PAYLOAD_FORMAT[msg_type], *values)


# Encoders of every message's payload
def encode_hello(version: int = PROTOCOL_VERSION) -> bytes:
    return pack(HELLO, version)


def encode_hello_ack(version: int, kind: int) -> bytes:
    return pack(HELLO_ACK, version, kind)


def encode_sync(tick: int) -> bytes:
    return pack(SYNC, tick & 0xFFFFFFFF)


def encode_status(tick, count, mean_output, flags, setpoint_seq, bad_frames, trips) -> bytes:
    return pack(STATUS, tick, count, mean_output, flags, setpoint_seq, bad_frames, trips)


def encode_setpoint(feedforward: float, rate: float, slope: float) -> bytes:
    return pack(SETPOINT, feedforward, rate, slope)


def encode_ack(seq: int, result: int, flags: int) -> bytes:
    return pack(ACK, seq, result, flags)


def encode_sensor_request(what: int) -> bytes:
    return pack(SENSOR_REQUEST, what)


def encode_sensor_report(tick, slider, bar, touch_ok, pot1, pot2, pot3) -> bytes:
    return pack(SENSOR_REPORT, tick & 0xFFFFFFFF, slider, bar, touch_ok, pot1, pot2, pot3)


def encode_version(protocol: int, kind: int, major: int, minor: int, patch: int) -> bytes:
    return pack(VERSION, protocol, kind, major, minor, patch)


def encode_config_read(item: int) -> bytes:
    return pack(CONFIG_READ, item)


def encode_config(item: int, value: float) -> bytes:
    return pack(CONFIG, item, value)


def encode_error(code: int, detail: int) -> bytes:
    return pack(ERROR, code, detail)


def encode_wait(until_ns: int) -> bytes:
    return pack(WAIT, until_ns)


def encode_time(now_ns: int, length: int) -> bytes:
    return pack(TIME, now_ns, length)


@dataclass(frozen=True)
class Status:
    tick: int
    count: int
    mean_output: float
    flags: int
    setpoint_seq: int
    bad_frames: int
    watchdog_trips: int


@dataclass(frozen=True)
class Ack:
    seq: int
    result: int
    flags: int


@dataclass(frozen=True)
class SensorReport:
    tick: int
    slider_code: int
    bar_code: int
    touch_ok: int
    pot1: int
    pot2: int
    pot3: int


@dataclass(frozen=True)
class Version:
    protocol: int
    kind: int
    major: int
    minor: int
    patch: int


@dataclass(frozen=True)
class Error:
    code: int
    detail: int


_DECODED = {
    STATUS: Status, ACK: Ack, SENSOR_REPORT: SensorReport, VERSION: Version, ERROR: Error,
}


def decode(msg_type: int, payload: bytes):
    """The fields of a payload (a dataclass for the answers, a tuple for the others)."""
    if msg_type not in PAYLOAD_FORMAT:
        raise ValueError(f"unknown type 0x{msg_type:02x}")
    if len(payload) != PAYLOAD_LENGTH[msg_type]:
        raise ValueError(f"{TYPE_NAMES[msg_type]}: {len(payload)} bytes, "
                         f"not {PAYLOAD_LENGTH[msg_type]}")
    values = struct.unpack(PAYLOAD_FORMAT[msg_type], payload)
    cls = _DECODED.get(msg_type)
    return cls(*values) if cls else values


@dataclass(frozen=True)
class Frame:
    addr: int
    type: int
    seq: int
    payload: bytes
    time: float = 0.0  # when the receiver completed it (time.monotonic)

    @property
    def name(self) -> str:
        return TYPE_NAMES.get(self.type, f"0x{self.type:02x}")

    def fields(self):
        return decode(self.type, self.payload)

    def raw(self) -> bytes:
        return encode_frame(self.addr, self.type, self.seq, self.payload)

    def __repr__(self) -> str:
        return (f"Frame(addr=0x{self.addr:02x}, {self.name}, seq={self.seq}, "
                f"payload={self.payload.hex()})")


# ---------------------------------------------------------------------------------------
# Receiving


class Receiver:
    """The receiving rules of "Receiving" (1-5). Feed it bytes with the time they arrived and
    call :meth:`expire` when the line has been idle; complete frames (valid CRC) are queued in
    :attr:`frames`. Its counters: ``corrupted``, ``oversize``, ``timed_out``, ``valid``."""

    def __init__(self, timeout: float = T_IB_PTY):
        self.timeout = timeout
        self.buf = bytearray()
        self.last_byte = 0.0
        self.frames: collections.deque = collections.deque()
        self.corrupted = 0
        self.oversize = 0
        self.timed_out = 0
        self.valid = 0
        self.discarded = 0  # bytes dropped while looking for a start byte (rule 1)

    @property
    def holding(self) -> bool:
        return bool(self.buf)

    def errors(self) -> int:
        return self.corrupted + self.oversize + self.timed_out

    def feed(self, data: bytes, now: float) -> None:
        if not data:
            return
        self.buf += data
        self.last_byte = now
        self._scan(now)

    def _reject_start(self) -> None:
        # rule 4: search again from the byte after the rejected start byte
        del self.buf[:1]

    def _scan(self, now: float) -> None:
        buf = self.buf
        while buf:
            i = buf.find(START)
            if i < 0:  # rule 1
                self.discarded += len(buf)
                buf.clear()
                return
            if i:
                self.discarded += i
                del buf[:i]
            if len(buf) < 5:  # the start byte and the four header bytes
                return
            n = buf[3]
            if n > MAX_PAYLOAD:  # rule 2
                self.oversize += 1
                self._reject_start()
                continue
            size = OVERHEAD + n
            if len(buf) < size:
                return
            body = bytes(buf[1:5 + n])
            crc = (buf[5 + n] << 8) | buf[6 + n]
            if crc16(body) != crc:  # rule 3
                self.corrupted += 1
                self._reject_start()
                continue
            self.valid += 1
            self.frames.append(Frame(body[0], body[1], body[3], body[4:], now))
            del buf[:size]

    def deadline(self) -> Optional[float]:
        """When the part of a frame it holds times out (None: it holds nothing)."""
        return self.last_byte + self.timeout if self.buf else None

    def expire(self, now: float) -> None:
        """Rule 5: the line has been idle since the last byte; if that is t_ib or more, reject
        the part held, search again, and repeat until nothing is held."""
        if not self.buf or now - self.last_byte < self.timeout:
            return
        while self.buf:
            self.timed_out += 1
            self._reject_start()
            self._scan(now)


class Link:
    """A receiver on a file descriptor (a pseudo-terminal end, a serial port)."""

    def __init__(self, fd: int, timeout: float = T_IB_PTY, log: Optional[list] = None):
        self.fd = fd
        self.rx = Receiver(timeout)
        self.log = log  # if a list: ("tx"|"rx", time, Frame or bytes) appended
        self.bytes_in = 0
        self.bytes_out = 0

    def write(self, data: bytes) -> None:
        """A frame's bytes back to back: one write of all of them (looping on a short write)."""
        view = memoryview(data)
        while view:
            try:
                n = os.write(self.fd, view)
            except BlockingIOError:
                select.select([], [self.fd], [], 1.0)
                continue
            view = view[n:]
        self.bytes_out += len(data)
        if self.log is not None:
            self.log.append(("tx", time.monotonic(), bytes(data)))

    def _read_available(self, wait: float) -> bool:
        try:
            ready, _, _ = select.select([self.fd], [], [], max(0.0, wait))
        except InterruptedError:
            return False
        if not ready:
            return False
        try:
            data = os.read(self.fd, 4096)
        except OSError as exc:
            if exc.errno in (errno.EIO, errno.EAGAIN):  # a pty with no other end open yet
                time.sleep(0.01)
                return False
            raise
        if data:
            self.bytes_in += len(data)
            self.rx.feed(data, time.monotonic())
        return bool(data)

    def recv(self, deadline: float) -> Optional[Frame]:
        """The next valid frame, or None at the deadline (time.monotonic)."""
        rx = self.rx
        while True:
            if rx.frames:
                frame = rx.frames.popleft()
                if self.log is not None:
                    self.log.append(("rx", frame.time, frame))
                return frame
            now = time.monotonic()
            expiry = rx.deadline()
            if expiry is not None and now >= expiry:
                # bytes that came while this process was not running are not idleness of
                # the line: read what is there before deciding that the line was idle
                if not self._read_available(0.0):
                    rx.expire(now)
                continue
            if now >= deadline:
                return None
            wait = deadline - now if expiry is None else min(deadline, expiry) - now
            self._read_available(wait)


# ---------------------------------------------------------------------------------------
# The master


class NoAnswer(Exception):
    pass


@dataclass
class Answer:
    frame: Frame
    sends: int  # how many times the request went out (1: no resend)

    @property
    def fields(self):
        return self.frame.fields()


# the answer each request waits for ("Messages", the "answer" column)
ANSWER_TYPES = {
    HELLO: (HELLO_ACK,), POLL: (STATUS,), SETPOINT: (ACK,), RESET: (ACK,),
    SENSOR_REQUEST: (SENSOR_REPORT,), VERSION_READ: (VERSION,), CONFIG_READ: (CONFIG,),
}


class Master:
    """The master side of one link ("Who talks when"): one request outstanding at most, the
    next once the answer came or the reply timeout passed; seq 1..255, 1, ... on each link,
    a resend carries the seq of the original ("Sequence numbers")."""

    def __init__(self, fd: int, reply_timeout: float = 2.0, retries: int = 2,
                 timeout: float = T_IB_PTY, log: Optional[list] = None):
        self.link = Link(fd, timeout, log)
        self.reply_timeout = reply_timeout
        self.retries = retries
        self._seq = 0
        self.other_frames: List[Frame] = []  # valid frames that answered nothing outstanding
        self.resends = 0
        self.unanswered = 0
        self.device_seqs: Dict[int, List[int]] = collections.defaultdict(list)

    def next_seq(self) -> int:
        self._seq = self._seq % 255 + 1  # 1, 2, ..., 255, 1, ... (0 never)
        return self._seq

    def send(self, addr: int, msg_type: int, payload: bytes = b"", seq: Optional[int] = None
             ) -> bytes:
        frame = encode_frame(addr, msg_type, self.next_seq() if seq is None else seq, payload)
        self.link.write(frame)
        return frame

    def recv(self, deadline: float) -> Optional[Frame]:
        frame = self.link.recv(deadline)
        if frame is not None and frame.type in DEVICE_TO_MASTER:
            self.device_seqs[frame.addr].append(frame.seq)
        return frame

    def _answers(self, frame: Frame, addr: int, msg_type: int, seq: int) -> bool:
        if frame.addr != addr or frame.type not in DEVICE_TO_MASTER:
            return False
        if frame.type == ERROR:
            return True
        if frame.type not in ANSWER_TYPES.get(msg_type, ()):
            return False
        if frame.type == ACK:
            # "an ACK answers the outstanding SETPOINT or RESET if it comes from that slave
            # with that seq; any other ACK is stale and ignored"
            try:
                return frame.fields().seq == seq
            except ValueError:
                return False
        return True

    def request(self, addr: int, msg_type: int, payload: bytes = b"",
                retries: Optional[int] = None, reply_timeout: Optional[float] = None,
                seq: Optional[int] = None) -> Answer:
        """Send a request, wait for its answer, resend it (same seq) up to `retries` times."""
        if addr == BROADCAST:
            raise ValueError("broadcast frames are never answered")
        retries = self.retries if retries is None else retries
        reply_timeout = self.reply_timeout if reply_timeout is None else reply_timeout
        seq = self.next_seq() if seq is None else seq
        frame = encode_frame(addr, msg_type, seq, payload)
        for attempt in range(1 + retries):
            if attempt:
                self.resends += 1
            self.link.write(frame)
            deadline = time.monotonic() + reply_timeout
            while True:
                got = self.recv(deadline)
                if got is None:
                    break
                if self._answers(got, addr, msg_type, seq):
                    return Answer(got, attempt + 1)
                self.other_frames.append(got)
        self.unanswered += 1
        raise NoAnswer(f"no answer from 0x{addr:02x} to {TYPE_NAMES.get(msg_type, msg_type)} "
                       f"(seq {seq}, {1 + retries} sends)")

    # -- the messages -------------------------------------------------------------------
    def hello(self, addr: int, version: int = PROTOCOL_VERSION, **kw) -> Answer:
        return self.request(addr, HELLO, encode_hello(version), **kw)

    def version_read(self, addr: int, **kw) -> Answer:
        return self.request(addr, VERSION_READ, b"", **kw)

    def config_read(self, addr: int, item: int, **kw) -> Answer:
        return self.request(addr, CONFIG_READ, encode_config_read(item), **kw)

    def sync(self, tick: int) -> bytes:
        return self.send(BROADCAST, SYNC, encode_sync(tick))

    def poll(self, addr: int, **kw) -> Answer:
        return self.request(addr, POLL, b"", **kw)

    def setpoint(self, addr: int, feedforward: float, rate: float = 0.0, slope: float = 0.0,
                 **kw) -> Answer:
        return self.request(addr, SETPOINT, encode_setpoint(feedforward, rate, slope), **kw)

    def reset(self, addr: int = BROADCAST, **kw) -> Optional[Answer]:
        if addr == BROADCAST:
            self.send(BROADCAST, RESET)
            return None
        return self.request(addr, RESET, b"", **kw)

    def sensor_request(self, what: int, addr: int = BOARD, **kw) -> Answer:
        return self.request(addr, SENSOR_REQUEST, encode_sensor_request(what), **kw)

    # -- power-up and a tick ("A tick") ------------------------------------------------
    def power_up(self, slaves=SLAVES, hello_every: float = 0.05, within: float = 10.0
                 ) -> Dict[int, dict]:
        """HELLO to each device (again every 50 ms until it answers), its VERSION, each slave's
        configuration (items 0-9), RESET to each slave."""
        info: Dict[int, dict] = {}
        deadline = time.monotonic() + within
        for addr in slaves:
            while True:
                try:
                    ans = self.hello(addr, retries=0, reply_timeout=hello_every)
                    break
                except NoAnswer:
                    if time.monotonic() > deadline:
                        raise
            info[addr] = {"hello": ans.frame}
        for addr in slaves:
            info[addr]["version"] = self.version_read(addr).fields
            config = {}
            for item, name in enumerate(CONFIG_ITEMS):
                ans = self.config_read(addr, item)
                if ans.frame.type != CONFIG:
                    raise RuntimeError(f"0x{addr:02x} CONFIG item {item}: {ans.frame}")
                got_item, value = ans.fields
                if got_item != item:
                    raise RuntimeError(f"0x{addr:02x} CONFIG of item {got_item}, not {item}")
                config[name] = value
            info[addr]["config"] = config
        for addr in slaves:
            info[addr]["reset"] = self.reset(addr).fields
        return info

    def tick(self, k: int, setpoints: Dict[int, Tuple[float, float, float]], slaves=SLAVES
             ) -> dict:
        """One tick: SYNC(k); POLL each slave in turn; SETPOINT each (RESET first for a slave
        that reported WATCHDOG or BOOT). Returns the answers and the failures."""
        out = {"status": {}, "ack": {}, "reset": {}, "missing": [], "errors": []}
        self.sync(k)
        for addr in slaves:
            try:
                ans = self.poll(addr)
            except NoAnswer:
                out["missing"].append(("STATUS", addr))
                continue
            if ans.frame.type == STATUS:
                out["status"][addr] = ans.fields
            else:
                out["errors"].append((addr, ans.frame))
        for addr, (ff, rate, slope) in setpoints.items():
            st = out["status"].get(addr)
            try:
                if st is not None and st.flags & (WATCHDOG | BOOT):
                    out["reset"][addr] = self.reset(addr).fields
                ans = self.setpoint(addr, ff, rate, slope)
            except NoAnswer:
                out["missing"].append(("ACK", addr))
                continue
            if ans.frame.type == ACK:
                out["ack"][addr] = ans.fields
            else:
                out["errors"].append((addr, ans.frame))
        return out


# ---------------------------------------------------------------------------------------
# The sensor board


@dataclass
class BoardCounters:
    valid: int = 0
    not_for_it: int = 0
    rejected: int = 0
    answered: int = 0
    by_type: Dict[str, int] = field(default_factory=lambda: collections.defaultdict(int))
    sensor_requests: Dict[int, int] = field(default_factory=lambda: collections.defaultdict(int))


class SensorBoard:
    """The sensor board (address 0x10) of docs/protocol.md, on a file descriptor.

    It answers only frames addressed to it, one frame each, at once; it latches its touch
    sensor's codes at each SYNC (broadcast); SENSOR_REQUEST 0 gives the latched codes and the
    latched tick, 1 the joints' potentiometers read now; anything it does not serve is
    answered with ERROR. Its codes are fixed: mid-scale (10-bit ADC) by default."""

    KIND = KIND_BOARD

    def __init__(self, fd: int, firmware=(1, 2, 3), touch=(512, 512, 1),
                 pots: Callable[[], Tuple[int, int, int]] = lambda: (512, 512, 512),
                 timeout: float = T_IB_PTY):
        self.link = Link(fd, timeout)
        self.firmware = firmware
        self.touch = touch
        self.pots = pots
        self.seq = 0  # a device numbers its frames 0, 1, ..., 255, 0, ...
        self.latched_tick = NO_TICK
        self.latched_touch = (0, 0, 0)
        self.counters = BoardCounters()
        self.log: List[Tuple[float, Frame]] = []  # every valid frame received
        self.sent: List[Tuple[float, bytes]] = []
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self.failure: Optional[BaseException] = None

    # -- the rules ----------------------------------------------------------------------
    def _answer(self, msg_type: int, payload: bytes) -> None:
        frame = encode_frame(BOARD, msg_type, self.seq, payload)
        self.seq = (self.seq + 1) & 0xFF
        self.link.write(frame)
        self.sent.append((time.monotonic(), frame))
        self.counters.answered += 1

    def _error(self, code: int, detail: int) -> None:
        self.counters.rejected += 1
        self._answer(ERROR, encode_error(code, detail))

    def handle(self, frame: Frame) -> None:
        c = self.counters
        c.valid += 1
        c.by_type[frame.name] += 1
        self.log.append((frame.time, frame))
        if frame.type in DEVICE_TO_MASTER:
            c.not_for_it += 1  # "so that no echo can start a conversation between devices"
            return
        if frame.addr not in (BOARD, BROADCAST):
            c.not_for_it += 1
            return
        if frame.addr == BROADCAST:
            # "A device takes a broadcast SYNC or RESET; any other broadcast type is
            # rejected (counted) and not answered."
            if frame.type == SYNC and len(frame.payload) == PAYLOAD_LENGTH[SYNC]:
                self._latch(frame)
            elif frame.type == RESET and not frame.payload:
                pass  # the board has no motor: nothing to stop
            else:
                c.rejected += 1
            return
        # addressed to the board
        if frame.type not in KNOWN_TYPES:
            self._error(E_TYPE, frame.type)
            return
        served = (HELLO, SYNC, SENSOR_REQUEST, VERSION_READ)
        if frame.type not in served:
            # (doc open: a known type the board does not serve, with a wrong length: TYPE or
            # LENGTH; assumed TYPE, checked first)
            self._error(E_TYPE, frame.type)
            return
        if len(frame.payload) != PAYLOAD_LENGTH[frame.type]:
            self._error(E_LENGTH, frame.type)
            return
        if frame.type == SYNC:
            # "SYNC is never answered, broadcast or not (one addressed to a device latches
            # that device alone)"
            self._latch(frame)
        elif frame.type == HELLO:
            (version,) = frame.fields()
            if version != PROTOCOL_VERSION:
                self._error(E_VERSION, version)
            else:
                self._answer(HELLO_ACK, encode_hello_ack(PROTOCOL_VERSION, self.KIND))
        elif frame.type == VERSION_READ:
            self._answer(VERSION, encode_version(PROTOCOL_VERSION, self.KIND, *self.firmware))
        elif frame.type == SENSOR_REQUEST:
            (what,) = frame.fields()
            c.sensor_requests[what] += 1
            if what == 0:
                slider, bar, ok = self.latched_touch
                self._answer(SENSOR_REPORT, encode_sensor_report(
                    self.latched_tick, slider, bar, ok, 0, 0, 0))
            elif what == 1:
                p1, p2, p3 = self.pots()
                self._answer(SENSOR_REPORT, encode_sensor_report(
                    self.latched_tick, 0, 0, 0, p1, p2, p3))
            else:
                self._error(E_VALUE, SENSOR_REQUEST)

    def _latch(self, frame: Frame) -> None:
        (tick,) = frame.fields()
        self.latched_tick = tick
        self.latched_touch = tuple(self.touch)

    # -- running ------------------------------------------------------------------------
    def serve(self, until: Optional[float] = None) -> None:
        while not self._stop.is_set():
            deadline = time.monotonic() + 0.05
            if until is not None:
                deadline = min(deadline, until)
                if time.monotonic() >= until:
                    return
            frame = self.link.recv(deadline)
            if frame is not None:
                self.handle(frame)

    def start(self) -> "SensorBoard":
        def run():
            try:
                self.serve()
            except BaseException as exc:  # kept for the test to report
                self.failure = exc
        self._thread = threading.Thread(target=run, name="sensor-board", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()


def count_delta(newer: int, older: int) -> int:
    """"Counters and their wrap": the difference of two counts modulo 2^32, as a signed
    32-bit number."""
    d = (newer - older) & 0xFFFFFFFF
    return d - (1 << 32) if d >= 1 << 31 else d


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)
