"""The slave firmware in C (omms.system.firmware, src/omms/system/firmware/), protocol version 2:
CRC, the polled frames (HELLO, POLL and the SYNC latch, SETPOINT and ACK, RESET and BOOT,
VERSION and CONFIG, ERROR, the broadcast rules), the inter-byte timeout, the servo against
the Python slave model, the watchdog, the limit, a fuzzed parser against the Python one, the
POSIX bench shell on a pseudo-terminal, and the build."""
from __future__ import annotations

import ctypes
import json
import math
import os
import random
import select
import signal
import struct
import subprocess
import sys
import time
import tty
from pathlib import Path

import pytest

from omms.config import ConfigError
from omms.kernels import slaves as model
from omms.kernels.actuators import saturate
from omms.kernels.adc import encoder_count
from omms.kernels.records import Applied, Command, Limits, Servo, ServoState, Setpoints, SlaveParams, SlaveState, State
from omms.system import firmware as fw
from omms.system import protocol as pr

try:
    fw.library()
except ConfigError as exc:  # pragma: no cover - only without a C compiler
    if "no C compiler" in str(exc):
        pytest.skip(str(exc), allow_module_level=True)
    raise

DT = 0.01 / 10                      # the slave period of omms.sim.pack.servo_record (T / steps)
K_JOINT = 2000 * 144 / (2 * math.pi)  # counts/rad (omms.sensors.joints: 500 lines x4, 144:1)
K_WHEEL = 2000 * 71 / (2 * math.pi)   # 500 lines x4, 71:1
SAFE_NOSP = pr.FLAG_SAFE | pr.FLAG_NO_SETPOINT
BOOT = pr.FLAG_BOOT                 # in every snapshot from power-up (or restart()) until a RESET
POWER_UP = SAFE_NOSP | BOOT
#: The snapshot before the first SYNC (STATUS's fields).
NO_SYNC = (pr.NO_TICK, 0, 0.0, POWER_UP, 0, 0, 0)


def seq_sum(xs) -> float:
    """The sum of ``xs`` added left to right in double (as the slave adds its outputs)."""
    acc = 0.0
    for x in xs:
        acc += x
    return acc


def replies(slave) -> list:
    """The frames the slave has pending, parsed by the Python side (all CRCs good)."""
    p = pr.Parser()
    out = p.feed(slave.tx())
    assert p.corrupted == 0 and p.oversize == 0 and not p.partial
    return out


def addr_of(slave) -> int:
    return int(slave._s.config.address)


def send(slave, addr, mtype, *values, seq=1, count=0):
    """One frame of ``mtype`` to ``addr``, received with the encoder at ``count``."""
    slave.rx(pr.encode(addr, mtype, seq, pr.pack(mtype, *values)), count)


def ask(slave, mtype, *values, seq=1, count=0):
    """A request addressed to the slave: its one answer (a Frame)."""
    send(slave, addr_of(slave), mtype, *values, seq=seq, count=count)
    (f,) = replies(slave)
    assert f.addr == addr_of(slave)
    return f


def answer(slave, mtype, *values, seq=1, count=0) -> tuple:
    """``ask``, and the answer's (type, fields)."""
    f = ask(slave, mtype, *values, seq=seq, count=count)
    return f.type, pr.unpack(f.type, f.payload)


def sync(slave, tick, count=0, addr=pr.BROADCAST):
    """SYNC(``tick``) with the encoder at ``count``: latched, never answered."""
    send(slave, addr, pr.SYNC, tick, seq=tick % 255 + 1, count=count)
    assert slave.tx() == b""


def poll(slave, seq=1) -> tuple:
    """POLL: STATUS's fields (tick, count, mean, flags, setpoint_seq, bad_frames, trips)."""
    f = ask(slave, pr.POLL, seq=seq)
    assert f.type == pr.STATUS
    return pr.unpack(pr.STATUS, f.payload)


def setpoint(slave, ff, rate=0.0, slope=0.0, seq=1) -> tuple:
    """SETPOINT: the ACK's fields (seq, result, flags)."""
    f = ask(slave, pr.SETPOINT, ff, rate, slope, seq=seq)
    assert f.type == pr.ACK
    return pr.unpack(pr.ACK, f.payload)


def reset(slave, seq=1) -> tuple:
    f = ask(slave, pr.RESET, seq=seq)
    assert f.type == pr.ACK
    return pr.unpack(pr.ACK, f.payload)


# --------------------------------------------------------------------------- CRC


def test_crc_check_value_and_random_buffers():
    assert pr.crc16(b"123456789") == 0x29B1
    assert fw.crc16(b"123456789") == 0x29B1
    assert fw.crc16(b"") == pr.crc16(b"") == 0xFFFF
    rng = random.Random(10)
    for _ in range(300):
        buf = rng.randbytes(rng.randrange(0, 80))
        assert fw.crc16(buf) == pr.crc16(buf)


# --------------------------------------------------------------------------- HELLO, VERSION, CONFIG


def test_hello_is_answered_when_addressed_only():
    wheel = fw.CSlave(0x02, "wheel", K_WHEEL, DT)
    joint = fw.CSlave(0x05, "joint", K_JOINT, DT, gain=0.05)
    for s, addr, kind in ((wheel, 0x02, pr.KIND_WHEEL), (joint, 0x05, pr.KIND_JOINT)):
        f = ask(s, pr.HELLO, pr.VERSION, seq=7)
        assert (f.addr, f.type, f.seq) == (addr, pr.HELLO_ACK, 0)
        assert pr.unpack(pr.HELLO_ACK, f.payload) == (2, kind)
    # Byte by byte the same, with the slave's own next seq.
    for b in pr.encode(0x02, pr.HELLO, 8, pr.pack(pr.HELLO, 2)):
        wheel.rx(bytes([b]))
    (f,) = replies(wheel)
    assert (f.addr, f.type, f.seq) == (0x02, pr.HELLO_ACK, 1)
    # Another device's: not for it. A broadcast HELLO: rejected, never answered (two
    # devices answering at once would collide).
    send(wheel, 0x03, pr.HELLO, 2)
    assert wheel.tx() == b"" and wheel.not_for_me == 1 and wheel.rejected == 0
    send(wheel, pr.BROADCAST, pr.HELLO, 2)
    assert wheel.tx() == b"" and wheel.rejected == 1 and wheel.bad_frames == 1
    assert wheel.frames_ok == 4
    # The next answer carries seq 2: the unanswered frames used none.
    assert ask(wheel, pr.HELLO, 2).seq == 2


def test_hello_of_another_version_gives_error_version():
    s = fw.CSlave(0x01, "wheel", K_WHEEL, DT)
    for i, v in enumerate((1, 3, 0, 255)):
        assert answer(s, pr.HELLO, v) == (pr.ERROR, (pr.ERR_VERSION, v))
        assert s.rejected == i + 1 and s.bad_frames == i + 1
    assert answer(s, pr.HELLO, 2) == (pr.HELLO_ACK, (2, 0))


def test_version_and_every_config_item():
    cfg = dict(counts_per_rad=K_JOINT, dt=DT, kp=37.5, ki=412.25, gain=0.0123, limit=1.75,
               watchdog=0.05, ramp=True)
    joint = fw.CSlave(0x06, "joint", **cfg)
    wheel = fw.CSlave(0x01, "wheel", K_WHEEL, DT, kp=0.3, ki=2.0, gain=1.0, limit=24.0,
                      watchdog=0.0, ramp=False)
    assert answer(joint, pr.VERSION_READ) == (pr.VERSION_REPLY, (2, 1, 2, 0, 0))
    assert answer(wheel, pr.VERSION_READ) == (pr.VERSION_REPLY,
                                              (pr.VERSION, pr.KIND_WHEEL, *pr.FIRMWARE_VERSION))
    want_joint = (1.0, K_JOINT, DT, 37.5, 412.25, 0.0123, 1.75, 0.05, 1.0, 1.0)
    want_wheel = (0.0, K_WHEEL, DT, 0.3, 2.0, 1.0, 24.0, 0.0, 0.0, 1.0)
    assert len(want_joint) == len(pr.CONFIG_ITEMS) == 10
    for s, want in ((joint, want_joint), (wheel, want_wheel)):
        for item, value in enumerate(want):
            # f64 on the wire: every value to the bit (K_JOINT is not a float32).
            assert answer(s, pr.CONFIG_READ, item) == (pr.CONFIG, (item, value)), item
    assert K_JOINT != struct.unpack("<f", struct.pack("<f", K_JOINT))[0]
    # Another item: ERROR ITEM, the item as the detail (counted as rejected).
    for n, item in enumerate((10, 11, 0x7E, 255)):
        assert answer(joint, pr.CONFIG_READ, item) == (pr.ERROR, (pr.ERR_ITEM, item))
        assert joint.rejected == n + 1
    # Broadcast: rejected, not answered.
    for mtype, values in ((pr.VERSION_READ, ()), (pr.CONFIG_READ, (1,))):
        send(joint, pr.BROADCAST, mtype, *values)
        assert joint.tx() == b""
    assert joint.rejected == 6
    # An invalid configuration (dt = 0) says so in item 9, and still answers everything.
    bad = fw.CSlave(0x06, "joint", **cfg)
    bad._cfg.dt = 0.0
    bad.restart()
    assert not bad.config_ok
    assert answer(bad, pr.CONFIG_READ, 9) == (pr.CONFIG, (9, 0.0))
    assert answer(bad, pr.CONFIG_READ, 2) == (pr.CONFIG, (2, 0.0))
    assert answer(bad, pr.VERSION_READ) == (pr.VERSION_REPLY, (2, 1, 2, 0, 0))


# --------------------------------------------------------------------------- POLL and the latch


def test_poll_before_the_first_sync_gives_the_power_up_snapshot():
    s = fw.CSlave(0x04, "joint", K_JOINT, DT, gain=0.05)
    assert poll(s) == NO_SYNC
    assert (s.latched_tick, s.latched_count, s.latched_mean) == (0xFFFFFFFF, 0, 0.0)
    # Steps, a SETPOINT taken and a bad frame change the state, not the snapshot: a POLL
    # reads what the last SYNC latched, and there was none.
    assert setpoint(s, 1.5, seq=9) == (9, pr.ACK_TAKEN, BOOT)
    for c in (10, 20, 30):
        assert s.step(c) == 1.5
    bad = bytearray(pr.encode(0x04, pr.POLL, 2))
    bad[-1] ^= 1
    s.rx(bytes(bad))
    assert s.corrupted == 1 and s.bad_frames == 1 and s.tx() == b""
    assert poll(s) == NO_SYNC
    # restart() is a power-up: the snapshot goes back to "no SYNC" too.
    sync(s, 5, count=30)
    assert poll(s)[:2] == (5, 30)
    s.restart()
    assert poll(s) == NO_SYNC


def test_sync_latches_the_count_it_is_given_and_the_mean_since_the_last():
    s = fw.CSlave(0x04, "joint", K_JOINT, DT, gain=0.05)   # kp = ki = 0: output = ff
    sync(s, 10, count=100)
    assert poll(s) == (10, 100, 0.0, POWER_UP, 0, 0, 0)   # no sample yet: mean 0
    assert reset(s) == (1, pr.ACK_TAKEN, SAFE_NOSP)       # the master's answer to BOOT
    assert setpoint(s, 1.0, seq=1) == (1, pr.ACK_TAKEN, 0)
    assert [s.step(c) for c in (101, 102)] == [1.0, 1.0]
    assert setpoint(s, 4.0, seq=2)[1] == pr.ACK_TAKEN
    assert s.step(103) == 4.0
    assert s.window == (6.0, 3)
    # The count is the one given with the SYNC's bytes (the encoder at that moment), not
    # any step's; the mean is over the three samples since the last SYNC: (1 + 1 + 4) / 3.
    sync(s, 11, count=555)
    assert poll(s) == (11, 555, 2.0, 0, 2, 0, 0)
    assert s.window == (0.0, 0) and s.latched_mean == 2.0 and s.latched_count == 555
    # A POLL without a new SYNC returns the same snapshot again, whatever happened since;
    # each answer is a new frame (the slave's seq goes on).
    s.step(104)                                           # 4.0
    assert setpoint(s, 1.0, seq=3)[1] == pr.ACK_TAKEN
    s.step(105)                                           # 1.0
    first = ask(s, pr.POLL, seq=4)
    again = ask(s, pr.POLL, seq=5)
    assert first.payload == again.payload and again.seq == first.seq + 1
    assert pr.unpack(pr.STATUS, again.payload) == (11, 555, 2.0, 0, 2, 0, 0)
    # A sample at the same instant as the SYNC comes after the latch when rx comes
    # first: its count is the tick's, its output belongs to the next window.
    sync(s, 12, count=106)
    assert s.step(106) == 1.0
    assert poll(s) == (12, 106, 2.5, 0, 3, 0, 0)          # (4 + 1) / 2: not the 106 sample
    assert setpoint(s, 7.0, seq=4)[1] == pr.ACK_TAKEN
    sync(s, 13, count=107)
    assert poll(s)[:3] == (13, 107, 1.0)                  # the 106 sample alone
    # Two SYNCs with no sample between: the second's window is empty (mean 0).
    sync(s, 14, count=108)
    assert poll(s)[:3] == (14, 108, 0.0)
    # The tick is the SYNC's u32, whole; the count an int32, both ends.
    for tick, count in ((0xDEADBEEF, -2 ** 31), (0, 2 ** 31 - 1), (0xFFFFFFFE, -1)):
        sync(s, tick, count=count)
        assert poll(s)[:2] == (tick, count)
    # A mean that is not a short binary fraction: the outputs added in order, divided by
    # their number, in double.
    vals = (0.1, 0.2, 0.7, -1.3, 2.9, 1e-3, 3.3)
    for i, v in enumerate(vals):
        assert setpoint(s, v, seq=10 + i)[1] == pr.ACK_TAKEN
        assert s.step(0) == v
    sync(s, 20)
    assert poll(s)[2] == seq_sum(vals) / 7 == (((((0.1 + 0.2) + 0.7) - 1.3) + 2.9) + 1e-3
                                                + 3.3) / 7
    # A SYNC addressed to the slave latches too (not answered); a SYNC of a wrong length
    # latches nothing (addressed: ERROR LENGTH; broadcast: counted, unanswered).
    s.step(0)
    sync(s, 21, count=-5, addr=0x04)
    assert poll(s)[:3] == (21, -5, 3.3)
    s.rx(pr.encode(0x04, pr.SYNC, 1, b"\x16\x00\x00"), 77)
    assert [(f.type, pr.unpack(pr.ERROR, f.payload)) for f in replies(s)] == [
        (pr.ERROR, (pr.ERR_LENGTH, pr.SYNC))]
    s.rx(pr.encode(pr.BROADCAST, pr.SYNC, 1, b"\x16\x00\x00\x00\x00"), 77)
    assert s.tx() == b"" and s.rejected == 2
    assert poll(s)[:3] == (21, -5, 3.3)
    # The snapshot's counters are those of the SYNC's moment.
    sync(s, 22)
    assert poll(s)[5] == 2 == s.bad_frames


def test_status_flags_are_latched_with_the_snapshot():
    s = fw.CSlave(0x05, "joint", K_JOINT, DT, gain=0.05)
    sync(s, 1)
    assert poll(s)[3] == POWER_UP
    assert setpoint(s, 1.0, seq=3) == (3, pr.ACK_TAKEN, BOOT)
    # The state changed (set-point taken); the snapshot did not.
    assert s.flags == BOOT and poll(s)[3:5] == (POWER_UP, 0)
    s.step(0)
    sync(s, 2)
    assert poll(s)[3:5] == (BOOT, 3)
    # setpoint_seq is latched with the flags (the same snapshot again): a SETPOINT taken
    # after the SYNC shows at the next.
    assert setpoint(s, 2.0, seq=4)[1] == pr.ACK_TAKEN
    assert poll(s)[3:5] == (BOOT, 3)
    sync(s, 3)
    assert poll(s)[3:5] == (BOOT, 4)
    # A RESET after the SYNC: the snapshot still says BOOT (until the next SYNC).
    reset(s, seq=5)
    assert poll(s)[3] == BOOT
    sync(s, 4)
    assert poll(s)[3:5] == (SAFE_NOSP, 4)


# --------------------------------------------------------------------------- SETPOINT and ACK


def test_setpoint_ack_taken_duplicate_and_safe():
    s = fw.CSlave(0x03, "wheel", K_WHEEL, DT, watchdog=5 * DT)  # kp = ki = 0: ff + 0
    reset(s, seq=1)
    # TAKEN, with the flags after taking it.
    assert setpoint(s, 1.0, 0.5, 10.0, seq=2) == (2, pr.ACK_TAKEN, 0)
    assert (s.ff, s.rate, s.slope, s.setpoint_seq) == (1.0, 0.5, 10.0, 2)
    assert [s.step(0) for _ in range(3)] == [1.0] * 3 and s.since == 3
    # A resend (same seq, no SYNC since): DUPLICATE, not taken again: the ramp and the
    # watchdog go on from the first copy (whatever the resend carries).
    assert setpoint(s, 9.0, 7.0, 1.0, seq=2) == (2, pr.ACK_DUPLICATE, 0)
    assert (s.ff, s.rate, s.slope, s.since) == (1.0, 0.5, 10.0, 3) and s.duplicates == 1
    assert s.step(0) == 1.0 and s.error == 0.5 + 10.0 * (3 * DT)   # k = 3: not restarted
    assert setpoint(s, 1.0, 0.5, 10.0, seq=2)[1] == pr.ACK_DUPLICATE and s.duplicates == 2
    assert s.step(0) == 1.0 and s.since == 5 and not s.safe
    # Five samples after the first copy the watchdog trips: the resends did not feed it.
    assert s.step(0) == 0.0 and s.safe and s.watchdog_trips == 1
    # Safe: SAFE, ignored, until RESET (the flags tell why).
    assert setpoint(s, 2.0, seq=3) == (3, pr.ACK_SAFE, pr.FLAG_WATCHDOG | pr.FLAG_SAFE)
    assert setpoint(s, 2.0, seq=2)[1] == pr.ACK_SAFE           # safe first, duplicate or not
    assert s.ignored == 2 and s.ff == 1.0 and s.step(0) == 0.0
    assert reset(s, seq=4) == (4, pr.ACK_TAKEN, SAFE_NOSP)
    # Another seq is another set-point; a SYNC ends the resend window, so the same seq
    # after it is taken again (its ramp restarts).
    assert setpoint(s, 3.0, 1.0, 0.0, seq=5)[1] == pr.ACK_TAKEN
    s.step(0)
    s.step(0)
    assert s.since == 2
    assert setpoint(s, 3.0, 1.0, 0.0, seq=6)[1] == pr.ACK_TAKEN and s.since == 0
    s.step(0)
    assert setpoint(s, 3.0, 1.0, 0.0, seq=6)[1] == pr.ACK_DUPLICATE and s.since == 1
    sync(s, 1)
    assert setpoint(s, 4.0, 1.0, 0.0, seq=6) == (6, pr.ACK_TAKEN, 0)
    assert s.since == 0 and s.ff == 4.0
    # (RESET undoes the set-point, so a resend of the last one after it is taken again:
    # ACK DUPLICATE would tell the master a set-point is in force that RESET cleared.)
    reset(s, seq=7)
    assert setpoint(s, 4.0, 1.0, 0.0, seq=6)[1] == pr.ACK_TAKEN and s.has_setpoint
    assert s.duplicates == 3 and s.rejected == 0


def test_setpoint_of_a_non_finite_value_gives_error_value():
    s = fw.CSlave(0x03, "wheel", K_WHEEL, DT)
    assert setpoint(s, 1.0, seq=1)[1] == pr.ACK_TAKEN
    n = 0
    for bad in (math.nan, math.inf, -math.inf):
        for pos in range(3):
            values = [0.5, 0.25, 0.125]
            values[pos] = bad
            assert answer(s, pr.SETPOINT, *values, seq=2) == (pr.ERROR, (pr.ERR_VALUE, pr.SETPOINT))
            n += 1
            assert s.rejected == n and s.bad_frames == n
    assert (s.ff, s.rate, s.slope, s.setpoint_seq) == (1.0, 0.0, 0.0, 1)   # not taken
    # 64-bit on the wire: a value beyond float32's range is finite, and taken as sent.
    assert setpoint(s, 1e300, -3.4e39, 1e-320, seq=3)[1] == pr.ACK_TAKEN
    assert (s.ff, s.rate, s.slope) == (1e300, -3.4e39, 1e-320)


# --------------------------------------------------------------------------- RESET and BOOT


def test_boot_flag_is_set_by_power_up_and_cleared_by_reset():
    """BOOT (0x10): in every snapshot from omms_slave_init (power-up, restart()) until a
    RESET, so that neither a lost STATUS nor a SETPOINT taken since can hide a restart;
    RESET clears it and never sets it."""
    s = fw.CSlave(0x02, "wheel", K_WHEEL, DT)
    assert s.booted and s.flags == POWER_UP
    assert s.flags == POWER_UP                   # reading the flags does not clear it
    # Steps, HELLOs, SYNCs and POLLs leave it: only RESET clears it.
    s.step(7)
    assert ask(s, pr.HELLO, 2).type == pr.HELLO_ACK and s.booted
    sync(s, 1, count=8)
    assert poll(s) == (1, 8, 0.0, POWER_UP, 0, 0, 0)
    sync(s, 2, count=9)
    assert poll(s)[3] == POWER_UP and s.booted   # a lost STATUS: the next still tells
    assert reset(s) == (1, pr.ACK_TAKEN, SAFE_NOSP)
    assert not s.booted and s.flags == SAFE_NOSP
    sync(s, 3, count=10)
    assert poll(s)[3] == SAFE_NOSP
    assert setpoint(s, 1.0, seq=5)[1] == pr.ACK_TAKEN
    s.step(10)
    sync(s, 4, count=11)
    assert poll(s)[3:5] == (0, 5)
    # RESET keeps the count and the rate estimate (the next sample measures from the last
    # one), the counters, setpoint_seq and the trips; clears the set-point and integral.
    s.rx(b"\x7e\x02\x10\x30")                   # an oversize length: a bad frame
    assert s.step(20) == 1.0 and s.measured == (20 / K_WHEEL - 10 / K_WHEEL) / DT
    assert reset(s, seq=6) == (6, pr.ACK_TAKEN, SAFE_NOSP)
    assert s.step(30) == 0.0 and s.measured == (30 / K_WHEEL - 20 / K_WHEEL) / DT != 0.0
    assert (s.setpoint_seq, s.oversize, s.bad_frames, s.integral, s.ff) == (5, 1, 1, 0.0, 0.0)
    # RESET never sets it (RESET is not a power-up: the encoder count goes on).
    reset(s, seq=7)
    sync(s, 5, count=31)
    assert poll(s) == (5, 31, 0.5, SAFE_NOSP, 5, 1, 0)   # the samples at 20 (1.0), 30 (0)
    # restart() is a power-up: BOOT again, counters and setpoint_seq back to 0.
    s.restart()
    assert s.booted and s.flags == POWER_UP and s.bad_frames == 0 and s.setpoint_seq == 0
    sync(s, 6, count=0)
    assert poll(s) == (6, 0, 0.0, POWER_UP, 0, 0, 0)
    # The race the flag is for: the slave restarts and takes a SETPOINT before the next
    # SYNC. NO_SETPOINT is gone and setpoint_seq is not 0, so only BOOT tells the master
    # that the count (3, not 31 or more) started again from 0.
    s.restart()
    assert setpoint(s, 1.5, seq=17) == (17, pr.ACK_TAKEN, BOOT)
    assert s.step(0) == 1.5 and s.flags == BOOT
    sync(s, 7, count=3)
    assert poll(s) == (7, 3, 1.5, BOOT, 17, 0, 0)
    sync(s, 8, count=4)
    assert poll(s)[3] == BOOT
    # RESET (the master's answer) clears BOOT and the set-point: held at 0 until the next.
    reset(s, seq=18)
    s.step(5)
    sync(s, 9, count=5)
    assert poll(s) == (9, 5, 0.0, SAFE_NOSP, 17, 0, 0)


def test_broadcast_frames_are_never_answered():
    s = fw.CSlave(0x02, "wheel", K_WHEEL, DT, watchdog=2 * DT)
    # SETPOINT broadcast: rejected (counted), not answered, not taken.
    send(s, pr.BROADCAST, pr.SETPOINT, 1.0, 0.0, 0.0, seq=3)
    assert s.tx() == b"" and s.rejected == 1 and not s.has_setpoint
    # RESET broadcast: taken (BOOT cleared, the safe state left), not answered.
    assert setpoint(s, 1.0, seq=4)[1] == pr.ACK_TAKEN
    assert [s.step(0) for _ in range(3)] == [1.0, 1.0, 0.0] and s.safe
    send(s, pr.BROADCAST, pr.RESET, seq=5)
    assert s.tx() == b"" and not s.safe and not s.booted and s.flags == SAFE_NOSP
    assert s.rejected == 1 and s.watchdog_trips == 1
    # Every other type, broadcast: rejected, not answered (HELLO, POLL, VERSION_READ,
    # CONFIG_READ, a SENSOR_REQUEST meant for the board, the simulator's WAIT, an unknown
    # type, a SYNC or RESET of a wrong length).
    for mtype, payload in ((pr.HELLO, b"\x02"), (pr.POLL, b""), (pr.VERSION_READ, b""),
                           (pr.CONFIG_READ, b"\x01"), (pr.SENSOR_REQUEST, b"\x00"),
                           (pr.WAIT, pr.pack(pr.WAIT, 10 ** 9)), (0x55, b"abc"),
                           (pr.SYNC, b"\x01\x02"), (pr.RESET, b"\x00")):
        s.rx(pr.encode(pr.BROADCAST, mtype, 9, payload))
    assert s.tx() == b"" and s.rejected == 10 and s.bad_frames == 10
    # A SYNC broadcast is taken: the next POLL says so (with the 10 bad frames, and the
    # mean of the three samples since power-up).
    sync(s, 77, count=12)
    assert poll(s) == (77, 12, 2.0 / 3.0, SAFE_NOSP, 4, 10, 1)


def test_frames_not_for_the_slave_are_counted_never_answered():
    s = fw.CSlave(0x02, "wheel", K_WHEEL, DT)
    # Device-to-master types, whatever their address (an echo of its own answer included).
    n = 0
    for mtype in sorted(pr.DEVICE_TYPES):
        size = struct.calcsize(pr.LAYOUTS[mtype])
        for addr in (0x02, pr.BROADCAST, 0x00, 0x03):
            s.rx(pr.encode(addr, mtype, 0, bytes(size)))
            n += 1
    # Requests for another device: another slave, the board, the master, the simulator.
    for addr, mtype, payload in ((0x01, pr.POLL, b""), (0x06, pr.SETPOINT, bytes(24)),
                                 (pr.BOARD, pr.SENSOR_REQUEST, b"\x00"),
                                 (pr.MASTER, pr.HELLO, b"\x02"),
                                 (pr.SIMULATOR, pr.WAIT, pr.pack(pr.WAIT, 5 * 10 ** 8)),
                                 (pr.SIMULATOR, pr.BYE, b""), (pr.SIMULATOR, pr.POLL, b"")):
        s.rx(pr.encode(addr, mtype, 0, payload))
        n += 1
    assert s.tx() == b"" and s.not_for_me == n == 7 * 4 + 7
    assert s.rejected == 0 and s.bad_frames == 0 and s.frames_ok == n


def test_rejected_frames_are_counted_and_answered():
    s = fw.CSlave(0x03, "wheel", K_WHEEL, DT)
    cases = [(pr.SETPOINT, bytes(12), (pr.ERR_LENGTH, pr.SETPOINT)),   # version 1's length
             (pr.SETPOINT, bytes(25), (pr.ERR_LENGTH, pr.SETPOINT)),
             (pr.SYNC, bytes(3), (pr.ERR_LENGTH, pr.SYNC)),
             (pr.POLL, b"\x00", (pr.ERR_LENGTH, pr.POLL)),
             (pr.RESET, b"\x00", (pr.ERR_LENGTH, pr.RESET)),
             (pr.HELLO, b"", (pr.ERR_LENGTH, pr.HELLO)),
             (pr.HELLO, b"\x02\x02", (pr.ERR_LENGTH, pr.HELLO)),
             (pr.VERSION_READ, b"\x00", (pr.ERR_LENGTH, pr.VERSION_READ)),
             (pr.CONFIG_READ, b"", (pr.ERR_LENGTH, pr.CONFIG_READ)),
             (0x55, b"abc", (pr.ERR_TYPE, 0x55)),
             (0x00, b"", (pr.ERR_TYPE, 0x00)),
             (pr.SENSOR_REQUEST, b"\x01", (pr.ERR_TYPE, pr.SENSOR_REQUEST)),
             (pr.WAIT, pr.pack(pr.WAIT, 10 ** 9), (pr.ERR_TYPE, pr.WAIT)),
             (pr.BYE, b"", (pr.ERR_TYPE, pr.BYE))]
    for i, (mtype, payload, err) in enumerate(cases):
        s.rx(pr.encode(0x03, mtype, i + 1, payload))
        (f,) = replies(s)
        assert f.type == pr.ERROR and pr.unpack(pr.ERROR, f.payload) == err and f.seq == i
        assert s.rejected == i + 1
    # The SYNC of the wrong length latched nothing; the SETPOINTs took nothing.
    assert poll(s) == NO_SYNC and not s.has_setpoint
    sync(s, 1)
    assert poll(s)[5] == len(cases) == s.bad_frames == s.rejected


def test_bad_frames_is_the_saturated_sum_of_four_counters():
    s = fw.CSlave(0x03, "wheel", K_WHEEL, DT)
    c = s._s.counters
    c.corrupted, c.oversize, c.timed_out, c.rejected = 20000, 20000, 10000, 5000
    assert s.bad_frames == 55000
    c.rejected = 15535
    assert s.bad_frames == 65535
    c.rejected = 15536
    assert s.bad_frames == 65535                 # the sum saturates
    c.corrupted, c.oversize, c.timed_out, c.rejected = 2 ** 32 - 1, 0, 0, 1
    assert s.bad_frames == 65535                 # each term saturates first (no wrap)
    c.corrupted, c.timed_out, c.rejected = 0, 70000, 0
    assert s.bad_frames == 65535
    sync(s, 1)
    assert poll(s)[5] == 65535
    s._s.watchdog_trips = 70000
    sync(s, 2)
    assert poll(s)[6] == 65535


def test_a_full_transmit_queue_drops_whole_answers():
    s = fw.CSlave(0x03, "wheel", K_WHEEL, DT)
    # Ten POLLs at once: 10 x 29 bytes, the queue holds 256: eight answers, two dropped
    # (the seq goes on from the answers kept).
    s.rx(b"".join(pr.encode(0x03, pr.POLL, k + 1) for k in range(10)))
    got = replies(s)
    assert [f.seq for f in got] == list(range(8)) and s.tx_dropped == 2
    assert ask(s, pr.POLL).seq == 8


# --------------------------------------------------------------------------- inter-byte timeout


def test_inter_byte_timeout_lets_a_frame_after_a_truncated_one_through():
    cut = pr.encode(0x02, pr.SETPOINT, 5, pr.pack(pr.SETPOINT, 1.0, 2.0, 3.0))[:12]
    tick = pr.encode(pr.BROADCAST, pr.SYNC, 6, pr.pack(pr.SYNC, 40)) + pr.encode(0x02, pr.POLL, 7)
    assert len(cut) + len(tick) < pr.frame_bytes(pr.SETPOINT)
    # Without the timeout, the truncated SETPOINT takes the SYNC and the POLL as its own
    # bytes: nothing latched, nothing answered (the master's reply timeout passes) ...
    s = fw.CSlave(0x02, "wheel", K_WHEEL, DT)
    s.rx(cut, 1)
    assert s.partial
    s.rx(tick, 2)
    assert s.tx() == b"" and s.latched_tick == pr.NO_TICK and s.partial
    # ... until later bytes complete it (here the next tick's SYNC): its CRC fails, and the
    # search from its second byte finds the old SYNC and POLL, handled late, with the
    # count of the moment they were found (9, not 2).
    s.rx(pr.encode(pr.BROADCAST, pr.SYNC, 8, pr.pack(pr.SYNC, 41)), 9)
    (f,) = replies(s)
    assert pr.unpack(pr.STATUS, f.payload)[:2] == (40, 9) and s.corrupted == 1
    # With the timeout (the line idle for t_ib after the cut), the same bytes: the SYNC
    # latches at once with its count, the POLL is answered at once.
    s = fw.CSlave(0x02, "wheel", K_WHEEL, DT)
    s.rx(cut, 1)
    s.rx_timeout()
    assert not s.partial and s.timed_out == 1 and s.bad_frames == 1
    s.rx(tick, 2)
    (f,) = replies(s)
    assert pr.unpack(pr.STATUS, f.payload) == (40, 2, 0.0, POWER_UP, 0, 1, 0)
    assert s.corrupted == 0
    # Nothing held: the timeout does nothing.
    s.rx_timeout()
    assert s.timed_out == 1 and s.tx() == b""


def test_inter_byte_timeout_searches_the_bytes_it_held():
    """A whole frame inside the held bytes of a partial one (the start byte of a frame cut
    short, then a SYNC and a POLL): found by the timeout's search, not lost with the part."""
    s = fw.CSlave(0x02, "wheel", K_WHEEL, DT)
    head = pr.encode(0x02, pr.SETPOINT, 5, pr.pack(pr.SETPOINT, 1.0, 2.0, 3.0))[:5]
    s.rx(head + pr.encode(pr.BROADCAST, pr.SYNC, 6, pr.pack(pr.SYNC, 99))
         + pr.encode(0x02, pr.POLL, 7), 123)
    assert s.tx() == b"" and s.partial and s.latched_tick == pr.NO_TICK
    py = pr.Parser()
    assert py.feed(head + pr.encode(pr.BROADCAST, pr.SYNC, 6, pr.pack(pr.SYNC, 99))
                   + pr.encode(0x02, pr.POLL, 7)) == []
    s.rx_timeout()
    (f,) = replies(s)
    # The SYNC latched the count of the rx that brought it (the last one: 123).
    assert pr.unpack(pr.STATUS, f.payload) == (99, 123, 0.0, POWER_UP, 0, 1, 0)
    assert [g.type for g in py.timeout()] == [pr.SYNC, pr.POLL]
    assert s.timed_out == py.timed_out == 1 and not s.partial and not py.partial
    # Several partial starts, one inside the other: one timeout drops them all (the line
    # is still idle for each part found again), each counted.
    junk = b"\x7e\x02\x7e\x02\x7e"
    s.rx(junk, 0)
    assert py.feed(junk) == [] and s.partial and py.partial
    s.rx_timeout()
    assert py.timeout() == []
    assert not s.partial and s.timed_out == py.timed_out == 4


# --------------------------------------------------------------------------- against the model


def _servo_record(limits: Limits) -> Servo:
    """A run's Servo as omms.sim.pack.servo_record builds it: the default gains."""
    params = SlaveParams(True, 10, True, (100.0, 100.0, 100.0), (2000.0, 2000.0, 2000.0),
                         (1.0, 1.0, 1.0), (20.0, 20.0, 20.0), (0.21, 0.083, 0.0061))
    return Servo(params, limits, True, K_JOINT, K_WHEEL,
                 (0.1, -0.4, 0.7), (0.37, 0.51, 0.93), (1.2, -2.1, 0.4), (0.63, 0.05, 0.88),
                 0.2, 0.05, DT)


def _angles(t: float):
    """A smooth trajectory of the three joints and the three wheels (rad)."""
    th = (0.1 + 0.3 * math.sin(2.1 * t) + 0.2 * t, -0.4 + 0.5 * math.sin(3.3 * t + 1.0),
          0.7 - 0.25 * t + 0.1 * math.cos(5.0 * t))
    wh = (1.2 + 6.0 * t + 0.5 * math.sin(4.0 * t), -2.1 - 3.0 * t + 0.8 * math.sin(2.5 * t),
          0.4 + 9.0 * t * t)
    return th, wh


def _state(t: float) -> State:
    th, wh = _angles(t)
    return State(0.0, 0.0, 0.0, *th, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *wh)


def _counts(sv: Servo, t: float) -> list:
    th, wh = _angles(t)
    return ([int(encoder_count(wh[i], sv.wheel_ref[i], sv.k_wheel, sv.phase_wheel[i]))
             for i in range(3)]
            + [int(encoder_count(th[i], sv.theta_ref[i], sv.k_joint, sv.phase_joint[i]))
               for i in range(3)])


def _master(k: int, tk: float):
    """The master's command, set-points and heading at tick ``k`` (doubles)."""
    ff = Command((3.0 + math.sin(tk), -2.0 + 0.5 * k / 7, 0.7 * math.cos(3 * tk)),
                 (0.3 * math.sin(2 * tk), -0.12 + 0.01 * k, 0.05 * math.cos(tk)))
    d = 0.02 * math.sin(11 * tk)     # something for the servo to correct
    sp = Setpoints((0.63 * math.cos(2.1 * tk) + 0.2 + d, 1.65 * math.cos(3.3 * tk + 1.0) - d,
                    -0.25 - 0.5 * math.sin(5.0 * tk)),
                   (-1.3 * math.sin(2.1 * tk), -5.4 * math.sin(3.3 * tk + 1.0),
                    -2.5 * math.cos(5.0 * tk)),
                   (0.3 * math.cos(tk) + d, 0.2 * math.sin(tk), 0.4 - 0.3 * tk),
                   (-0.3 * math.sin(tk), 0.2 * math.cos(tk), -0.3))
    return ff, sp, 0.3 + 0.4 * tk


class _Bus:
    """Six slaves on one multi-drop line: every device hears every byte, the master's and
    the other slaves' answers alike; ``request`` returns the addressed slave's answer."""

    def __init__(self, slaves):
        self.slaves = slaves
        self.seq = 0

    def put(self, data: bytes, counts):
        for s, c in zip(self.slaves, counts):
            s.rx(data, c)
        out = b"".join(s.tx() for s in self.slaves)
        if out:                      # the answer is on the line too: heard by every device
            for s, c in zip(self.slaves, counts):
                s.rx(out, c)
            assert all(s.tx() == b"" for s in self.slaves)
        p = pr.Parser()
        frames = p.feed(out)
        assert p.corrupted == 0 and not p.partial
        return frames

    def frame(self, addr, mtype, *values) -> bytes:
        self.seq = self.seq % 255 + 1           # the master's seq: 1..255
        return pr.encode(addr, mtype, self.seq, pr.pack(mtype, *values))

    def broadcast(self, mtype, *values, counts):
        return self.put(self.frame(pr.BROADCAST, mtype, *values), counts)

    def request(self, addr, mtype, *values, counts):
        (f,) = self.put(self.frame(addr, mtype, *values), counts)
        assert f.addr == addr
        return f, pr.unpack(f.type, f.payload)


def test_c_slaves_agree_with_the_python_slave_model():
    """Six C slaves on one bus against omms.kernels.slaves.servo, 30 ticks x 10 samples,
    each tick as docs/protocol.md's: SYNC, POLL each slave, SETPOINT each slave.

    **Bit for bit**, wheels and joints: outputs, integrals, and the mean output each STATUS
    carries (the slave's sum / n, the model's omms.kernels.slaves.mean_applied). The C
    evaluates the servo's operations in the order of the model, in IEEE double without
    contraction; each wheel ramps its own set-point (omms.kernels.slaves.motor_setpoints,
    as the master sends it); the SETPOINT's f64 carries the master's numbers exactly. This
    is what makes a lockstep run of the control system equal ``omms run`` to the bit
    (tests/test_realtime.py). CLIPPED against the model's clip flags, exactly, and each
    sample's clip (last_clipped) too; the count against the encoder at the tick.
    """
    sv = _servo_record(Limits(4.2, (0.33, 0.105, 0.05), False))
    ns = sv.slaves.steps
    cs = [fw.CSlave(**fw.slave_config(sv, ch)) for ch in range(6)]
    assert all(s.watchdog_steps == 50 for s in cs)
    bus = _Bus(cs)
    zero = (0.0, 0.0, 0.0)
    ss = ServoState(SlaveState(zero, zero, zero, zero, False), Command(zero, zero),
                    (0.0,) * 6, (0.0,) * 6)
    applied = None
    clipped_seen = set()
    for k in range(31):
        tk = k * ns * DT
        counts = _counts(sv, tk)
        # 1. SYNC(k): every slave latches the count of the tick; none answers.
        assert bus.broadcast(pr.SYNC, k, counts=counts) == []
        # 2. POLL each: the snapshot of the period before.
        for ch, s in enumerate(cs):
            f, (tick, count, mean, flags, sp_seq, bad, trips) = bus.request(
                ch + 1, pr.POLL, counts=counts)
            assert f.type == pr.STATUS and (tick, count, bad, trips) == (k, counts[ch], 0, 0)
            if k == 0:
                assert (mean, flags) == (0.0, POWER_UP)
                continue
            mean_m = model.mean_applied(applied, sv)
            want = (mean_m.u + mean_m.tau)[ch]
            clip = bool(applied.clipped[ch])
            assert flags == (pr.FLAG_CLIPPED if clip else 0), (k, ch)
            clipped_seen.add((ch, clip))
            assert mean == want, (k, ch, mean, want)
        if k == 30:
            break
        # 3. The master's law; 4. RESET where BOOT (the first tick), SETPOINT to each.
        ff, sp, phi = _master(k, tk)
        rate, slope = model.motor_setpoints(sp, phi, sv.L, sv.r)
        for ch in range(6):
            if k == 0:
                f, v = bus.request(ch + 1, pr.RESET, counts=counts)
                assert f.type == pr.ACK and v[1:] == (pr.ACK_TAKEN, SAFE_NOSP)
            ffc = (ff.u + ff.tau)[ch]
            f, v = bus.request(ch + 1, pr.SETPOINT, ffc, rate[ch], slope[ch], counts=counts)
            assert f.type == pr.ACK and v[:2] == (bus.seq, pr.ACK_TAKEN)
            assert cs[ch].ff == ffc and cs[ch].rate == rate[ch] and cs[ch].slope == slope[ch]
        # The samples of the period: the model as omms.kernels.tick and loop run it.
        x = _state(tk)
        cmd, ss = model.begin(x, ff, sp, phi, ss, sv)
        cmd0, flags0, _ = saturate(cmd, sv.limits)
        applied = Applied(cmd0.u, cmd0.tau, flags0)
        for j in range(ns):
            t = (k * ns + j) * DT
            x = _state(t)
            cnt = counts if j == 0 else _counts(sv, t)
            out_c = [s.step(c) for s, c in zip(cs, cnt)]
            # (the model's clip flags of this sample: substep's saturate, of servo's output)
            flags_m = flags0 if j == 0 else saturate(model.servo(j, x, ss, sv)[0], sv.limits)[1]
            cj, ss, applied = model.substep(j, x, cmd0, ss, applied, sv)
            out_m = list(cj.u) + list(cj.tau)
            I_m = list(ss.slaves.I_wheel) + list(ss.slaves.I_joint)
            for ch in range(6):
                c = cs[ch]
                assert out_c[ch] == out_m[ch], (k, j, ch, out_c[ch], out_m[ch])
                assert c.integral == I_m[ch], (k, j, ch)
                assert c.last_clipped == flags_m[ch], (k, j, ch)
    # The run did something: the servos were correcting, some periods clipped and some did
    # not, on wheels and joints.
    assert all(abs(s.integral) > 1e-5 for s in cs)
    both = {ch for ch in range(6) if {(ch, True), (ch, False)} <= clipped_seen}
    assert both & {0, 1, 2} and both & {3, 4, 5}, clipped_seen
    assert all(s.rejected == s.bad_frames == 0 for s in cs)
    # Each heard the others' answers (device-to-master: not for it) and their requests.
    assert all(s.not_for_me > 0 for s in cs)


# --------------------------------------------------------------------------- watchdog, limit


def test_watchdog_safe_state_and_reset():
    s = fw.CSlave(0x06, "joint", K_JOINT, DT, kp=50.0, ki=500.0, gain=0.01, watchdog=0.05)
    assert s.watchdog_steps == 50
    reset(s)
    # Regular service: a SETPOINT every 10 samples never trips it.
    for k in range(30):
        sync(s, k)
        assert setpoint(s, 0.25, 0.1, 0.0, seq=k + 1)[1] == pr.ACK_TAKEN
        window = [s.step(0) for _ in range(10)]
    assert s.watchdog_trips == 0 and not s.safe and s.integral != 0.0
    # The link dies after one more SETPOINT: samples 0..49 are served, sample 50
    # (50 ms after the SETPOINT's first sample) and every one after it output exactly 0.
    assert setpoint(s, 1.0, 0.0, 0.0, seq=77)[1] == pr.ACK_TAKEN
    outs = [s.step(0) for _ in range(80)]
    assert all(o != 0.0 for o in outs[:50])
    assert outs[50:] == [0.0] * 30
    assert s.safe and s.integral == 0.0 and s.watchdog_trips == 1
    sync(s, 100)
    tick, count, mean, flags, sp_seq, bad, trips = poll(s)
    assert flags == pr.FLAG_WATCHDOG | pr.FLAG_SAFE and trips == 1 and sp_seq == 77
    # The mean of the 90 samples since the last SYNC, the held zeros of the safe state in.
    assert mean == seq_sum(window + outs) / 90
    # Safe: SETPOINTs are ignored (ACK SAFE) until RESET.
    assert setpoint(s, 2.0, seq=78) == (78, pr.ACK_SAFE, pr.FLAG_WATCHDOG | pr.FLAG_SAFE)
    assert s.step(0) == 0.0 and s.ignored == 1 and s.ff == 1.0
    # RESET leaves the safe state; the output stays 0 until the next SETPOINT.
    assert reset(s, seq=79) == (79, pr.ACK_TAKEN, SAFE_NOSP)
    assert not s.safe and not s.has_setpoint
    assert s.step(0) == 0.0 and s.integral == 0.0 and s.ff == 0.0
    assert setpoint(s, 2.0, seq=80)[1] == pr.ACK_TAKEN
    assert s.step(0) == 2.0 and s.step(0) == 2.0        # e = 0: the feed-forward
    sync(s, 101)
    assert poll(s)[2:] == ((0.0 + 0.0 + 2.0 + 2.0) / 4, 0, 80, 0, 1)
    # A watchdog that is not a whole number of samples trips at the next sample; 0: none.
    assert fw.CSlave(1, 0, 1.0, DT, watchdog=0.0505).watchdog_steps == 51
    assert fw.CSlave(1, 0, 1.0, DT, watchdog=0.0).watchdog_steps == 0


def test_limit_clips_and_flags():
    s = fw.CSlave(0x01, "wheel", K_WHEEL, DT, limit=2.0)
    setpoint(s, 5.0)
    assert [s.step(0) for _ in range(4)] == [2.0] * 4
    assert s.last_clipped and s.clipped
    sync(s, 1)
    assert poll(s)[2:4] == (2.0, pr.FLAG_CLIPPED | BOOT)
    assert not s.clipped and s.flags == BOOT          # the window restarted
    setpoint(s, -5.0, seq=2)
    assert s.step(0) == -2.0 and s.last_clipped
    setpoint(s, 1.5, seq=3)
    assert s.step(0) == 1.5 and not s.last_clipped
    sync(s, 2)
    assert poll(s)[2:4] == (-0.25, pr.FLAG_CLIPPED | BOOT)   # one of the two clipped
    assert s.step(0) == 1.5
    sync(s, 3)
    assert poll(s)[2:4] == (1.5, BOOT)                # CLIPPED is per latch window
    # A sample at the same instant as the SYNC (rx first) clips in the next window.
    setpoint(s, 5.0, seq=4)
    sync(s, 4)
    assert s.step(0) == 2.0 and s.last_clipped
    assert poll(s)[2:4] == (0.0, BOOT)
    sync(s, 5)
    assert poll(s)[2:4] == (2.0, pr.FLAG_CLIPPED | BOOT)
    # An ACK carries CLIPPED as it stands (since the last SYNC).
    s.step(0)
    assert setpoint(s, 5.0, seq=6) == (6, pr.ACK_TAKEN, pr.FLAG_CLIPPED | BOOT)
    # The wheel output is ff + kp e + ki I (no gain), evaluated left to right.
    w = fw.CSlave(0x01, "wheel", 1000.0, DT, kp=0.7, ki=3.0, gain=123.0)
    setpoint(w, 0.1, 0.3, 0.0)
    out = w.step(0)
    e = 0.3
    assert out == 0.1 + 0.7 * e + 3.0 * (e * DT) and w.error == e


def test_an_invalid_configuration_answers_everything_and_holds_zero():
    bad = fw.CSlave(0x05, "joint", K_JOINT, DT)
    bad._cfg.dt = 0.0
    bad.restart()                        # omms_slave_init refuses it: config_ok = 0
    assert not bad.config_ok
    assert answer(bad, pr.HELLO, 2) == (pr.HELLO_ACK, (2, 1))
    assert setpoint(bad, 1.0, seq=3) == (3, pr.ACK_TAKEN, pr.FLAG_SAFE | BOOT)
    assert [bad.step(c) for c in (-5, -4)] == [0.0, 0.0]
    sync(bad, 3, count=-4)
    assert poll(bad) == (3, -4, 0.0, pr.FLAG_SAFE | BOOT, 3, 0, 0)
    assert reset(bad, seq=4) == (4, pr.ACK_TAKEN, SAFE_NOSP)
    # Address 0xFE (the simulator's) is not a slave's: the binding refuses it, and the C
    # marks the configuration invalid.
    with pytest.raises(ConfigError, match="firmware.address"):
        fw.CSlave(0xFE, "wheel", 1000.0, DT)
    bad._cfg.dt = DT
    bad._cfg.address = 0xFE
    bad.restart()
    assert not bad.config_ok
    bad._cfg.address = 0x05
    bad.restart()
    assert bad.config_ok


# --------------------------------------------------------------------------- fuzz

_FUZZ_ADDR = 0x02
_FUZZ_CONFIG = (0.0, 1000.0, 0.001, 1.0, 20.0, 1.0, 0.0, 0.0, 1.0, 1.0)   # CONFIG items 0-9
_FUZZ_RUNNER = r"""
import json, random, sys
from omms.system import firmware as fw
data = open(sys.argv[1], "rb").read()
rng = random.Random(int(sys.argv[2]))
gaps = json.load(open(sys.argv[3]))    # where the sender paused (the line idle)
s = fw.CSlave(%d, "wheel", 1000.0, 0.001, kp=1.0, ki=20.0, watchdog=0.0)
ops = []
i = g = 0
while i < len(data):
    end = i + rng.choice((1, 1, 2, 3, 7, 16, 39, 64, 200))
    while g < len(gaps) and gaps[g] <= i:
        g += 1
    pause = g < len(gaps) and gaps[g] <= end
    if pause:
        end = gaps[g]
    chunk = data[i:end]
    i += len(chunk)
    s.rx(chunk, i)                     # the count a SYNC in these bytes latches
    t = (pause and rng.random() < 0.9) or rng.random() < 0.03
    if t:
        s.rx_timeout()                 # the line idle after these bytes
    out = s.step(-i // 3)              # a count other than the rx's
    ops.append((i, t, s.tx().hex(), out))
json.dump({"counters": s.counters(), "ops": ops}, sys.stdout)
""" % _FUZZ_ADDR


def _fuzz_stream(rng: random.Random):
    """Random bytes and frames, valid, mutated and misaddressed; the intact frames; the
    offsets where the sender pauses (after a frame cut short and the frames after it)."""
    last_sp = [1]

    def valid():
        addr = rng.choice((_FUZZ_ADDR,) * 6 + (pr.BROADCAST, pr.BROADCAST, 0x01, 0x05,
                                                pr.BOARD, pr.SIMULATOR, pr.MASTER))
        mtype = rng.choice((pr.HELLO, pr.SYNC, pr.SYNC, pr.POLL, pr.POLL, pr.SETPOINT,
                            pr.SETPOINT, pr.SETPOINT, pr.RESET, pr.VERSION_READ, pr.CONFIG_READ,
                            pr.STATUS, pr.ACK, pr.CONFIG, pr.WAIT, pr.SENSOR_REQUEST, 0x55))
        n = struct.calcsize(pr.LAYOUTS[mtype]) if mtype in pr.LAYOUTS else 3
        if rng.random() < 0.07:
            n = rng.randrange(0, 33)          # a wrong length, mostly
        payload = rng.randbytes(n)
        seq = rng.randrange(256)
        if mtype == pr.HELLO and n == 1 and rng.random() < 0.8:
            payload = b"\x02"
        if mtype == pr.CONFIG_READ and n == 1:
            payload = bytes([rng.randrange(12)])
        if mtype == pr.SETPOINT and n == 24:
            v = [rng.uniform(-5, 5) for _ in range(3)]
            if rng.random() < 0.05:
                v[rng.randrange(3)] = rng.choice((math.nan, math.inf, -math.inf))
            payload = pr.pack(pr.SETPOINT, *v)
            if rng.random() < 0.3:
                seq = last_sp[0]              # a resend
            last_sp[0] = seq
        return pr.encode(addr, mtype, seq, payload)

    parts, intact, gaps = [], [], []
    size = 0

    def add(b: bytes, whole: bytes = b""):
        """Append ``b`` to the stream; ``whole``: the intact frame it ends with."""
        nonlocal size
        parts.append(b)
        size += len(b)
        if whole:
            intact.append((size - len(whole), whole))

    garbage = 0
    while garbage < 150_000:
        r = rng.random()
        if r < 0.02:                         # a burst of POLLs: more answers than the queue
            for _ in range(rng.randrange(6, 14)):
                f = pr.encode(_FUZZ_ADDR, pr.POLL, rng.randrange(256))
                add(f, f)
        elif r < 0.04:                       # a SETPOINT and its resend (the ACK "lost")
            f = pr.encode(_FUZZ_ADDR, pr.SETPOINT, rng.randrange(256),
                          pr.pack(pr.SETPOINT, *(rng.uniform(-5, 5) for _ in range(3))))
            add(f, f)
            add(f, f)
        elif r < 0.07:                       # a frame cut short, then a SYNC and a POLL that
            #                                  only a timeout lets through in time; a pause
            add(pr.encode(rng.choice((_FUZZ_ADDR, 0x05)), pr.SETPOINT, rng.randrange(256),
                          rng.randbytes(24))[:rng.randrange(1, 13)])
            add(pr.encode(pr.BROADCAST, pr.SYNC, rng.randrange(256),
                          pr.pack(pr.SYNC, rng.randrange(2 ** 32))))
            add(pr.encode(_FUZZ_ADDR, pr.POLL, rng.randrange(256)))
            gaps.append(size)
        elif r < 0.15:
            g = rng.randbytes(rng.randrange(0, 300))
            if rng.random() < 0.2:   # start bytes thick on the ground
                g = bytes(pr.START if rng.random() < 0.3 else b for b in g)
            add(g)
            garbage += len(g)
        elif r < 0.6:
            f = valid()
            add(f, f)
        else:
            orig = valid()
            f = bytearray(orig)
            m = rng.randrange(4)
            if m == 0:                       # bit flips
                for _ in range(rng.randrange(1, 4)):
                    f[rng.randrange(1, len(f))] ^= 1 << rng.randrange(8)
            elif m == 1:                     # truncated
                f = f[:rng.randrange(1, len(f))]
            elif m == 2:                     # duplicated start bytes: the frame survives
                f = bytearray([pr.START] * rng.randrange(1, 4)) + f
            else:                            # an oversize length
                f[3] = rng.randrange(pr.MAX_PAYLOAD + 1, 256)
            add(bytes(f), orig if m == 2 else b"")
    return b"".join(parts), intact, gaps


class _Model:
    """The fuzzed slave (a wheel at _FUZZ_ADDR, kp 1, ki 20, no limit, no watchdog) as
    docs/protocol.md describes it: what it answers to each good frame, and its counters."""

    def __init__(self):
        self.has_sp, self.sp_seq, self.armed, self.booted = False, 0, False, True
        self.seq = 0
        self.rejected = self.not_for_me = self.duplicates = self.dropped = 0
        self.sum, self.n = 0.0, 0
        self.snap = NO_SYNC
        self.queue = []
        self.queued = 0
        self.stats = dict.fromkeys(("latch", "status", "taken", "duplicate", "error", "config",
                                    "hello", "version", "reset_ack", "broadcast_reset"), 0)

    def flags(self):
        return (0 if self.has_sp else SAFE_NOSP) | (BOOT if self.booted else 0)

    def put(self, mtype, *values):
        frame = pr.encode(_FUZZ_ADDR, mtype, self.seq, pr.pack(mtype, *values))
        if self.queued + len(frame) > 256:   # the transmit queue of the C (whole frames)
            self.dropped += 1
            return
        self.queue.append(frame)
        self.queued += len(frame)
        self.seq = (self.seq + 1) % 256

    def error(self, code, detail):
        self.rejected += 1
        self.stats["error"] += 1
        self.put(pr.ERROR, code, detail)

    def latch(self, tick, count, parser_bad):
        bad = min(65535, sum(min(65535, v) for v in parser_bad + (self.rejected,)))
        self.snap = (tick, count, self.sum / self.n if self.n else 0.0, self.flags(),
                     self.sp_seq, bad, 0)
        self.sum, self.n, self.armed = 0.0, 0, False
        self.stats["latch"] += 1

    def reset(self):
        self.has_sp = self.booted = self.armed = False

    def frame(self, f, count, parser_bad):
        lengths = {t: struct.calcsize(pr.LAYOUTS[t]) for t in (
            pr.HELLO, pr.SYNC, pr.POLL, pr.SETPOINT, pr.RESET, pr.VERSION_READ, pr.CONFIG_READ)}
        if f.type in pr.DEVICE_TYPES:
            self.not_for_me += 1
        elif f.addr == pr.BROADCAST:
            if f.type == pr.SYNC and len(f.payload) == 4:
                self.latch(pr.unpack(pr.SYNC, f.payload)[0], count, parser_bad)
            elif f.type == pr.RESET and not f.payload:
                self.reset()
                self.stats["broadcast_reset"] += 1
            else:
                self.rejected += 1
        elif f.addr != _FUZZ_ADDR:
            self.not_for_me += 1
        elif f.type not in lengths:
            self.error(pr.ERR_TYPE, f.type)
        elif len(f.payload) != lengths[f.type]:
            self.error(pr.ERR_LENGTH, f.type)
        elif f.type == pr.HELLO:
            if f.payload[0] == 2:
                self.stats["hello"] += 1
                self.put(pr.HELLO_ACK, 2, pr.KIND_WHEEL)
            else:
                self.error(pr.ERR_VERSION, f.payload[0])
        elif f.type == pr.SYNC:
            self.latch(pr.unpack(pr.SYNC, f.payload)[0], count, parser_bad)
        elif f.type == pr.POLL:
            self.stats["status"] += 1
            self.put(pr.STATUS, *self.snap)
        elif f.type == pr.SETPOINT:
            if not all(map(math.isfinite, pr.unpack(pr.SETPOINT, f.payload))):
                self.error(pr.ERR_VALUE, pr.SETPOINT)
            elif self.armed and f.seq == self.sp_seq:
                self.duplicates += 1
                self.stats["duplicate"] += 1
                self.put(pr.ACK, f.seq, pr.ACK_DUPLICATE, self.flags())
            else:
                self.has_sp, self.sp_seq, self.armed = True, f.seq, True
                self.stats["taken"] += 1
                self.put(pr.ACK, f.seq, pr.ACK_TAKEN, self.flags())
        elif f.type == pr.RESET:
            self.reset()
            self.stats["reset_ack"] += 1
            self.put(pr.ACK, f.seq, pr.ACK_TAKEN, self.flags())
        elif f.type == pr.VERSION_READ:
            self.stats["version"] += 1
            self.put(pr.VERSION_REPLY, 2, pr.KIND_WHEEL, 2, 0, 0)
        else:                                 # CONFIG_READ
            item = f.payload[0]
            if item < 10:
                self.stats["config"] += 1
                self.put(pr.CONFIG, item, _FUZZ_CONFIG[item])
            else:
                self.error(pr.ERR_ITEM, item)

    def sent(self) -> bytes:
        """What the slave's tx returns now (and the queue emptied)."""
        out = b"".join(self.queue)
        self.queue, self.queued = [], 0
        return out

    def step(self, out: float):
        self.sum += out
        self.n += 1


def test_fuzzed_parser_against_the_python_parser(tmp_path, monkeypatch):
    """A fuzzed byte stream, in random chunks with random inter-byte timeouts between them,
    through the C slave and through omms.system.protocol.Parser (the same timeouts at the
    same points): the same frames, the same counters, and, chunk by chunk, exactly the
    answers docs/protocol.md asks for (_Model), to the byte."""
    rng = random.Random(2024)
    stream, intact, gaps = _fuzz_stream(rng)
    assert len(stream) > 250_000
    path = tmp_path / "stream.bin"
    path.write_bytes(stream)
    (tmp_path / "gaps.json").write_text(json.dumps(gaps))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(Path(fw.__file__).resolve().parents[2])] + sys.path))
    p = subprocess.run([sys.executable, "-c", _FUZZ_RUNNER, str(path), "7",
                        str(tmp_path / "gaps.json")], capture_output=True,
                       text=True, timeout=120, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    got = json.loads(p.stdout)
    c, ops = got["counters"], got["ops"]
    # The stream is what it says: the Python parser, in other chunks and with no timeout,
    # accepts every intact frame, in order, whatever garbage surrounds it.
    py = pr.Parser()
    frames = []
    i = 0
    while i < len(stream):
        n = rng.randrange(1, 500)
        frames += py.feed(stream[i:i + n])
        i += n
    # (But for the frames that chance makes: a frame cut short that the next bytes complete
    # with a matching CRC, 1 in 65536, takes those bytes, and the intact frame they start.)
    assert all(stream[at:at + len(f)] == f for at, f in intact)
    known = {f for _, f in intact}
    chance = [(stream.find(f.raw), len(f.raw)) for f in frames if f.raw not in known
              and f.raw[2] not in (pr.SYNC, pr.POLL)]     # (the frames after the cuts)
    assert len(chance) < 10
    raws, lost, j = [f.raw for f in frames], [], 0
    for at, f in intact:
        try:
            j = raws.index(f, j) + 1
        except ValueError:
            lost.append(at)
    print(f"\nfuzz stream: {len(chance)} frames of chance, {len(lost)} intact ones lost")
    assert len(lost) <= len(chance) and all(any(c < at < c + n for c, n in chance)
                                            for at in lost), (lost, chance)
    assert py.corrupted > 1000 and py.oversize > 1000
    # The Python parser fed the slave's chunks, with its timeouts; each frame stamped with
    # the parser's rejections at the moment it is found (the C latches bad_frames then).
    py2 = pr.Parser()
    stamps = []
    real_frame = pr.Frame

    def stamped(*a, **kw):
        stamps.append((py2.corrupted, py2.oversize, py2.timed_out))
        return real_frame(*a, **kw)

    per_op, prev, by_timeout = [], 0, 0
    with monkeypatch.context() as m:
        m.setattr(pr, "Frame", stamped)
        for end, timed_out, _, _ in ops:
            fs = py2.feed(stream[prev:end])
            if timed_out:
                more = py2.timeout()
                by_timeout += len(more)
                fs += more
            per_op.append(fs)
            prev = end
    assert len(stamps) == sum(map(len, per_op))
    assert c["bytes"] == py2.bytes == len(stream)
    assert c["corrupted"] == py2.corrupted and c["oversize"] == py2.oversize
    assert c["timed_out"] == py2.timed_out > 300
    assert c["frames_ok"] == len(stamps)
    # What the slave answered, chunk by chunk, against the document's slave.
    mdl = _Model()
    k = 0
    for (end, _, tx, out), fs in zip(ops, per_op):
        for f in fs:
            mdl.frame(f, end, stamps[k])
            k += 1
        assert bytes.fromhex(tx) == mdl.sent(), (end, fs)
        mdl.step(out)
    assert (c["rejected"], c["not_for_me"], c["duplicates"], c["tx_dropped"]) == (
        mdl.rejected, mdl.not_for_me, mdl.duplicates, mdl.dropped)
    assert c["bad_frames"] == min(65535, c["corrupted"] + c["oversize"] + c["timed_out"]
                                  + c["rejected"])
    assert c["ignored"] == 0                           # no watchdog: never safe
    # The stream exercises every rule (seed 2024, chunks and timeouts of seed 7).
    st = mdl.stats
    assert st["latch"] > 500 and st["status"] > 1000 and st["taken"] > 500
    assert st["duplicate"] > 100 and st["error"] > 500 and st["config"] > 100
    assert st["hello"] > 50 and st["version"] > 50 and st["reset_ack"] > 50
    assert st["broadcast_reset"] > 20
    assert by_timeout > 300                            # frames that only a timeout found
    assert mdl.dropped > 100                           # the POLL bursts overflow the queue
    print(f"\nfuzz: {len(ops)} chunks, {c['frames_ok']} frames, {c['timed_out']} timeouts "
          f"({by_timeout} frames found by them), {st}, {mdl.dropped} answers dropped")


# --------------------------------------------------------------------------- POSIX shell


def _read_frames(fd, parser, want, deadline):
    got = []
    while time.monotonic() < deadline:
        r, _, _ = select.select([fd], [], [], 0.05)
        if r:
            got += parser.feed(os.read(fd, 4096))
            hits = [f for f in got if want(f)]
            if hits:
                return hits[0]
    return None


def _shell(*args, stdin=False):
    """The bench shell on a new pseudo-terminal: (process, the master's fd, the pty's fd)."""
    exe = fw.posix_shell()
    master, slave_fd = os.openpty()
    tty.setraw(slave_fd)
    p = subprocess.Popen([str(exe), os.ttyname(slave_fd), *args]
                         + (["--counts-from-stdin"] if stdin else []),
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return p, master, slave_fd


def _close(p, *fds):
    if p.poll() is None:
        p.kill()
        p.wait()
    for fd in fds:
        if fd is not None:
            os.close(fd)


def _stopped(out: bytes, why: str) -> dict:
    """The counters of the shell's last line, ``stopped (why): name=value ...``."""
    text = out.decode()
    assert text.startswith(f"stopped ({why}): "), text
    return {k: int(v) for k, v in (kv.split("=") for kv in text.split(": ", 1)[1].split())}


class _Client:
    """The master's end of a pseudo-terminal: one request, its one answer."""

    def __init__(self, fd, addr):
        self.fd, self.addr, self.seq, self.parser = fd, addr, 0, pr.Parser()

    def send(self, addr, mtype, *values):
        self.seq = self.seq % 255 + 1
        os.write(self.fd, pr.encode(addr, mtype, self.seq, pr.pack(mtype, *values)))

    def ask(self, mtype, *values, timeout=2.0):
        self.send(self.addr, mtype, *values)
        f = _read_frames(self.fd, self.parser, lambda f: True, time.monotonic() + timeout)
        assert f is not None, f"no answer to {pr.NAMES[mtype]}"
        assert f.addr == self.addr and not self.parser.partial
        return f.type, pr.unpack(f.type, f.payload)


def test_posix_shell_speaks_version_2_on_a_pseudo_terminal():
    p, master, slave_fd = _shell("--address", "3", "--kind", "joint", "--counts-per-rad", "1000",
                                 "--watchdog", "0", "--duration", "10", stdin=True)
    try:
        assert p.stdout.readline() == b"ready\n"
        p.stdin.write(b"1234\n")
        p.stdin.flush()
        m = _Client(master, 3)
        # A broadcast HELLO is not answered, an addressed one is (the first answer that
        # comes is the addressed HELLO's: nothing came for the broadcast).
        m.send(pr.BROADCAST, pr.HELLO, 2)
        assert m.ask(pr.HELLO, 2) == (pr.HELLO_ACK, (2, 1))
        assert m.ask(pr.VERSION_READ) == (pr.VERSION_REPLY, (2, 1, 2, 0, 0))
        assert m.ask(pr.CONFIG_READ, 1) == (pr.CONFIG, (1, 1000.0))
        # SYNC latches the count the shell has (from standard input, once it has read it);
        # POLL reads it. Until a RESET every snapshot carries BOOT.
        st, tick = None, 0
        deadline = time.monotonic() + 5.0
        while st is None and time.monotonic() < deadline:
            tick += 1
            m.send(pr.BROADCAST, pr.SYNC, tick)
            kind, v = m.ask(pr.POLL)
            assert kind == pr.STATUS and v[0] == tick and v[3] == POWER_UP, v
            if v[1] == 1234:
                st = v
            else:
                time.sleep(0.01)
        assert st is not None
        assert m.ask(pr.RESET) == (pr.ACK, (m.seq, pr.ACK_TAKEN, SAFE_NOSP))
        assert m.ask(pr.SETPOINT, 0.5, 0.0, 0.0) == (pr.ACK, (m.seq, pr.ACK_TAKEN, 0))
        sp_seq = m.seq
        # Every sample between two SYNCs after the SETPOINT outputs 0.5 (kp = ki = 0): the
        # mean is 0.5, to the bit; the shell's servo ran in between.
        m.send(pr.BROADCAST, pr.SYNC, 500)
        time.sleep(0.02)
        m.send(pr.BROADCAST, pr.SYNC, 501)
        kind, v = m.ask(pr.POLL)
        assert kind == pr.STATUS and v == (501, 1234, 0.5, 0, sp_seq, 1, 0), v  # 1: the HELLO
        # Its own inter-byte timeout: a frame cut short, the line idle for more than
        # 0.5 ms, then a SYNC and a POLL: answered at once (without the timeout, the cut
        # frame would take them as its own bytes: test_inter_byte_timeout_...).
        cut = pr.encode(3, pr.SETPOINT, 200, pr.pack(pr.SETPOINT, 1.0, 2.0, 3.0))[:12]
        assert pr.START not in cut[1:]
        os.write(master, cut)
        time.sleep(0.05)
        m.send(pr.BROADCAST, pr.SYNC, 777)
        kind, v = m.ask(pr.POLL, timeout=0.5)
        assert kind == pr.STATUS and v[:2] == (777, 1234) and v[5] == 2   # + the cut frame
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=5)
        assert p.returncode == 0, err
        c = _stopped(out, "signal")
        assert (c["timed_out"], c["corrupted"], c["oversize"], c["rejected"]) == (1, 0, 0, 1)
        assert c["frames_ok"] == 2 * tick + 11 and c["tx_dropped"] == 0
    finally:
        _close(p, master, slave_fd)


def test_posix_shell_baud_rates_and_hang_up():
    # A rate termios has: set on the device (a pseudo-terminal takes it), t_ib 17.5 us.
    p, master, slave_fd = _shell("--address", "5", "--baud", "2000000", "--duration", "10")
    try:
        assert p.stdout.readline() == b"ready\n"
        m = _Client(master, 5)
        assert m.ask(pr.HELLO, 2) == (pr.HELLO_ACK, (2, 0))
        os.write(master, pr.encode(5, pr.SETPOINT, 9, bytes(24))[:9])
        time.sleep(0.01)
        m.send(pr.BROADCAST, pr.SYNC, 3)
        assert m.ask(pr.POLL)[1][:2] == (3, 0)
        # The other end hangs up: the shell stops, and says why.
        os.close(master)
        master = None
        out, err = p.communicate(timeout=5)
        assert p.returncode == 0, err
        c = _stopped(out, "hang-up")
        assert c["timed_out"] == 1 and c["frames_ok"] == 3
    finally:
        _close(p, master, slave_fd)
    # A rate it has not, and the simulator's address: usage errors, in one line each.
    exe = str(fw.posix_shell())
    for args, what in ((["--baud", "12345"], b"--baud"), (["--baud", "115200.5"], b"--baud"),
                       (["--baud", "1e30"], b"--baud"), (["--address", "254"], b"--address")):
        q = subprocess.run([exe, "/dev/null", *args], capture_output=True, timeout=10)
        assert q.returncode == 2 and what in q.stderr.splitlines()[0], (args, q.stderr)


# --------------------------------------------------------------------------- the build


def test_build_errors_are_one_clear_line(tmp_path, monkeypatch):
    monkeypatch.setenv("OMMS_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(ConfigError, match="no C compiler found") as e:
        fw.library()
    assert e.value.path == "firmware"
    monkeypatch.setenv("CC", "cc -Werror=no-such-warning-omms")
    with pytest.raises(ConfigError) as e:
        fw.library()
    assert e.value.path == "firmware" and "error" in str(e.value) and "\n" not in str(e.value)


def test_build_is_cached_by_a_hash_of_the_sources_and_compiler(monkeypatch):
    lib = fw.library()
    assert lib.name == "libomms_slave.so" and lib.parent.parent == fw.cache_dir()
    assert lib.parent == fw.build_dir() and fw.library() == lib
    monkeypatch.setenv("CC", "cc -DOMMS_OTHER=1")
    assert fw.build_dir() != lib.parent
    with pytest.raises(ConfigError, match="firmware.dt"):
        fw.CSlave(1, "wheel", 1000.0, 0.0)
    # Strict C99 with no implicit narrowing, and no fused multiply-adds (the model's bits).
    assert {"-std=c99", "-pedantic", "-Wconversion", "-Werror", "-ffp-contract=off"} <= set(
        fw.FLAGS)


def test_the_binding_mirrors_the_struct():
    lib = ctypes.CDLL(str(fw.library()))
    assert lib.omms_slave_size() == ctypes.sizeof(fw._Slave)
    assert lib.omms_slave_config_size() == ctypes.sizeof(fw._Config)
    # A field near the end of the struct read through the mirror: the transmit queue.
    s = fw.CSlave(0x03, "wheel", K_WHEEL, DT)
    s.rx(pr.encode(0x03, pr.POLL, 1))
    assert s.pending == pr.frame_bytes(pr.STATUS) and bytes(s._s.tx[:2]) == b"\x7e\x03"
