"""docs/protocol.md as a contract: a client written from the document alone
(tests/independent_client.py) against omms's C slave (omms_slave_posix), omms's hub of
pseudo-terminals, and omms's master (omms realtime --bus/--sensors).

omms is used here only to build and locate those programs; the client imports nothing of
omms. Every wait has a deadline of seconds (the host may not keep time to better than tens of
milliseconds); every process started is ended in a finally and checked to have ended.
"""

from __future__ import annotations

import binascii
import json
import math
import os
import queue
import random
import re
import signal
import struct
import subprocess
import sys
import threading
import time
import tty
from fractions import Fraction
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import independent_client as ic  # noqa: E402

DOC = Path(__file__).resolve().parents[1] / "docs" / "protocol.md"
TIMEOUT = 5.0  # s: the longest any single answer may take on this (slow, shared) host
IDLE = 0.2  # s: "more than the inter-byte timeout" (0.5 ms) by a wide margin

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="pseudo-terminals")


# ---------------------------------------------------------------------------------------
# processes


class Lines:
    """A process's stdout, line by line, with deadlines."""

    def __init__(self, stream):
        self.q: queue.Queue = queue.Queue()
        self.all = []
        self.t = threading.Thread(target=self._run, args=(stream,), daemon=True)
        self.t.start()

    def _run(self, stream):
        for line in stream:
            self.all.append(line.rstrip("\n"))
            self.q.put(line.rstrip("\n"))
        self.q.put(None)

    def get(self, timeout=30.0):
        try:
            return self.q.get(timeout=timeout)
        except queue.Empty:
            return None


def end_process(proc: subprocess.Popen, timeout=10.0):
    if proc.poll() is None:
        try:
            proc.send_signal(signal.SIGTERM)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout)


def raw_pty():
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)


@pytest.fixture(scope="session")
def firmware_exe():
    out = subprocess.run(
        [sys.executable, "-c", "from omms.system import firmware; print(firmware.posix_shell())"],
        capture_output=True, text=True, timeout=600, check=True)
    path = out.stdout.strip().splitlines()[-1]
    assert os.access(path, os.X_OK), path
    return path


class SlaveProc:
    """One omms_slave_posix on a device path, its stdin for the encoder count."""

    def __init__(self, exe, device, args, counts=False):
        cmd = [exe, device] + [str(a) for a in args]
        if counts:
            cmd.append("--counts-from-stdin")
        self.cmd = cmd
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, bufsize=1)
        self.out = Lines(self.proc.stdout)
        self.err = Lines(self.proc.stderr)
        line = self.out.get(30.0)
        if line != "ready":
            self.stop()
            raise RuntimeError(f"{cmd}: no 'ready' (got {line!r}; stderr {self.err.all!r})")

    def set_count(self, n: int):
        self.proc.stdin.write(f"{n}\n")
        self.proc.stdin.flush()

    def stop(self):
        end_process(self.proc)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and (self.out.t.is_alive() or self.err.t.is_alive()):
            time.sleep(0.01)
        for stream in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            try:
                stream.close()
            except (OSError, ValueError):
                pass
        return [l for l in self.out.all if l.startswith("stopped (")]


class Bench:
    """The master's side of one slave on a pseudo-terminal pair, strict: every frame that comes
    is looked at, in order."""

    def __init__(self, exe, args, addr=1, counts=False):
        self.addr = addr
        self.fd, self.slave_fd, self.path = raw_pty()
        self.log = []
        self.m = ic.Master(self.fd, reply_timeout=TIMEOUT, retries=0, log=self.log)
        self.slave = None
        try:
            self.slave = SlaveProc(exe, self.path, ["--address", addr] + list(args), counts)
        except BaseException:
            self.close()
            raise
        self.device_seqs = []
        self.tick = 0

    def close(self):
        stopped = []
        try:
            if self.slave is not None:
                stopped = self.slave.stop()
        finally:
            for fd in (self.fd, self.slave_fd):
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.stopped = stopped
        return stopped

    def ended(self):
        return self.slave is None or self.slave.proc.poll() is not None

    # -- strict exchanges -------------------------------------------------------------
    def frame(self, msg_type, payload=b"", addr=None, seq=None):
        return ic.encode_frame(self.addr if addr is None else addr, msg_type,
                               self.m.next_seq() if seq is None else seq, payload)

    def write(self, data: bytes):
        self.m.link.write(data)

    def set_count(self, n: int):
        self.slave.set_count(n)

    def next(self, timeout=TIMEOUT):
        f = self.m.link.recv(time.monotonic() + timeout)
        if f is not None:
            self.device_seqs.append(f.seq)
        return f

    def ask_raw(self, data: bytes, timeout=TIMEOUT):
        self.write(data)
        f = self.next(timeout)
        assert f is not None, f"no answer to {data.hex()}"
        assert f.addr == self.addr, f"answer from 0x{f.addr:02x}: {f}"
        return f

    def ask(self, msg_type, payload=b"", expect=None, **kw):
        f = self.ask_raw(self.frame(msg_type, payload, **kw))
        if expect is not None:
            assert f.type == expect, f"{ic.TYPE_NAMES.get(msg_type)} answered with {f}"
        return f

    def poll(self) -> ic.Status:
        return self.ask(ic.POLL, expect=ic.STATUS).fields()

    def sync(self, tick=None):
        if tick is None:
            self.tick += 1
            tick = self.tick
        self.write(self.frame(ic.SYNC, ic.encode_sync(tick), addr=ic.BROADCAST))
        return tick

    def snapshot(self, tick=None) -> ic.Status:
        t = self.sync(tick)
        st = self.poll()
        assert st.tick == t, st
        return st

    def setpoint(self, ff, rate=0.0, slope=0.0, expect_result=None):
        payload = ic.encode_setpoint(ff, rate, slope)
        data = self.frame(ic.SETPOINT, payload)
        f = self.ask_raw(data)
        assert f.type == ic.ACK, f"SETPOINT answered with {f}"
        ack = f.fields()
        assert ack.seq == data[4], (ack, data[4])
        if expect_result is not None:
            assert ack.result == expect_result, ack
        return ack, data

    def reset(self):
        data = self.frame(ic.RESET)
        f = self.ask_raw(data)
        assert f.type == ic.ACK, f"RESET answered with {f}"
        ack = f.fields()
        assert ack.seq == data[4] and ack.result == ic.TAKEN, ack
        return ack

    def silent(self, data: bytes):
        """Send frames that must not be answered, then a POLL: the first frame that comes must
        be the STATUS answering that POLL (a device's answers come in order)."""
        self.write(data)
        f = self.ask_raw(self.frame(ic.POLL))
        assert f.type == ic.STATUS, f"answered something that must not be answered: {f}"
        return f.fields()

    def wait_count(self, n, within=10.0):
        deadline = time.monotonic() + within
        while True:
            st = self.snapshot()
            if st.count == n or time.monotonic() > deadline:
                return st
            time.sleep(0.02)

    def wait_flags(self, mask, within=10.0, period=0.05):
        deadline = time.monotonic() + within
        while True:
            st = self.snapshot()
            if st.flags & mask == mask or time.monotonic() > deadline:
                return st
            time.sleep(period)

    def window_mean(self, settle=0.1, span=0.2) -> ic.Status:
        """The STATUS of a latch window that starts `settle` s after now and lasts `span` s:
        every sample in it comes after whatever was sent before the call."""
        time.sleep(settle)
        self.sync()
        time.sleep(span)
        return self.snapshot()


@pytest.fixture
def bench(firmware_exe):
    made = []

    def make(args, addr=1, counts=False):
        b = Bench(firmware_exe, args, addr, counts)
        made.append(b)
        return b

    try:
        yield make
    finally:
        for b in made:
            b.close()
        for b in made:
            assert b.ended(), b.slave.cmd
            assert b.stopped, f"{b.slave.cmd}: no 'stopped (' line"


# ---------------------------------------------------------------------------------------
# 1. the document's own numbers


def doc_text():
    return DOC.read_text(encoding="utf-8")


def doc_section(title):
    text = doc_text()
    m = re.search(r"^## " + re.escape(title) + r"\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert m, f"docs/protocol.md has no section '## {title}'"
    return m.group(1)


def num(s):
    return Fraction(s.replace(",", ""))


def close_to_stated(exact: Fraction, stated: str) -> bool:
    """`stated` is `exact` rounded to the digits it shows (half a unit of its last digit)."""
    s = stated.replace(",", "")
    decimals = len(s.split(".")[1]) if "." in s else 0
    return abs(exact - Fraction(s)) <= Fraction(1, 2 * 10 ** decimals)


def test_crc_check_value_and_definition():
    assert ic.crc16(b"123456789") == 0x29B1
    m = re.search(r"CRC of the ASCII bytes `123456789` is `0x([0-9A-Fa-f]{4})`", doc_text())
    assert m and int(m.group(1), 16) == ic.crc16(b"123456789")
    # an independent implementation of the same CRC (the standard library's CRC-CCITT with
    # the document's initial value), on random data
    rng = random.Random(1)
    for n in range(0, 64):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert ic.crc16(data) == binascii.crc_hqx(data, 0xFFFF)


def test_frame_layout():
    f = ic.encode_frame(0x04, ic.SETPOINT, 0x7E, ic.encode_setpoint(1.0, -2.0, 0.5))
    assert len(f) == 7 + 24
    assert f[0] == 0x7E and f[1] == 0x04 and f[2] == 0x10 and f[3] == 24 and f[4] == 0x7E
    assert f[5:29] == struct.pack("<ddd", 1.0, -2.0, 0.5)
    crc = ic.crc16(f[1:29])
    assert f[29] == crc >> 8 and f[30] == crc & 0xFF  # high byte first
    # the payload sizes the message table states
    assert ic.PAYLOAD_LENGTH[ic.STATUS] == 22
    assert ic.PAYLOAD_LENGTH[ic.SETPOINT] == 24
    assert ic.PAYLOAD_LENGTH[ic.SENSOR_REPORT] == 15
    for t, n in ic.PAYLOAD_LENGTH.items():
        assert len(ic.encode_frame(1, t, 1, bytes(n))) == 7 + n
    with pytest.raises(ValueError):
        ic.encode_frame(1, 1, 1, bytes(33))
    # the table's rows: every type it lists has a format here, and no other; its payload
    # column's fields add up to the length here, and to the "(N bytes)" it states
    rows = re.findall(r"^\| `0x([0-9A-F]{2})` \| ([A-Z_]+) \| [^|]* \| ([^|]*) \|",
                      doc_section("Messages"), re.M)
    assert {int(h, 16): n for h, n, _ in rows} == ic.TYPE_NAMES
    for h, name, payload in rows:
        fields = re.findall(r"`([ui])(8|16|32|64) [a-z_0-9]+`|`f64 [a-z_0-9]+`", payload)
        size = sum(int(bits) // 8 if kind else 8 for kind, bits in fields)
        if payload.strip() == "none":
            size = 0
        else:
            assert fields, (name, payload)
        assert size == ic.PAYLOAD_LENGTH[int(h, 16)], (name, payload, size)
        stated = re.search(r"\((\d+) bytes\)", payload)
        if stated:
            assert int(stated.group(1)) == size, (name, payload)
    # the receiver takes its own frames back, byte by byte
    rx = ic.Receiver()
    for i, b in enumerate(f + f):
        rx.feed(bytes([b]), float(i))
    assert [x.raw() for x in rx.frames] == [f, f] and rx.errors() == 0


def test_master_numbers_its_frames_from_1():  # "Sequence numbers"
    m = ic.Master(-1)
    seqs = [m.next_seq() for _ in range(600)]
    assert seqs[:3] == [1, 2, 3] and seqs[254] == 255 and seqs[255] == 1
    assert 0 not in seqs


def test_receiver_rules_of_the_document():
    poll = ic.encode_frame(1, ic.POLL, 9)
    sync = ic.encode_frame(0xFF, ic.SYNC, 10, ic.encode_sync(3))
    # 4: a start byte inside a rejected frame (corrupted): the real frame is found
    rx = ic.Receiver()
    rx.feed(b"\x7e" + poll + sync, 0.0)
    assert [f.raw() for f in rx.frames] == [poll, sync] and rx.corrupted == 1
    # 2: oversize at the header
    rx = ic.Receiver()
    rx.feed(b"\x7e\x01\x05\x21" + poll, 0.0)
    assert [f.raw() for f in rx.frames] == [poll] and rx.oversize == 1
    # 5: a part held when the line goes idle is timed out; a whole frame inside it is taken
    rx = ic.Receiver(timeout=0.5e-3)
    rx.feed(b"\x7e" + poll, 0.0)
    assert not rx.frames
    rx.expire(0.4e-3)
    assert not rx.frames
    rx.expire(0.6e-3)
    assert [f.raw() for f in rx.frames] == [poll] and rx.timed_out == 1 and not rx.holding
    # 5: a truncated frame then, after the timeout, a SYNC
    rx = ic.Receiver()
    rx.feed(ic.encode_frame(1, ic.SETPOINT, 3, ic.encode_setpoint(1, 1, 1))[:12], 0.0)
    rx.expire(1.0)
    rx.feed(sync, 1.1)
    assert [f.raw() for f in rx.frames] == [sync] and rx.timed_out == 1
    # garbage of every kind never fails it
    rng = random.Random(2)
    rx = ic.Receiver()
    for i in range(2000):
        rx.feed(bytes(rng.randrange(256) for _ in range(rng.randrange(40))), i * 1e-3)
        if rng.random() < 0.1:
            rx.expire(i * 1e-3 + 1)
    rx.expire(1e9)
    assert not rx.holding


def test_budget_bytes_per_tick_from_the_message_table():
    text = " ".join(doc_section("Budget").split())
    m = re.search(r"SYNC (\d+) bytes, six POLL of (\d+) and STATUS of (\d+), six SETPOINT of "
                  r"(\d+) and ACK of (\d+): \*\*([\d,]+) bytes\*\*, ([\d,]+) bits at 8N1", text)
    assert m, "the Budget's sentence on a tick's bytes changed"
    sync, poll, status, setpoint, ack, total, bits = (int(num(g)) for g in m.groups())
    assert sync == ic.frame_size(ic.SYNC) == 11
    assert poll == ic.frame_size(ic.POLL) == 7
    assert status == ic.frame_size(ic.STATUS) == 29
    assert setpoint == ic.frame_size(ic.SETPOINT) == 31
    assert ack == ic.frame_size(ic.ACK) == 10
    mine = ic.frame_size(ic.SYNC) + 6 * (ic.frame_size(ic.POLL) + ic.frame_size(ic.STATUS)
                                         + ic.frame_size(ic.SETPOINT) + ic.frame_size(ic.ACK))
    assert total == mine == 473
    assert bits == 10 * mine  # 8N1: 10 bits a byte
    m = re.search(r"On the sensor link: SYNC (\d+), SENSOR_REQUEST (\d+), SENSOR_REPORT (\d+): "
                  r"(\d+) bytes", text)
    assert m, "the Budget's sentence on the sensor link changed"
    s_sync, s_req, s_rep, s_total = (int(g) for g in m.groups())
    assert (s_sync, s_req, s_rep) == (ic.frame_size(ic.SYNC), ic.frame_size(ic.SENSOR_REQUEST),
                                      ic.frame_size(ic.SENSOR_REPORT))
    assert s_total == s_sync + s_req + s_rep == 41


def budget_rows():
    """The Budget table's rows as {column header: cell}, by its header row."""
    lines = [l for l in doc_section("Budget").splitlines() if l.startswith("|")]
    assert lines and lines[0].startswith("| bus baud"), "the Budget table changed"
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = []
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows.append(pytest.param(dict(zip(header, cells)), id=cells[0]))
    return rows


def column(row, words):
    for k, v in row.items():
        if words in k:
            return v
    return None


def ms_value(cell):
    m = re.fullmatch(r"([\d.]+) ms", cell)
    assert m, cell
    return m.group(1)


@pytest.mark.parametrize("row", budget_rows())
def test_budget_table(row):
    b = num(row["bus baud"])
    char = Fraction(10) / b  # s per byte, 8N1
    tick_bytes = ic.frame_size(ic.SYNC) + 6 * (ic.frame_size(ic.POLL) + ic.frame_size(ic.STATUS)
                                               + ic.frame_size(ic.SETPOINT) + ic.frame_size(ic.ACK))
    turnaround = Fraction(50, 10 ** 6) + 2 * char  # "at most 50 us plus two character times"
    t_line = tick_bytes * char
    t_all = t_line + 12 * turnaround
    # polling: SYNC, then six POLL + turnaround + STATUS
    polled = (ic.frame_size(ic.SYNC) + 6 * (ic.frame_size(ic.POLL) + ic.frame_size(ic.STATUS))
              ) * char + 6 * turnaround
    ms = Fraction(1000)
    problems = []
    cell = column(row, "on the line")
    assert cell is not None, row
    if not close_to_stated(t_line * ms, ms_value(cell)):
        problems.append(f"bytes on the line: {float(t_line * ms):.4f} ms, stated {cell}")
    cell = column(row, "turnarounds")
    assert cell is not None, row
    if not close_to_stated(t_all * ms, ms_value(cell)):
        problems.append(f"with the 12 turnarounds: {float(t_all * ms):.4f} ms "
                        f"(= {float(t_line * ms):.4f} + 12 x {float(turnaround * 10**6):.2f} us), "
                        f"stated {cell}")
    cell = column(row, "polling ends")
    if cell is not None and not close_to_stated(polled * ms, ms_value(cell)):
        problems.append(f"polling ends {float(polled * ms):.4f} ms after the tick, stated {cell}")
    # fits: polling within the reply window (half of 10 ms), set-points within 0.9 of it
    fits = column(row, "fits")
    assert fits is not None, row
    fit = polled <= Fraction(5, 1000) and t_all <= Fraction(9, 1000)
    if fit != fits.startswith("yes"):
        problems.append(f"fits: {fit}, stated {fits!r}")
    m = re.search(r"set-points ([\d.]+)-([\d.]+) ms after the tick", fits)
    if m:  # the first SETPOINT's last byte to the last ACK's
        first = polled + ic.frame_size(ic.SETPOINT) * char
        if not (close_to_stated(first * ms, m.group(1))
                and close_to_stated(t_all * ms, m.group(2))):
            problems.append(f"set-points {float(first * ms):.3f}-{float(t_all * ms):.3f} ms "
                            f"after the tick, stated {m.group(1)}-{m.group(2)}")
    assert not problems, f"Budget row {row['bus baud']} baud: " + "; ".join(problems)


def test_inter_byte_timeout_numbers():
    text = " ".join(doc_section("Framing").split())
    m = re.search(r"35 bits: ([\d.]+) us at 2,000,000 baud, ([\d.]+) us at 115,200\), and "
                  r"([\d.]+) ms on a link without a baud rate", text)
    assert m, "the sentence on t_ib changed"
    assert close_to_stated(Fraction(35, 2_000_000) * 10 ** 6, m.group(1))
    assert close_to_stated(Fraction(35, 115_200) * 10 ** 6, m.group(2))
    assert Fraction(m.group(3)) / 1000 == Fraction(ic.t_ib(None)).limit_denominator(10 ** 6)
    assert ic.t_ib(2_000_000) == 35 / 2_000_000


# ---------------------------------------------------------------------------------------
# 2. one omms_slave_posix


WHEEL_CONFIG = {"kind": "wheel", "counts-per-rad": 1234.5, "dt": 0.002, "kp": 0.75,
                "ki": 3.25, "limit": 24.0, "watchdog": 0.08, "ramp": 1}
JOINT_CONFIG = {"kind": "joint", "counts-per-rad": 45836.62, "dt": 0.001, "kp": 20.0,
                "ki": 100.0, "gain": 0.0123, "limit": 3.5, "watchdog": 0.05, "ramp": 0}


def cli(config):
    out = []
    for k, v in config.items():
        out += [f"--{k}", str(v)]
    return out


@pytest.mark.parametrize("config, addr", [(WHEEL_CONFIG, 2), (JOINT_CONFIG, 5)],
                         ids=["wheel", "joint"])
def test_slave_hello_version_config(bench, config, addr):
    b = bench(cli(config), addr=addr)
    kind = {"wheel": ic.KIND_WHEEL, "joint": ic.KIND_JOINT}[config["kind"]]
    bad = b.snapshot().bad_frames
    f = b.ask(ic.HELLO, ic.encode_hello(2), expect=ic.HELLO_ACK)
    assert f.fields() == (2, kind)
    for other in (1, 3, 0, 255):
        f = b.ask(ic.HELLO, ic.encode_hello(other), expect=ic.ERROR)
        assert f.fields() == ic.Error(ic.E_VERSION, other)
    f = b.ask(ic.VERSION_READ, expect=ic.VERSION)
    assert f.fields() == ic.Version(2, kind, 2, 0, 0)  # "omms's C slave: 2.0.0"
    expected = {
        0: float(kind),
        1: float(config["counts-per-rad"]),
        2: float(config["dt"]),
        3: float(config["kp"]),
        4: float(config["ki"]),
        5: float(config.get("gain", 1.0)) if kind == ic.KIND_JOINT else 1.0,
        6: float(config["limit"]),
        7: float(config["watchdog"]),
        8: float(config["ramp"]),
        9: 1.0,
    }
    got = {}
    for item in range(10):
        f = b.ask(ic.CONFIG_READ, ic.encode_config_read(item), expect=ic.CONFIG)
        got_item, value = f.fields()
        assert got_item == item
        got[item] = value
    assert got == expected
    for item in (10, 11, 99, 255):
        f = b.ask(ic.CONFIG_READ, ic.encode_config_read(item), expect=ic.ERROR)
        assert f.fields() == ic.Error(ic.E_ITEM, item)
    # "Every ERROR a device sends answers one rejected frame": 4 HELLO, 4 CONFIG_READ
    assert b.snapshot().bad_frames - bad == 8


def test_slave_snapshots_poll_and_sync(bench):
    b = bench(["--kind", "joint", "--watchdog", 0], addr=4, counts=True)
    b.set_count(777)  # whenever it is read: before the first SYNC the count is 0
    time.sleep(IDLE)
    st = b.poll()
    assert (st.tick, st.count) == (ic.NO_TICK, 0), st
    assert (st.setpoint_seq, st.bad_frames, st.watchdog_trips) == (0, 0, 0), st
    st = b.snapshot(41)
    assert st.flags == ic.BOOT | ic.SAFE | ic.NO_SETPOINT, st  # "At power-up"
    assert st.mean_output == 0.0
    st = b.wait_count(777)
    assert st.count == 777, st
    for n in (-123456, 2 ** 31 - 1, -2 ** 31, 0, 5):
        b.set_count(n)
        st = b.wait_count(n)
        assert st.count == n, (n, st)
    # a POLL without a new SYNC: the same snapshot again, whatever the encoder does since
    st = b.snapshot(0xFFFFFFFE)
    b.set_count(99)
    time.sleep(IDLE)
    assert b.poll() == st
    assert b.poll() == st
    # the count wraps as a 32-bit two's complement counter: the master follows it across
    assert ic.count_delta(-2 ** 31, 2 ** 31 - 1) == 1
    assert ic.count_delta(2 ** 31 - 1, -2 ** 31) == -1
    assert ic.count_delta(-123456, 777) == -124233
    # ticks are any u32: 0 after 2^32 - 2, and so on
    for t in (0, 1, 0x80000000, 0xFFFFFFFE):
        assert b.snapshot(t).tick == t


def test_slave_setpoint_ack_duplicate_and_value(bench):
    b = bench(["--kind", "wheel", "--kp", 0, "--ki", 0, "--watchdog", 0])
    ack = b.reset()
    assert ack.flags & (ic.SAFE | ic.NO_SETPOINT | ic.BOOT) == ic.SAFE | ic.NO_SETPOINT, ack
    ack, data = b.setpoint(1.0, 2.0, 0.0, expect_result=ic.TAKEN)
    seq = data[4]
    assert not ack.flags & (ic.NO_SETPOINT | ic.WATCHDOG), ack
    # the same frame again, no SYNC between: DUPLICATE
    f = b.ask_raw(data)
    assert f.type == ic.ACK and f.fields().seq == seq and f.fields().result == ic.DUPLICATE, f
    f = b.ask_raw(data)
    assert f.type == ic.ACK and f.fields().result == ic.DUPLICATE, f
    st = b.snapshot()
    assert st.setpoint_seq == seq, st
    # after a SYNC the same seq is taken again
    f = b.ask_raw(data)
    assert f.type == ic.ACK and f.fields() .seq == seq and f.fields().result == ic.TAKEN, f
    # a SETPOINT of another seq is taken; STATUS's setpoint_seq is the one latched at the SYNC
    ack2, data2 = b.setpoint(0.5, expect_result=ic.TAKEN)
    assert b.poll().setpoint_seq == seq
    st = b.snapshot()
    assert st.setpoint_seq == data2[4]
    bad = st.bad_frames
    # after a RESET (no SYNC since) the same seq is taken: no set-point is in force
    ack3, data3 = b.setpoint(0.75, expect_result=ic.TAKEN)
    b.reset()
    f = b.ask_raw(data3)
    assert f.type == ic.ACK and f.fields().seq == data3[4] and f.fields().result == ic.TAKEN, f
    f = b.ask_raw(data3)
    assert f.type == ic.ACK and f.fields().result == ic.DUPLICATE, f
    ack2, data2 = b.setpoint(0.5, expect_result=ic.TAKEN)
    # non-finite values: ERROR VALUE (detail: the type), not taken, counted as rejected
    for values in ((math.nan, 0, 0), (0, math.inf, 0), (0, 0, -math.inf), (math.inf, 0, 0),
                   (0, math.nan, 0), (0, 0, math.nan)):
        f = b.ask(ic.SETPOINT, ic.encode_setpoint(*values), expect=ic.ERROR)
        assert f.fields() == ic.Error(ic.E_VALUE, ic.SETPOINT), (values, f)
    st = b.window_mean()
    assert st.setpoint_seq == data2[4], st
    assert st.mean_output == 0.5, st  # the last valid set-point still acts (kp = ki = 0)
    assert st.bad_frames - bad == 6, st


def test_slave_broadcasts_are_never_answered(bench):
    b = bench(["--kind", "wheel", "--kp", 0, "--ki", 0, "--watchdog", 0], addr=3)
    base = b.snapshot().bad_frames
    B = ic.BROADCAST
    rejected = [  # broadcast types other than SYNC and RESET: rejected, counted, unanswered
        b.frame(ic.HELLO, ic.encode_hello(2), addr=B),
        b.frame(ic.HELLO, ic.encode_hello(1), addr=B),
        b.frame(ic.VERSION_READ, addr=B),
        b.frame(ic.CONFIG_READ, ic.encode_config_read(1), addr=B),
        b.frame(ic.CONFIG_READ, ic.encode_config_read(77), addr=B),
        b.frame(ic.POLL, addr=B),
        b.frame(ic.POLL, b"\x00", addr=B),
        b.frame(ic.SETPOINT, ic.encode_setpoint(1, 0, 0), addr=B),
        b.frame(ic.SETPOINT, ic.encode_setpoint(math.nan, 0, 0), addr=B),
        b.frame(ic.SENSOR_REQUEST, ic.encode_sensor_request(0), addr=B),
        b.frame(0x55, b"abc", addr=B),
    ]
    for data in rejected:
        b.silent(data)
    ignored = [  # not for it: other addresses, device-to-master types: not counted either
        b.frame(ic.POLL, addr=0x02),
        b.frame(ic.HELLO, ic.encode_hello(2), addr=0x10),
        b.frame(ic.SETPOINT, ic.encode_setpoint(1, 0, 0), addr=0x00),
        b.frame(ic.POLL, addr=ic.SIMULATOR),
        b.frame(ic.STATUS, ic.encode_status(1, 2, 3.0, 0, 0, 0, 0), addr=3),
        b.frame(ic.ACK, ic.encode_ack(1, 0, 0), addr=3),
        b.frame(ic.ERROR, ic.encode_error(3, 5), addr=B),
        b.frame(ic.HELLO_ACK, ic.encode_hello_ack(2, 0), addr=3),
        b.frame(ic.VERSION, ic.encode_version(2, 0, 2, 0, 0), addr=3),
        b.frame(ic.CONFIG, ic.encode_config(1, 2.0), addr=3),
    ]
    for data in ignored:
        b.silent(data)
    st = b.snapshot()
    assert st.bad_frames - base == len(rejected), (st, base, len(rejected))
    # a broadcast SYNC is taken (latched), unanswered
    st = b.silent(b.frame(ic.SYNC, ic.encode_sync(1234), addr=B))
    assert st.tick == 1234
    # a SYNC addressed to this device latches it alone, unanswered; to another: not for it
    st = b.silent(b.frame(ic.SYNC, ic.encode_sync(4321), addr=3))
    assert st.tick == 4321
    st = b.silent(b.frame(ic.SYNC, ic.encode_sync(999), addr=2))
    assert st.tick == 4321
    # a broadcast RESET is taken, unanswered: it clears BOOT and the set-point
    b.reset()
    b.setpoint(1.5, expect_result=ic.TAKEN)
    b.silent(b.frame(ic.RESET, addr=B))
    st = b.window_mean()
    assert st.flags == ic.SAFE | ic.NO_SETPOINT and st.mean_output == 0.0, st
    assert st.bad_frames - base == len(rejected), st


def test_slave_receiver_rules(bench):
    b = bench(["--kind", "wheel", "--watchdog", 0], addr=1)
    bad = b.snapshot().bad_frames

    def delta():
        nonlocal bad
        st = b.snapshot()
        d, bad = st.bad_frames - bad, st.bad_frames
        return d

    # a truncated frame, then after more than t_ib a SYNC + POLL: answered
    setpoint = b.frame(ic.SETPOINT, ic.encode_setpoint(1.0, 0.0, 0.0))
    assert 0x7E not in setpoint[1:12]
    b.write(setpoint[:12])
    time.sleep(IDLE)
    t = b.tick = b.tick + 1
    b.write(b.frame(ic.SYNC, ic.encode_sync(t), addr=ic.BROADCAST) + b.frame(ic.POLL))
    f = b.next()
    assert f is not None and f.type == ic.STATUS and f.fields().tick == t, f
    assert delta() == 1  # timed out
    # the same with no pause: the SYNC and the POLL are held behind the cut frame (18 bytes
    # of the 19 it lacks) until the inter-byte timeout; then they are found and answered
    setpoint = b.frame(ic.SETPOINT, ic.encode_setpoint(1.0, 0.0, 0.0))
    assert 0x7E not in setpoint[1:12]
    t = b.tick = b.tick + 1
    b.write(setpoint[:12] + b.frame(ic.SYNC, ic.encode_sync(t), addr=ic.BROADCAST)
            + b.frame(ic.POLL))
    f = b.next()
    assert f is not None and f.type == ic.STATUS and f.fields().tick == t, f
    assert delta() == 1  # timed out
    # a frame whose halves come more than t_ib apart: timed out, never answered
    poll = b.frame(ic.POLL)
    assert 0x7E not in poll[1:]
    b.write(poll[:3])
    time.sleep(IDLE)
    b.silent(poll[3:])
    assert delta() == 1
    # the start of a frame inside a rejected one is found (rule 4)
    f = b.ask_raw(b"\x7e" + b.frame(ic.POLL))
    assert f.type == ic.STATUS, f
    assert delta() == 1
    f = b.ask_raw(b"\x7e\x01\x05\x21" + b.frame(ic.POLL))  # oversize header
    assert f.type == ic.STATUS, f
    assert delta() == 1
    # a corrupted frame: not answered, counted
    data = bytearray(b.frame(ic.POLL))
    data[-1] ^= 0x01
    b.silent(bytes(data))
    data = bytearray(b.frame(ic.SETPOINT, ic.encode_setpoint(1, 2, 3)))
    data[10] ^= 0x40
    b.silent(bytes(data))
    assert delta() == 2
    # a known type of the wrong length, an unknown type, a type the slave does not serve
    f = b.ask(ic.POLL, b"\x00", expect=ic.ERROR)
    assert f.fields() == ic.Error(ic.E_LENGTH, ic.POLL)
    f = b.ask(ic.SETPOINT, bytes(23), expect=ic.ERROR)
    assert f.fields() == ic.Error(ic.E_LENGTH, ic.SETPOINT)
    f = b.ask(ic.HELLO, b"", expect=ic.ERROR)
    assert f.fields() == ic.Error(ic.E_LENGTH, ic.HELLO)
    f = b.ask(0x55, b"", expect=ic.ERROR)
    assert f.fields() == ic.Error(ic.E_TYPE, 0x55)
    f = b.ask(ic.SENSOR_REQUEST, ic.encode_sensor_request(0), expect=ic.ERROR)
    assert f.fields() == ic.Error(ic.E_TYPE, ic.SENSOR_REQUEST)
    assert delta() == 5
    # garbage of every kind: the slave still answers, and nothing made it fail
    rng = random.Random(3)
    for _ in range(20):
        b.write(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200))))
    time.sleep(IDLE)
    deadline = time.monotonic() + TIMEOUT
    t = b.tick = b.tick + 100
    b.write(b.frame(ic.SYNC, ic.encode_sync(t), addr=ic.BROADCAST) + b.frame(ic.POLL))
    while True:  # (a valid frame inside random bytes is possible; its answer is not a STATUS)
        f = b.next(max(0.01, deadline - time.monotonic()))
        assert f is not None, "no STATUS after garbage"
        if f.type == ic.STATUS and f.fields().tick == t:
            break
    assert b.slave.proc.poll() is None


def test_slave_answers_numbered_from_0(bench):
    b = bench(["--kind", "wheel"], addr=6)
    for i in range(300):
        if i % 3 == 0:
            b.ask(ic.POLL, expect=ic.STATUS)
        elif i % 3 == 1:
            b.ask(ic.HELLO, ic.encode_hello(7), expect=ic.ERROR)
        else:
            b.ask(ic.CONFIG_READ, ic.encode_config_read(i % 12),
                  expect=ic.CONFIG if i % 12 < 10 else ic.ERROR)
    assert b.device_seqs == [i % 256 for i in range(300)]


def test_slave_watchdog_and_reset(bench):
    b = bench(["--kind", "wheel", "--kp", 0, "--ki", 0, "--watchdog", 0.05])
    # the watchdog does not run before the first SETPOINT
    time.sleep(0.3)
    st = b.snapshot()
    assert st.flags == ic.BOOT | ic.SAFE | ic.NO_SETPOINT and st.watchdog_trips == 0, st
    b.reset()
    ack, data = b.setpoint(2.0, expect_result=ic.TAKEN)
    taken_seq = data[4]
    # no more set-points: the watchdog trips
    st = b.wait_flags(ic.WATCHDOG)
    assert st.flags == ic.WATCHDOG | ic.SAFE, st
    assert st.watchdog_trips == 1, st
    st = b.window_mean()
    assert st.mean_output == 0.0 and st.flags == ic.WATCHDOG | ic.SAFE, st  # held zeros
    ack, data = b.setpoint(1.0, expect_result=ic.RESULT_SAFE)
    assert ack.flags & (ic.WATCHDOG | ic.SAFE) == ic.WATCHDOG | ic.SAFE, ack
    st = b.snapshot()
    assert st.setpoint_seq == taken_seq, st  # ignored, not taken
    # RESET: out of the safe state, no set-point yet
    ack = b.reset()
    assert ack.flags == ic.SAFE | ic.NO_SETPOINT, ack
    st = b.snapshot()
    assert st.flags == ic.SAFE | ic.NO_SETPOINT and st.watchdog_trips == 1, st
    assert st.setpoint_seq == taken_seq, st  # survives RESET
    # the watchdog does not run after RESET (no set-point): no trip however long
    time.sleep(0.3)
    st = b.snapshot()
    assert st.flags == ic.SAFE | ic.NO_SETPOINT and st.watchdog_trips == 1, st
    ack, data = b.setpoint(1.0, expect_result=ic.TAKEN)
    assert not ack.flags & (ic.WATCHDOG | ic.SAFE | ic.NO_SETPOINT), ack
    st = b.wait_flags(ic.WATCHDOG)  # and trips again when they stop
    assert st.flags == ic.WATCHDOG | ic.SAFE and st.watchdog_trips == 2, st


def test_slave_duplicates_do_not_restart_the_watchdog(bench):
    b = bench(["--kind", "wheel", "--kp", 0, "--ki", 0, "--watchdog", 0.3])
    b.reset()
    ack, data = b.setpoint(1.0, expect_result=ic.TAKEN)
    deadline = time.monotonic() + 10.0
    results = []
    while time.monotonic() < deadline:
        f = b.ask_raw(data)
        assert f.type == ic.ACK and f.fields().seq == data[4], f
        results.append(f.fields().result)
        if f.fields().result == ic.RESULT_SAFE:
            break
        time.sleep(0.02)
    assert results[-1] == ic.RESULT_SAFE, "resends of a set-point kept the watchdog from tripping"
    assert set(results[:-1]) <= {ic.DUPLICATE}, results


@pytest.mark.parametrize("limit", [0.0, 1.0])
def test_slave_wheel_passes_the_feedforward_through(bench, limit):
    b = bench(["--kind", "wheel", "--kp", 0, "--ki", 0, "--limit", limit, "--watchdog", 0,
               "--ramp", 1])
    b.reset()
    st = b.window_mean()
    assert st.mean_output == 0.0 and st.flags == ic.SAFE | ic.NO_SETPOINT, st
    for ff, rate, slope in ((1.5, 3.0, 40.0), (-2.5, -1.0, 0.0), (0.5, 0.0, -7.0)):
        b.setpoint(ff, rate, slope, expect_result=ic.TAKEN)
        st = b.window_mean()
        clipped = limit > 0 and abs(ff) > limit
        expected = math.copysign(limit, ff) if clipped else ff
        assert st.mean_output == expected, (ff, st)
        assert st.flags == (ic.CLIPPED if clipped else 0), (ff, st)
    b.setpoint(0.1, expect_result=ic.TAKEN)
    assert b.window_mean().mean_output == pytest.approx(0.1, rel=1e-12, abs=0)


def test_slave_joint_servo_law_proportional(bench):
    # e = rate + slope * s - measured rate; without ramp s = 0; still encoder: measured 0
    kp, gain = 2.0, 0.5
    b = bench(["--kind", "joint", "--kp", kp, "--ki", 0, "--gain", gain, "--limit", 0,
               "--watchdog", 0, "--ramp", 0], addr=4)
    b.reset()
    for ff, rate, slope in ((0.25, 0.5, 1e6), (-0.125, -3.0, -5.0)):
        b.setpoint(ff, rate, slope, expect_result=ic.TAKEN)
        st = b.window_mean()
        assert st.mean_output == ff + gain * (kp * rate + 0.0 * 0.0), (ff, rate, st)
        assert st.flags == 0, st


def test_slave_joint_servo_law_ramp_and_limit(bench):
    kp, gain, limit = 2.0, 0.5, 2.0
    b = bench(["--kind", "joint", "--kp", kp, "--ki", 0, "--gain", gain, "--limit", limit,
               "--watchdog", 0, "--ramp", 1], addr=5)
    b.reset()
    # k = 0: e = 0.5 (output 0.75); from k = 1 on, e >= 0.5 + 1e6 * 1e-3: clipped at the limit
    for slope, expected in ((1e6, limit), (-1e6, -limit)):
        b.setpoint(0.25, 0.5, slope, expect_result=ic.TAKEN)
        st = b.window_mean()
        assert st.mean_output == expected and st.flags == ic.CLIPPED, (slope, st)
    b.setpoint(0.25, 0.5, 0.0, expect_result=ic.TAKEN)  # no slope: 0.25 + 0.5 * 2 * 0.5
    st = b.window_mean()
    assert st.mean_output == 0.75 and st.flags == 0, st


def test_slave_joint_servo_law_integral(bench):
    # one encoder step of n counts: the rate estimate is n / cpr / dt at that one sample,
    # the integral I = e dt after it, and then the output is ff + gain * (kp * 0 + ki * I)
    kp, ki, gain, cpr, dt = 2.0, 50.0, 0.5, 1000.0, 0.001
    b = bench(["--kind", "joint", "--kp", kp, "--ki", ki, "--gain", gain, "--limit", 0,
               "--watchdog", 0, "--ramp", 0, "--counts-per-rad", cpr, "--dt", dt],
              addr=6, counts=True)
    b.reset()
    ff = 0.25
    b.setpoint(ff, 0.0, 0.0, expect_result=ic.TAKEN)
    st = b.window_mean()
    assert st.mean_output == ff, st  # e = 0, I = 0
    n = 40
    b.set_count(n)
    assert b.wait_count(n).count == n
    st = b.window_mean(settle=0.3)
    measured = (n / cpr - 0 / cpr) / dt
    e = 0.0 + 0.0 * 0.0 - measured
    integral = 0.0 + e * dt
    expected = ff + gain * (kp * 0.0 + ki * integral)
    assert st.mean_output == pytest.approx(expected, rel=1e-12), (expected, st)
    assert expected == pytest.approx(-0.75, rel=1e-12)
    # RESET clears the integral (the next set-point starts from I = 0), keeps the count
    b.reset()
    b.setpoint(ff, 0.0, 0.0, expect_result=ic.TAKEN)
    st = b.window_mean()
    assert st.mean_output == ff and st.count == n, st


# ---------------------------------------------------------------------------------------
# 3. six slaves on a multi-drop bus


class Hub:
    def __init__(self, n):
        self.proc = subprocess.Popen([sys.executable, "-m", "omms.system.hub", str(n)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.out = Lines(self.proc.stdout)
        first = self.out.get(30.0)
        if first != "ready":
            end_process(self.proc)
            raise RuntimeError(f"hub: {first!r}")
        self.paths = [self.out.get(10.0) for _ in range(n)]

    def stop(self):
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            end_process(self.proc)
        self.out.t.join(5)
        self.proc.stdout.close()


class Spy:
    """Reads one end of the hub: every frame on the bus, both ways."""

    def __init__(self, path):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.fd)
        self.link = ic.Link(self.fd)
        self.frames = []
        self.stop_ = threading.Event()
        self.t = threading.Thread(target=self._run, daemon=True)
        self.t.start()

    def _run(self):
        while not self.stop_.is_set():
            f = self.link.recv(time.monotonic() + 0.05)
            if f is not None:
                self.frames.append(f)

    def close(self):
        self.stop_.set()
        self.t.join(5)
        os.close(self.fd)


KINDS = {a: ("wheel" if a in ic.WHEELS else "joint") for a in ic.SLAVES}


def start_six(exe, paths, extra=(), counts=False):
    slaves = []
    for addr, path in zip(ic.SLAVES, paths):
        slaves.append(SlaveProc(exe, path, ["--address", addr, "--kind", KINDS[addr]]
                                + list(extra), counts))
    return slaves


def test_six_slaves_on_a_bus_fifty_ticks(firmware_exe):
    hub = Hub(8)
    slaves, spy, fd = [], None, None
    try:
        # The slaves' watchdog runs on the host's clock: 30 s, so that a host that stalls
        # these processes for a moment (a loaded CI machine stalled two for over 0.5 s) does
        # not trip it. The watchdog's own behaviour is test_slave_watchdog_and_reset's.
        slaves = start_six(firmware_exe, hub.paths[:6], ["--watchdog", 30], counts=True)
        fd = os.open(hub.paths[6], os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd)
        spy = Spy(hub.paths[7])
        m = ic.Master(fd, reply_timeout=TIMEOUT, retries=2)
        info = m.power_up()
        for addr in ic.SLAVES:
            kind = ic.KIND_WHEEL if addr in ic.WHEELS else ic.KIND_JOINT
            assert info[addr]["hello"].fields() == (2, kind)
            assert info[addr]["version"] == ic.Version(2, kind, 2, 0, 0)
            assert info[addr]["config"]["kind"] == kind
            assert info[addr]["config"]["valid"] == 1.0
            assert info[addr]["reset"].result == ic.TAKEN
        counts = {addr: 1000 * addr - 3500 for addr in ic.SLAVES}
        for s, addr in zip(slaves, ic.SLAVES):
            s.set_count(counts[addr])
        deadline = time.monotonic() + 10
        k = 0
        while True:  # until every slave has read its count
            k += 1
            out = m.tick(k, {})
            if all(out["status"].get(a) and out["status"][a].count == counts[a]
                   for a in ic.SLAVES) or time.monotonic() > deadline:
                break
        results = []
        for _ in range(50):
            k += 1
            sp = {a: (0.01 * a, 0.1 * a, 0.0) for a in ic.SLAVES}
            results.append((k, m.tick(k, sp)))
        end = m.tick(k + 1, {})
        m.reset()  # broadcast: every motor stops
        problems = []
        for k, out in results:
            if out["missing"] or out["errors"]:
                problems.append((k, out["missing"], out["errors"]))
            for a in ic.SLAVES:
                st = out["status"].get(a)
                if st is None or st.tick != k or st.count != counts[a]:
                    problems.append((k, a, st))
                ack = out["ack"].get(a)
                if ack is None or ack.result != ic.TAKEN:
                    problems.append((k, a, ack))
        assert not problems, problems[:10]
        assert m.resends == 0 and m.unanswered == 0
        assert m.link.rx.errors() == 0, vars(m.link.rx)
        assert not m.other_frames, m.other_frames[:5]
        for a in ic.SLAVES:
            st = end["status"][a]
            assert st.bad_frames == 0 and st.watchdog_trips == 0, (a, st)
            assert st.setpoint_seq != 0
            assert not st.flags & (ic.BOOT | ic.WATCHDOG | ic.SAFE | ic.NO_SETPOINT), (a, st)
            seqs = m.device_seqs[a]
            assert seqs == [i % 256 for i in range(len(seqs))], (a, seqs[:20])
        # one reset each, at the first tick (BOOT was cleared at power-up: none after)
        assert all(not out["reset"] for _, out in results)
        time.sleep(IDLE)
        assert spy.link.rx.errors() == 0, vars(spy.link.rx)
        polls = [f for f in spy.frames if f.type == ic.POLL]
        statuses = [f for f in spy.frames if f.type == ic.STATUS]
        assert len(statuses) == len(polls) >= 6 * 52
    finally:
        if spy is not None:
            spy.close()
        if fd is not None:
            os.close(fd)
        for s in slaves:
            s.stop()
        hub.stop()
    assert hub.proc.poll() is not None
    assert all(s.proc.poll() is not None for s in slaves)


# ---------------------------------------------------------------------------------------
# 4. omms's master against this sensor board (and omms's slaves on the hub)


def test_this_board_answers_as_the_document_says():
    board_fd, master_fd, _ = raw_pty()
    pots = iter(range(100, 1000))
    board = ic.SensorBoard(board_fd, firmware=(1, 2, 3), touch=(530, 498, 1),
                           pots=lambda: (next(pots), 512, 513))
    try:
        board.start()
        m = ic.Master(master_fd, reply_timeout=TIMEOUT, retries=0)
        assert m.hello(ic.BOARD).fields == (2, ic.KIND_BOARD)
        assert m.hello(ic.BOARD, version=1).fields == ic.Error(ic.E_VERSION, 1)
        assert m.version_read(ic.BOARD).fields == ic.Version(2, ic.KIND_BOARD, 1, 2, 3)
        assert m.sensor_request(0).fields == ic.SensorReport(ic.NO_TICK, 0, 0, 0, 0, 0, 0)
        m.sync(17)
        assert m.sensor_request(0).fields == ic.SensorReport(17, 530, 498, 1, 0, 0, 0)
        assert m.sensor_request(1).fields == ic.SensorReport(17, 0, 0, 0, 100, 512, 513)
        assert m.sensor_request(1).fields.pot1 == 101  # a new reading each request
        assert m.sensor_request(2).fields == ic.Error(ic.E_VALUE, ic.SENSOR_REQUEST)
        for t in (ic.POLL, ic.CONFIG_READ, ic.RESET, ic.SETPOINT, 0x55):
            payload = bytes(ic.PAYLOAD_LENGTH.get(t, 0))
            assert m.request(ic.BOARD, t, payload).fields == ic.Error(ic.E_TYPE, t)
        ans = m.request(ic.BOARD, ic.SENSOR_REQUEST, b"")
        assert ans.fields == ic.Error(ic.E_LENGTH, ic.SENSOR_REQUEST)
        # broadcasts and frames for others are not answered; a broadcast SYNC latches
        for data in (ic.encode_frame(0xFF, ic.SENSOR_REQUEST, 1, b"\x00"),
                     ic.encode_frame(0x01, ic.SENSOR_REQUEST, 2, b"\x00"),
                     ic.encode_frame(0x10, ic.SENSOR_REPORT, 3, bytes(15)),
                     ic.encode_frame(0xFF, ic.SYNC, 4, ic.encode_sync(18))):
            m.link.write(data)
        assert m.sensor_request(0).fields.tick == 18
        assert not m.other_frames
        assert [seq for _, f in board.sent for seq in [f[4]]] == list(range(len(board.sent)))
    finally:
        board.stop()
        os.close(board_fd)
        os.close(master_fd)
    assert not board.alive and board.failure is None


def test_omms_master_with_this_sensor_board(firmware_exe, tmp_path):
    hub = Hub(8)
    slaves, spy = [], None
    board_fd, board_slave_fd, board_path = raw_pty()
    board = ic.SensorBoard(board_fd, firmware=(1, 2, 3), touch=(530, 498, 1),
                           pots=lambda: (512, 512, 512))
    run = None
    try:
        slaves = start_six(firmware_exe, hub.paths[:6])
        spy = Spy(hub.paths[7])
        board.start()
        out = tmp_path / "run"
        cmd = [sys.executable, "-m", "omms", "realtime", "--bus", hub.paths[6],
               "--sensors", board_path, "--duration", "1", "--clock", "wall",
               "--out", str(out), "--no-figures", "--quiet"]
        run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            stdout, stderr = run.communicate(timeout=240)
        except subprocess.TimeoutExpired:
            end_process(run)
            stdout, stderr = run.communicate()
            pytest.fail(f"omms realtime did not end: {stderr[-2000:]}")
        time.sleep(IDLE)
        board.stop()
        assert board.failure is None, repr(board.failure)
        c = board.counters
        frames = [f for _, f in board.log]
        syncs = [f for f in frames if f.type == ic.SYNC]
        assert syncs and all(f.addr == ic.BROADCAST for f in syncs)
        assert c.sensor_requests[1] >= 1, dict(c.sensor_requests)  # power-up pot reads
        assert len(syncs) >= 50, len(syncs)  # 1 s of 10 ms ticks
        assert c.sensor_requests[0] >= 0.8 * len(syncs), (dict(c.sensor_requests), len(syncs))
        # the master's side of the link, as the document says it behaves
        assert frames[0].type == ic.HELLO and frames[0].fields() == (2,), frames[:3]
        first_sync = next(i for i, f in enumerate(frames) if f.type == ic.SYNC)
        before = frames[:first_sync]
        assert any(f.type == ic.VERSION_READ for f in before), before
        assert any(f.type == ic.SENSOR_REQUEST and f.fields() == (1,) for f in before), before
        assert board.link.rx.errors() == 0, vars(board.link.rx)
        assert c.rejected == 0 and c.not_for_it == 0, c
        # the master numbers a link's frames 1, 2, ..., 255, 1, ...; a resend keeps its seq
        for link_frames in (frames, [f for f in spy.frames if f.type in ic.MASTER_TO_DEVICE]):
            assert all(f.seq != 0 for f in link_frames)
            steps = [(b.seq - a.seq) % 255 for a, b in zip(link_frames, link_frames[1:])]
            assert set(steps) <= {0, 1}, steps
        # and on the bus: the ticks polled and set, a broadcast RESET at the end
        bus = spy.frames
        assert spy.link.rx.errors() == 0, vars(spy.link.rx)
        assert sum(f.type == ic.SYNC and f.addr == ic.BROADCAST for f in bus) == len(syncs)
        assert {f.addr for f in bus if f.type == ic.SETPOINT} == set(ic.SLAVES)
        last_master = [f for f in bus if f.type in ic.MASTER_TO_DEVICE][-1]
        assert (last_master.addr, last_master.type) == (ic.BROADCAST, ic.RESET), last_master
        # the run itself: "Its exit code is 0 when the run completed"
        summary = json.loads((out / "summary.json").read_text())
        assert (out / "timing.json").exists()
        assert (run.returncode, summary["status"]) == (0, "completed"), (
            run.returncode, summary["status"], stderr[-3000:])
    finally:
        board.stop()
        if run is not None:
            end_process(run)
        if spy is not None:
            spy.close()
        for s in slaves:
            s.stop()
        hub.stop()
        for fd in (board_fd, board_slave_fd):
            os.close(fd)
    assert run.poll() is not None and hub.proc.poll() is not None
    assert all(s.proc.poll() is not None for s in slaves)
    assert not board.alive
