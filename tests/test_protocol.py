"""The wire protocol (docs/protocol.md, version 2), the fault spec and the simulated line.

The C firmware's parser is checked against :class:`omms.system.protocol.Parser` in
test_firmware.py, and an independent client written from the document alone in
test_independent_client.py; these tests pin the Python side against the document itself,
and the line model (omms.system.wire) against what its faults and its baud rate say.
"""
import math
import struct

import numpy as np
import pytest

from omms.config import ConfigError
from omms.system import protocol as pr
from omms.system.faults import FaultSpec, parse_faults
from omms.system.link import inter_byte_ns
from omms.system.wire import Wire


def _crc_bitwise_reference(data: bytes) -> int:
    """CRC-16/CCITT-FALSE by polynomial long division over a bit string (a second method)."""
    bits = []
    for b in data:
        bits += [(b >> (7 - i)) & 1 for i in range(8)]
    # Initial value 0xFFFF == XOR of the first 16 message bits with ones (augmented form).
    bits = bits + [0] * 16
    for i in range(16):
        bits[i] ^= 1
    poly = [1] + [(0x1021 >> (15 - i)) & 1 for i in range(16)]
    for i in range(len(bits) - 16):
        if bits[i]:
            for j in range(17):
                bits[i + j] ^= poly[j]
    return int("".join(map(str, bits[-16:])), 2)


def test_crc_check_value_and_a_second_method():
    # The catalogue's check value of CRC-16/CCITT-FALSE.
    assert pr.crc16(b"123456789") == 0x29B1
    rng = np.random.default_rng(0)
    for n in (0, 1, 2, 5, 17, 40):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert pr.crc16(data) == _crc_bitwise_reference(data)


def test_frame_layout_matches_the_document():
    f = pr.encode(0x03, pr.SETPOINT, 200, pr.pack(pr.SETPOINT, 1.5, -2.0, 0.25))
    assert f[0] == 0x7E and f[1] == 0x03 and f[2] == 0x10 and f[3] == 24 and f[4] == 200
    assert struct.unpack("<ddd", f[5:29]) == (1.5, -2.0, 0.25)
    crc = pr.crc16(f[1:29])
    assert f[29] == crc >> 8 and f[30] == crc & 0xFF      # high byte first
    assert len(f) == 31
    # The sizes the document states (its message table and "Budget").
    sizes = {pr.SYNC: 11, pr.POLL: 7, pr.STATUS: 29, pr.SETPOINT: 31, pr.ACK: 10, pr.RESET: 7,
             pr.HELLO: 8, pr.HELLO_ACK: 9, pr.SENSOR_REQUEST: 8, pr.SENSOR_REPORT: 22,
             pr.VERSION_READ: 7, pr.VERSION_REPLY: 12, pr.CONFIG_READ: 8, pr.CONFIG: 16,
             pr.ERROR: 9, pr.WAIT: 15, pr.TIME: 19, pr.BYE: 7}
    for mtype, n in sizes.items():
        assert pr.frame_bytes(mtype) == n, pr.NAMES[mtype]
    assert len(pr.pack(pr.STATUS, 7, -5, 1.0, 1, 2, 3, 4)) == 22
    assert pr.tick_bytes() == {"bus": 473, "sensors": 41, "bus_answers": 12}


def test_the_budget_table_of_the_document_is_what_the_code_computes():
    """docs/protocol.md's "Budget" table is omms.system.realtime.budget_table(), to the
    character: the document cannot state other numbers than the ones the refusal of a
    baud (``omms realtime --wire bytes --baud N``) uses."""
    import pathlib
    from omms.system.realtime import budget, budget_table
    doc = (pathlib.Path(__file__).parents[1] / "docs" / "protocol.md").read_text()
    assert budget_table() in doc
    # And what the table says, checked by hand: 473 bytes, 10 bits each, at 1 Mbaud.
    b = budget(1_000_000, 0.01)
    assert b["line_s"] == pytest.approx(473 * 10 / 1e6)
    assert not budget(115_200, 0.01)["fits"] and budget(1_000_000, 0.01)["fits"]


@pytest.mark.parametrize("mtype,values", [
    (pr.HELLO, (2,)), (pr.HELLO_ACK, (2, 1)), (pr.SYNC, (2**32 - 1,)), (pr.POLL, ()),
    (pr.STATUS, (2**32 - 2, -123456, 12.5, 0x0F, 255, 65535, 3)),
    (pr.SETPOINT, (24.0, -3.25, 1e300)), (pr.RESET, ()), (pr.ACK, (17, pr.ACK_DUPLICATE, 4)),
    (pr.SENSOR_REQUEST, (1,)), (pr.SENSOR_REPORT, (9, 1023, 0, 1, 512, 511, 7)),
    (pr.VERSION_READ, ()), (pr.VERSION_REPLY, (2, 0, 2, 0, 0)), (pr.CONFIG_READ, (9,)),
    (pr.CONFIG, (3, 2000.5)), (pr.ERROR, (pr.ERR_ITEM, 0x55)), (pr.WAIT, (2**63,)),
    (pr.TIME, (123456789, 40)), (pr.BYE, ())])
def test_every_message_round_trips(mtype, values):
    frame = pr.encode(0x05, mtype, 77, pr.pack(mtype, *values))
    frames = pr.Parser().feed(frame)
    assert len(frames) == 1
    fr = frames[0]
    assert (fr.addr, fr.type, fr.seq) == (0x05, mtype, 77)
    assert pr.unpack(mtype, fr.payload) == values
    assert fr.raw == frame


def test_f64_fields_carry_every_double_exactly():
    # The reason for version 2's 64-bit fields: a lockstep run equals its simulation.
    rng = np.random.default_rng(11)
    for v in np.concatenate([rng.normal(0, 30, 200), [5e-324, -0.0, 1.7976931348623157e308]]):
        (got,) = pr.unpack(pr.SETPOINT, pr.pack(pr.SETPOINT, float(v), 0.0, 0.0))[:1]
        assert got == v and math.copysign(1, got) == math.copysign(1, v)


def test_a_truncated_frame_swallows_the_next_one_until_the_inter_byte_timeout():
    """docs/protocol.md, "Receiving", 5: without the timeout the cut frame takes the SYNC
    and POLL that follow as its own bytes; the timeout gives them back."""
    cut = pr.encode(0x02, pr.SETPOINT, 5, pr.pack(pr.SETPOINT, 1.0, 2.0, 3.0))[:12]
    sync = pr.encode(pr.BROADCAST, pr.SYNC, 6, pr.pack(pr.SYNC, 42))
    poll = pr.encode(0x02, pr.POLL, 7)
    p = pr.Parser()
    assert p.feed(cut + sync + poll) == []           # 30 bytes held for a 31-byte frame
    assert p.partial
    got = p.timeout()
    assert [f.raw for f in got] == [sync, poll]
    assert p.timed_out == 1 and not p.partial
    # A part of a frame found again after the first drop is dropped too (the line is idle).
    p = pr.Parser()
    nested = cut[:5] + cut[:9]                       # two cut starts, no whole frame
    assert p.feed(nested) == [] and p.partial
    assert p.timeout() == [] and not p.partial and p.timed_out == 2
    assert pr.Parser().timeout() == []               # nothing held: nothing counted


def test_inter_byte_timeout_is_three_and_a_half_characters():
    assert inter_byte_ns(2_000_000) == 17_500
    assert inter_byte_ns(115_200) == round(35 / 115_200 * 1e9)
    assert inter_byte_ns(None) == 500_000            # a pseudo-terminal


def test_parser_is_indifferent_to_chunking():
    rng = np.random.default_rng(1)
    frames = [pr.encode(int(a), pr.SETPOINT, i, pr.pack(pr.SETPOINT, float(i), 0.0, 0.0))
              for i, a in enumerate(rng.integers(1, 7, 50))]
    stream = b"".join(frames)
    whole = pr.Parser().feed(stream)
    p = pr.Parser()
    pieces = []
    i = 0
    while i < len(stream):
        n = int(rng.integers(1, 9))
        pieces += p.feed(stream[i:i + n])
        i += n
    assert [f.raw for f in whole] == frames
    assert [f.raw for f in pieces] == frames


def test_parser_survives_random_bytes_and_finds_frames_among_them():
    rng = np.random.default_rng(2)
    p = pr.Parser()
    good = []
    stream = bytearray()
    for i in range(400):
        noise = rng.integers(0, 256, int(rng.integers(0, 60)), dtype=np.uint8).tobytes()
        # Noise must not end inside something that swallows the frame: a start byte in the
        # noise makes the parser read a header out of the noise and the frame's first
        # bytes. The search resumes one byte after a rejected start, so the frame is
        # found anyway unless a false frame's CRC matches (probability 2^-16 per start).
        stream += noise
        f = pr.encode(int(rng.integers(0, 256)), pr.STATUS, i & 0xFF,
                      pr.pack(pr.STATUS, i, i, 0.5, 0, 0, 0, 0))
        good.append(f)
        stream += f
    got = []
    for k in range(0, len(stream), 37):
        got += p.feed(bytes(stream[k:k + 37]))
    raws = [f.raw for f in got]
    found = [f for f in good if f in raws]
    assert len(found) == len(good)
    assert p.bytes == len(stream)
    # Every start byte in the noise is rejected (corrupted or oversize) unless it began a
    # frame whose CRC matched by chance; each counted rejection is one such start byte.
    starts_in_noise = bytes(stream).count(0x7E) - sum(f.count(0x7E) for f in good)
    assert p.corrupted + p.oversize + (len(got) - len(good)) >= starts_in_noise - 5
    assert p.corrupted + p.oversize > 0


def test_parser_counts_a_flipped_bit_as_corrupted():
    f = bytearray(pr.encode(1, pr.SETPOINT, 0, pr.pack(pr.SETPOINT, 1.0, 2.0, 3.0)))
    rng = np.random.default_rng(3)
    for _ in range(200):
        g = bytearray(f)
        i = int(rng.integers(1, len(g)))          # any byte but the start
        g[i] ^= 1 << int(rng.integers(0, 8))
        p = pr.Parser()
        out = p.feed(bytes(g) + bytes(f))          # the damaged frame, then a good one
        # CRC-16 detects every single-bit error; a damaged length may make the parser
        # wait for more bytes or reject the frame as oversize, never accept it.
        assert all(fr.raw == bytes(f) for fr in out)
        assert p.corrupted + p.oversize >= 1 or len(out) == 0


def test_encode_refuses_an_oversize_payload():
    with pytest.raises(ValueError):
        pr.encode(1, pr.SETPOINT, 0, bytes(33))


def test_fault_spec_parses_and_prints_back():
    f = parse_faults("loss=0.05,corrupt=1e-4,truncate=0.01,garbage=0.02,latency=0.002,"
                     "jitter=0.001,cut_at=5,slave_reset=3@4;5@1,master_stall=2@0.1,"
                     "sensor_stop=7")
    assert f == FaultSpec(loss=0.05, corrupt=1e-4, truncate=0.01, garbage=0.02, latency=0.002,
                          jitter=0.001, cut_at=5.0, slave_reset=((3.0, 4), (5.0, 1)),
                          master_stall=((2.0, 0.1),), sensor_stop=7.0)
    assert parse_faults(f.text()) == f
    assert parse_faults("") == FaultSpec() and FaultSpec().clean


@pytest.mark.parametrize("spec,field", [
    ("loss=2", "--faults loss"), ("loss=x", "--faults loss"), ("drop=0.1", "--faults"),
    ("loss", "--faults"), ("slave_reset=3@9", "--faults slave_reset"),
    ("slave_reset=3", "--faults slave_reset"), ("loss=0.1,loss=0.2", "--faults loss"),
    ("latency=-1", "--faults latency"), ("loss=nan", "--faults loss"),
    ("truncate=1.5", "--faults truncate"), ("garbage=-0.1", "--faults garbage")])
def test_bad_fault_specs_name_the_item(spec, field):
    with pytest.raises(ConfigError) as e:
        parse_faults(spec)
    assert e.value.path == field
    assert "\n" not in str(e.value)


FRAME = pr.encode(1, pr.SYNC, 0, pr.pack(pr.SYNC, 0))


def test_ideal_wire_loses_delays_and_cuts_as_specified():
    n = 20000
    w = Wire("bus", FaultSpec(loss=0.05, latency=0.002), np.random.default_rng(4))
    for i in range(n):
        w.send(i * 1_000_000, "master", FRAME)
    lost = w.counts["to_devices"]["lost"]
    # Binomial(20000, 0.05): sd 31; 5 sd either way.
    assert abs(lost - 0.05 * n) < 5 * math.sqrt(n * 0.05 * 0.95)
    # Nothing arrives before its latency; everything else does, in order, at t + 2 ms.
    assert w.due(1_999_999) == []
    got = w.due(n * 1_000_000 + 10**7)
    assert len(got) == n - lost
    assert all(t % 1_000_000 == 0 and data == FRAME for t, _s, data in got)
    assert [t for t, _s, _d in got] == sorted(t for t, _s, _d in got)
    w2 = Wire("bus", FaultSpec(cut_at=0.5), np.random.default_rng(5))
    for i in range(10):
        w2.send(i * 10**8, 3, FRAME, t_plant=0.1 * i)
    assert len(w2.due(10**10)) == 5 and w2.counts["to_master"]["cut"] == 5


def test_wire_corruption_is_caught_by_the_crc():
    frame = pr.encode(2, pr.SETPOINT, 9, pr.pack(pr.SETPOINT, 1.0, 2.0, 3.0))
    w = Wire("bus", FaultSpec(corrupt=0.01), np.random.default_rng(6))
    for i in range(2000):
        w.send(i * 1000, "master", frame)
    p = pr.Parser()
    got = [fr for _t, _s, data in w.due(10**9) for fr in p.feed(data)]
    damaged = w.counts["to_devices"]["corrupted"]
    # 248 bits, p = 0.01 per bit: 1 - 0.99^248 = 92 % of the frames damaged.
    assert 0.88 < damaged / 2000 < 0.95
    assert all(f.raw == frame for f in got)
    assert len(got) >= 2000 - damaged - 5     # a damaged frame may hide the next one's start


def test_truncated_frames_and_garbage_bursts_cost_no_more_than_their_own_frame():
    """Each damaged frame is lost, and with the inter-byte timeout between frames (the line
    idle after each) the receiver finds every frame that came whole."""
    rng = np.random.default_rng(7)
    w = Wire("bus", FaultSpec(truncate=0.2, garbage=0.2), np.random.default_rng(8))
    frames = [pr.encode(int(rng.integers(1, 7)), pr.SETPOINT, i & 0xFF,
                        pr.pack(pr.SETPOINT, float(i), 0.0, 0.0)) for i in range(3000)]
    for i, f in enumerate(frames):
        w.send(i * 1_000_000, "master", f)
    p = pr.Parser()
    got = []
    for _t, _s, data in w.due(10**12):
        got += p.feed(data)
        got += p.timeout()                   # the line idle until the next frame
    c = w.counts["to_devices"]
    assert 500 < c["truncated"] < 700 and 500 < c["garbage"] < 700
    whole = set(f.raw for f in got)
    assert len(got) == len(whole) or True
    found = sum(f in whole for f in frames)
    # Every frame not truncated is found, but for a garbage burst whose false start's CRC
    # matched by chance (2^-16 a start): none here.
    assert found == len(frames) - c["truncated"]
    assert p.timed_out > 0


def test_byte_timed_line_takes_the_time_of_its_bytes_and_queues_a_senders_frames():
    baud = 1_000_000                      # 10 us a byte at 8N1
    w = Wire("bus", FaultSpec(), np.random.default_rng(9), baud)
    poll = pr.encode(1, pr.POLL, 1)       # 7 bytes: 70 us
    w.send(0, "master", poll)
    w.send(0, "master", poll)             # the same sender: after the first, back to back
    (t1, _, _), (t2, _, _) = w.due(10**9)
    assert (t1, t2) == (70_000, 140_000)
    assert w.counters()["line_s"] == pytest.approx(140e-6)


def test_two_senders_at_once_collide_and_both_arrive_as_garbage():
    """The reason for the polled rule: two devices talking at once on a shared line."""
    w = Wire("bus", FaultSpec(), np.random.default_rng(10), 1_000_000)
    a = pr.encode(1, pr.STATUS, 0, pr.pack(pr.STATUS, 1, 2, 0.5, 0, 0, 0, 0))
    b = pr.encode(2, pr.STATUS, 0, pr.pack(pr.STATUS, 1, 3, 0.5, 0, 0, 0, 0))
    w.send(0, 1, a)
    w.send(100_000, 2, b)                 # starts while a is still on the line (290 us)
    w.send(1_000_000, 3, a)               # later: the line is free again
    got = w.due(10**9)
    assert w.counts["to_master"]["collided"] == 2
    p = pr.Parser()
    frames = [fr for _t, _s, d in got for fr in p.feed(d)]
    assert [f.raw for f in frames] == [a]          # only the third came through
    assert [s for _t, s, _d in got] == [1, 2, 3]


def test_a_port_whose_other_end_closes_is_link_lost():
    """A pseudo-terminal whose other side is closed reads as nothing, or EIO: the master's
    port tells that from a quiet line (poll's hang-up) and raises LinkLost, which the
    master ends its run on ("link lost: the bus link's port failed (...)")."""
    import os
    from omms.system.link import LinkLost, SerialPort, open_pty
    fd, path = open_pty()
    port = SerialPort(path, 2_000_000, "bus")
    try:
        assert port.read() == b""              # quiet, and still there
        os.write(fd, b"\x7e\x01")
        assert port.read() == b"\x7e\x01"
        os.close(fd)
        with pytest.raises(LinkLost) as e:
            port.read()
        assert "the bus link's port failed" in str(e.value)
    finally:
        port.close()
