"""The slave firmware (``firmware/slave.c``), built with the system C compiler, and its binding.

The firmware is portable C99 (``firmware/slave.h`` documents its API): the servo of one
motor, its watchdog and its end of the wire protocol (docs/protocol.md, version 2: polled,
SYNC latches, POLL reads the snapshot, SETPOINT is acknowledged). This module
compiles it, on first use, with the system compiler (``cc``, or ``$CC``) into a cache
folder named by a hash of the sources, the flags and the compiler's ``--version``:
``$OMMS_CACHE_DIR/firmware/<hash>/`` (default ``~/.cache/omms``). Nothing prebuilt ships.

* :func:`library` builds ``libomms_slave.so``, the firmware as a shared library, which
  :class:`CSlave` drives through :mod:`ctypes`;
* :func:`posix_shell` builds ``omms_slave_posix``, the bench harness that runs one slave on
  a serial device (``firmware/slave_posix.c``);
* :func:`slave_config` gives the configuration of a slave from a run's
  :class:`~omms.kernels.records.Servo` (what :mod:`omms.sim.pack` builds), channel by channel.

The flags are :data:`FLAGS`; ``-ffp-contract=off`` keeps the compiler from fusing
multiplies and adds, so that the servo gives the bits of omms.kernels.slaves.servo's
joint branch for the same inputs (``-pedantic -Wconversion -Werror``: the sources are
strict C99 with no implicit narrowing). A missing compiler or a failed compilation raises
:class:`omms.config.ConfigError` (path ``"firmware"``) with the compiler's first error line.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import numbers
import os
import shlex
import shutil
import subprocess
from pathlib import Path

from ..config import ConfigError
from ..io.atomic import replacing

__all__ = ["SOURCES", "FLAGS", "LIBRARY", "POSIX_SHELL", "source_dir", "compiler", "cache_dir",
           "build_dir", "library", "posix_shell", "crc16", "slave_config", "CSlave",
           "WHEEL", "JOINT"]

#: The firmware's sources (under :func:`source_dir`), all of them hashed.
SOURCES = ("slave.h", "slave.c", "slave_posix.c")
#: The compiler flags of every build.
FLAGS = ("-std=c99", "-pedantic", "-O2", "-fPIC", "-Wall", "-Wextra", "-Wconversion", "-Werror",
         "-ffp-contract=off")
LIBRARY = "libomms_slave.so"
POSIX_SHELL = "omms_slave_posix"
#: Slave kinds (HELLO_ACK's ``kind``).
WHEEL, JOINT = 0, 1

_TX_CAPACITY = 256
_MAX_FRAME = 39


def source_dir() -> Path:
    """The folder of the firmware's C sources (shipped with the package)."""
    return Path(__file__).resolve().parent / "firmware"


def compiler() -> list[str]:
    """The C compiler's command: ``$CC`` (split as a shell would) or ``cc``."""
    cmd = shlex.split(os.environ.get("CC", "") or "cc")
    if not cmd or shutil.which(cmd[0]) is None:
        raise ConfigError("firmware", f"no C compiler found ({' '.join(cmd) or 'cc'!r} is not "
                                      "on PATH; install one or set CC)")
    return cmd


@functools.lru_cache(maxsize=8)
def _compiler_version(cmd: tuple) -> str:
    try:
        p = subprocess.run(list(cmd) + ["--version"], capture_output=True, text=True, timeout=60)
    except OSError as exc:
        raise ConfigError("firmware", f"cannot run the C compiler {cmd[0]!r}: {exc}") from None
    return p.stdout + p.stderr


def cache_dir() -> Path:
    """``$OMMS_CACHE_DIR/firmware`` (default ``~/.cache/omms/firmware``)."""
    root = os.environ.get("OMMS_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache",
                                                            "omms")
    return Path(root) / "firmware"


def build_dir() -> Path:
    """The build folder of the current sources and compiler: ``cache_dir() / <hash>``."""
    cmd = tuple(compiler())
    h = hashlib.sha256()
    for name in SOURCES:
        h.update(name.encode() + b"\0" + (source_dir() / name).read_bytes() + b"\0")
    h.update("\0".join(cmd + FLAGS).encode() + b"\0")
    h.update(_compiler_version(cmd).encode())
    return cache_dir() / h.hexdigest()[:16]


def _first_error(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:
        if "error" in ln.lower():
            return ln
    return lines[0] if lines else "no message"


def _build(name: str, sources: tuple, extra: tuple) -> Path:
    out = build_dir() / name
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = compiler()
    srcs = [str(source_dir() / s) for s in sources]
    # Built under another name, renamed when whole (omms.io.atomic.replacing): concurrent
    # builds leave one complete file.
    with replacing(str(out), tag="build") as tmp:
        args = cmd + list(FLAGS) + list(extra) + ["-o", tmp] + srcs + ["-lm"]
        try:
            p = subprocess.run(args, capture_output=True, text=True, timeout=300)
        except OSError as exc:
            raise ConfigError("firmware", f"cannot run the C compiler {cmd[0]!r}: {exc}") from None
        if p.returncode != 0:
            raise ConfigError("firmware", f"{' '.join(cmd)} could not build {name}: "
                                          f"{_first_error(p.stderr + p.stdout)}")
        os.chmod(tmp, 0o755)
    return out


def library() -> Path:
    """The firmware as a shared library (built if needed)."""
    return _build(LIBRARY, ("slave.c",), ("-shared",))


def posix_shell() -> Path:
    """The POSIX bench harness ``omms_slave_posix`` (built if needed); see slave_posix.c."""
    return _build(POSIX_SHELL, ("slave_posix.c", "slave.c"), ())


# --------------------------------------------------------------------------- the binding


class _Config(ctypes.Structure):
    _fields_ = [("address", ctypes.c_uint8), ("kind", ctypes.c_uint8),
                ("counts_per_rad", ctypes.c_double), ("dt", ctypes.c_double),
                ("kp", ctypes.c_double), ("ki", ctypes.c_double), ("gain", ctypes.c_double),
                ("limit", ctypes.c_double), ("watchdog", ctypes.c_double),
                ("ramp", ctypes.c_uint8)]


class _Counters(ctypes.Structure):
    _fields_ = [(n, ctypes.c_uint32) for n in ("bytes", "frames_ok", "corrupted", "oversize",
                                                 "timed_out", "rejected", "not_for_me",
                                                 "ignored", "duplicates", "tx_dropped")]


class _Slave(ctypes.Structure):
    """Mirrors ``omms_slave`` (slave.h), field for field; checked against its sizeof."""
    _fields_ = [("config", _Config), ("config_ok", ctypes.c_int32),
                ("watchdog_steps", ctypes.c_uint32),
                ("feedforward", ctypes.c_double), ("rate", ctypes.c_double),
                ("slope", ctypes.c_double), ("integral", ctypes.c_double),
                ("previous", ctypes.c_double), ("measured", ctypes.c_double),
                ("error", ctypes.c_double), ("output", ctypes.c_double),
                ("since", ctypes.c_uint32), ("count", ctypes.c_int32),
                ("started", ctypes.c_uint8), ("has_setpoint", ctypes.c_uint8),
                ("safe", ctypes.c_uint8), ("setpoint_seq", ctypes.c_uint8),
                ("booted", ctypes.c_uint8), ("resend_armed", ctypes.c_uint8),
                ("last_clipped", ctypes.c_uint8), ("clipped", ctypes.c_uint8),
                ("output_sum", ctypes.c_double), ("output_n", ctypes.c_uint32),
                ("latched_tick", ctypes.c_uint32), ("latched_count", ctypes.c_int32),
                ("latched_mean", ctypes.c_double), ("latched_flags", ctypes.c_uint8),
                ("latched_setpoint_seq", ctypes.c_uint8),
                ("latched_bad_frames", ctypes.c_uint16),
                ("latched_watchdog_trips", ctypes.c_uint16),
                ("tx_seq", ctypes.c_uint8), ("rx_count", ctypes.c_int32),
                ("watchdog_trips", ctypes.c_uint32),
                ("counters", _Counters),
                ("rx", ctypes.c_uint8 * _MAX_FRAME), ("rx_n", ctypes.c_uint8),
                ("tx", ctypes.c_uint8 * _TX_CAPACITY), ("tx_n", ctypes.c_uint16)]


@functools.lru_cache(maxsize=4)
def _load(path: str):
    lib = ctypes.CDLL(path)
    P = ctypes.POINTER(_Slave)
    lib.omms_crc16.argtypes = [ctypes.c_char_p, ctypes.c_int]
    lib.omms_crc16.restype = ctypes.c_uint16
    lib.omms_slave_init.argtypes = [P, ctypes.POINTER(_Config)]
    lib.omms_slave_init.restype = ctypes.c_int
    lib.omms_slave_rx.argtypes = [P, ctypes.c_char_p, ctypes.c_int, ctypes.c_int32]
    lib.omms_slave_rx.restype = None
    lib.omms_slave_rx_timeout.argtypes = [P]
    lib.omms_slave_rx_timeout.restype = None
    lib.omms_slave_partial.argtypes = [P]
    lib.omms_slave_partial.restype = ctypes.c_int
    lib.omms_slave_step.argtypes = [P, ctypes.c_int32]
    lib.omms_slave_step.restype = ctypes.c_double
    lib.omms_slave_tx.argtypes = [P, ctypes.c_char_p, ctypes.c_int]
    lib.omms_slave_tx.restype = ctypes.c_int
    lib.omms_slave_flags.argtypes = [P]
    lib.omms_slave_flags.restype = ctypes.c_uint8
    lib.omms_slave_bad_frames.argtypes = [P]
    lib.omms_slave_bad_frames.restype = ctypes.c_uint16
    lib.omms_slave_size.restype = ctypes.c_int
    lib.omms_slave_config_size.restype = ctypes.c_int
    if (lib.omms_slave_size() != ctypes.sizeof(_Slave)
            or lib.omms_slave_config_size() != ctypes.sizeof(_Config)):
        raise ConfigError("firmware", f"the binding's omms_slave ({ctypes.sizeof(_Slave)} bytes) "
                                      f"does not match slave.h's ({lib.omms_slave_size()})")
    return lib


def _lib():
    return _load(str(library()))


def crc16(data: bytes) -> int:
    """The firmware's CRC-16/CCITT-FALSE of ``data`` (``omms_crc16``)."""
    data = bytes(data)
    return int(_lib().omms_crc16(data, len(data)))


def slave_config(servo, channel: int, address: int | None = None,
                 watchdog: float = 0.05) -> dict:
    """The :class:`CSlave` keyword arguments of ``channel`` of a run's Servo record.

    Channels 0-2 are wheels 1-3 (addresses 0x01-0x03), 3-5 joints 1-3 (0x04-0x06), as in
    docs/protocol.md. Gains, encoder resolution, limit, period and ramp come from ``servo``
    (omms.sim.pack.servo_record); the watchdog is the firmware's own (s).
    """
    if not 0 <= channel <= 5:
        raise ConfigError("firmware.channel", f"{channel} is not a channel 0..5")
    p, lim = servo.slaves, servo.limits
    i = channel % 3
    common = dict(address=channel + 1 if address is None else address, dt=float(servo.dt),
                  watchdog=float(watchdog), ramp=bool(p.ramp))
    if channel < 3:
        return dict(common, kind=WHEEL, counts_per_rad=float(servo.k_wheel),
                    kp=float(p.wheel_kp[i]), ki=float(p.wheel_ki[i]), gain=1.0,
                    limit=float(lim.u_max))
    return dict(common, kind=JOINT, counts_per_rad=float(servo.k_joint), kp=float(p.joint_kp[i]),
                ki=float(p.joint_ki[i]), gain=float(p.J[i]), limit=float(lim.tau_max[i]))


def _int32(name: str, v) -> int:
    c = int(v)
    if c != v or not -2 ** 31 <= c < 2 ** 31:
        raise ValueError(f"{name} {v!r} is not an int32")
    return c


def _check(name: str, value, ok: bool, what: str):
    if not ok:
        raise ConfigError(f"firmware.{name}", f"{value!r}: {what}")


class CSlave:
    """One slave of the compiled firmware (``omms_slave``), driven through ctypes.

    ``CSlave(address, kind, counts_per_rad, dt, kp, ki, gain, limit, watchdog, ramp)`` with
    ``kind`` 0 or ``"wheel"``, 1 or ``"joint"``; units as in slave.h. :meth:`rx` gives it
    bytes (with the encoder count at the moment they arrive), :meth:`rx_timeout` tells it
    the line has been idle for the inter-byte timeout, :meth:`step` runs one servo period
    with an encoder count, :meth:`tx` returns the bytes it has to send. The counters, the
    servo's state and the snapshot are read-only properties read from the C struct.

    The slave is polled (docs/protocol.md, version 2): every answer (HELLO_ACK, STATUS,
    ACK, VERSION, CONFIG, ERROR) is queued by :meth:`rx` (or :meth:`rx_timeout`) as the
    request addressed to it completes, one per request; a broadcast is never answered.
    A SYNC latches the snapshot (``latched_*``): the count given to that :meth:`rx`, the
    mean output and CLIPPED of the steps since the previous SYNC, the flags and counters;
    POLL returns it as STATUS, the same until the next SYNC. :meth:`step` queues nothing.
    Every snapshot from power-up (construction or :meth:`restart`) until a RESET carries
    BOOT (:data:`omms.system.protocol.FLAG_BOOT`); RESET clears it and never sets it.
    """

    def __init__(self, address: int, kind, counts_per_rad: float, dt: float, *, kp: float = 0.0,
                 ki: float = 0.0, gain: float = 1.0, limit: float = 0.0, watchdog: float = 0.05,
                 ramp: bool = True):
        import math
        kinds = {"wheel": WHEEL, "joint": JOINT, WHEEL: WHEEL, JOINT: JOINT}
        _check("kind", kind, kind in kinds, "is wheel (0) or joint (1)")
        _check("address", address, isinstance(address, numbers.Integral)
               and 1 <= address <= 253, "is an integer 1..253 (0x00 is the master, 0xFE "
                                        "the simulator, 0xFF broadcast)")
        for name, v, lo in (("counts_per_rad", counts_per_rad, "pos"), ("dt", dt, "pos"),
                            ("kp", kp, None), ("ki", ki, None), ("gain", gain, None),
                            ("limit", limit, "nonneg"), ("watchdog", watchdog, "nonneg")):
            ok = isinstance(v, (int, float)) and math.isfinite(v)
            ok = ok and (lo is None or (v > 0 if lo == "pos" else v >= 0))
            _check(name, v, ok, {"pos": "must be a finite number > 0",
                                 "nonneg": "must be a finite number >= 0 (0: none)",
                                 None: "must be a finite number"}[lo])
        self._lib = _lib()
        self._s = _Slave()
        cfg = _Config(int(address), kinds[kind], float(counts_per_rad), float(dt), float(kp),
                      float(ki), float(gain), float(limit), float(watchdog), 1 if ramp else 0)
        if self._lib.omms_slave_init(ctypes.byref(self._s), ctypes.byref(cfg)) != 0:
            raise ConfigError("firmware", "omms_slave_init rejected the configuration")
        self._cfg = cfg
        self._buf = ctypes.create_string_buffer(_TX_CAPACITY)

    # ---- the API

    def rx(self, data: bytes, count: int = 0) -> None:
        """Bytes received (any number, any chunking); ``count`` is the encoder count at the
        moment they arrive (an int32), latched if a SYNC completes in them."""
        c = _int32("encoder count", count)
        data = bytes(data)
        if data:
            self._lib.omms_slave_rx(ctypes.byref(self._s), data, len(data), c)

    def rx_timeout(self) -> None:
        """The line idle for the inter-byte timeout: a partial frame's start byte is dropped
        (``timed_out``) and its other bytes searched for frames, again for each part found
        (the line is still idle) until nothing is held; nothing if none is held."""
        self._lib.omms_slave_rx_timeout(ctypes.byref(self._s))

    def step(self, count) -> float:
        """One servo period with the encoder count since power-up; the output (V or N m).

        The output joins the latch window (the next SYNC's mean and CLIPPED); nothing is
        queued.
        """
        return self._lib.omms_slave_step(ctypes.byref(self._s), _int32("encoder count", count))

    def restart(self) -> None:
        """Power-up again (a reset of the microcontroller): every byte of state is lost,
        the counters and the snapshot included; the configuration is the flashed one.
        Every snapshot carries BOOT again, until a RESET."""
        self._lib.omms_slave_init(ctypes.byref(self._s), ctypes.byref(self._cfg))

    def tx(self) -> bytes:
        """Every pending byte the slave has to send (and the queue emptied)."""
        out = []
        while True:
            n = self._lib.omms_slave_tx(ctypes.byref(self._s), self._buf, _TX_CAPACITY)
            if n <= 0:
                return b"".join(out)
            out.append(self._buf.raw[:n])

    # ---- read-only views of the struct

    def _c(self, name):
        return int(getattr(self._s.counters, name))

    bytes = property(lambda self: self._c("bytes"), doc="bytes received")
    frames_ok = property(lambda self: self._c("frames_ok"), doc="frames whose CRC matched")
    corrupted = property(lambda self: self._c("corrupted"), doc="CRC mismatches")
    oversize = property(lambda self: self._c("oversize"), doc="length bytes over 32")
    timed_out = property(lambda self: self._c("timed_out"),
                         doc="partial frames dropped by the inter-byte timeout")
    rejected = property(lambda self: self._c("rejected"),
                        doc="frames for it of an unknown type, a wrong length or version, a "
                            "non-finite SETPOINT, an unknown CONFIG item; broadcasts other "
                            "than SYNC and RESET")
    not_for_me = property(lambda self: self._c("not_for_me"),
                          doc="frames for another device, or of a device-to-master type")
    ignored = property(lambda self: self._c("ignored"),
                       doc="SETPOINTs ignored in the safe state (ACK SAFE)")
    duplicates = property(lambda self: self._c("duplicates"),
                          doc="SETPOINTs acknowledged as resends (ACK DUPLICATE)")
    tx_dropped = property(lambda self: self._c("tx_dropped"),
                          doc="replies dropped on a full transmit buffer")
    bad_frames = property(lambda self: int(self._lib.omms_slave_bad_frames(ctypes.byref(self._s))),
                          doc="corrupted + oversize + timed_out + rejected, saturating at "
                              "65535 (now; STATUS carries it as latched)")
    flags = property(lambda self: int(self._lib.omms_slave_flags(ctypes.byref(self._s))),
                     doc="the flags as they stand now (an ACK's; a SYNC latches them): "
                         "CLIPPED since the last SYNC, BOOT from power-up until a RESET")
    booted = property(lambda self: bool(self._s.booted),
                      doc="no RESET since power-up: every snapshot carries BOOT")
    partial = property(lambda self: bool(self._lib.omms_slave_partial(ctypes.byref(self._s))),
                       doc="part of a frame is held (what rx_timeout would drop)")
    last_clipped = property(lambda self: bool(self._s.last_clipped),
                            doc="the last step's output was clipped by the limit")
    clipped = property(lambda self: bool(self._s.clipped),
                       doc="a step since the last SYNC was clipped (the next CLIPPED)")
    latched_tick = property(lambda self: int(self._s.latched_tick),
                            doc="the last SYNC's tick (0xFFFFFFFF before the first)")
    latched_count = property(lambda self: int(self._s.latched_count),
                             doc="the encoder count latched by the last SYNC")
    latched_mean = property(lambda self: float(self._s.latched_mean),
                            doc="the mean output latched by the last SYNC")
    latched_flags = property(lambda self: int(self._s.latched_flags),
                             doc="the flags latched by the last SYNC")
    window = property(lambda self: (float(self._s.output_sum), int(self._s.output_n)),
                      doc="(sum, number) of the outputs since the last SYNC")
    watchdog_trips = property(lambda self: int(self._s.watchdog_trips))
    watchdog_steps = property(lambda self: int(self._s.watchdog_steps),
                              doc="the step k after a SETPOINT at which the watchdog trips")
    safe = property(lambda self: bool(self._s.safe), doc="in the safe state (until RESET)")
    has_setpoint = property(lambda self: bool(self._s.has_setpoint))
    integral = property(lambda self: float(self._s.integral), doc="I, rad")
    ff = property(lambda self: float(self._s.feedforward), doc="feed-forward, V or N m")
    feedforward = ff
    rate = property(lambda self: float(self._s.rate), doc="rate set-point, rad/s")
    slope = property(lambda self: float(self._s.slope), doc="its slope, rad/s^2")
    measured = property(lambda self: float(self._s.measured), doc="last measured rate, rad/s")
    error = property(lambda self: float(self._s.error), doc="last rate error e, rad/s")
    output = property(lambda self: float(self._s.output), doc="last output, V or N m")
    count = property(lambda self: int(self._s.count), doc="last encoder count")
    since = property(lambda self: int(self._s.since), doc="steps since the last SETPOINT")
    setpoint_seq = property(lambda self: int(self._s.setpoint_seq),
                            doc="the seq of the last SETPOINT taken (0: none yet)")
    config_ok = property(lambda self: bool(self._s.config_ok),
                         doc="the configuration is valid (else the output is held at 0)")
    pending = property(lambda self: int(self._s.tx_n), doc="bytes waiting in the transmit queue")

    def counters(self) -> dict:
        """Every counter, by name."""
        return {n: self._c(n) for n, _ in _Counters._fields_} | {
            "bad_frames": self.bad_frames, "watchdog_trips": self.watchdog_trips}

    def __repr__(self) -> str:
        c = self._s.config
        return (f"CSlave(address=0x{c.address:02X}, kind={c.kind}, flags=0x{self.flags:02X}, "
                f"frames_ok={self.frames_ok}, bad_frames={self.bad_frames})")
