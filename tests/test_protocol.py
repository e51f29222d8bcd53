"""The wire protocol (docs/protocol.md), the fault spec and the faulty wire, in Python.

The C firmware's parser is checked against :class:`omms.system.protocol.Parser` in
test_firmware.py; these tests pin the Python side against the document itself.
"""
import math
import struct

import numpy as np
import pytest

from omms.config import ConfigError
from omms.system import protocol as pr
from omms.system.faults import FaultSpec, parse_faults
from omms.system.link import Wire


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
    assert f[0] == 0x7E and f[1] == 0x03 and f[2] == 0x10 and f[3] == 12 and f[4] == 200
    assert struct.unpack("<fff", f[5:17]) == (1.5, -2.0, 0.25)
    crc = pr.crc16(f[1:17])
    assert f[17] == crc >> 8 and f[18] == crc & 0xFF      # high byte first
    assert len(f) == 19
    # The sizes the document states.
    assert len(pr.pack(pr.STATUS, -5, 1.0, 1, 2, 3, 4, 5)) == 15
    assert len(pr.pack(pr.SENSOR_REPORT, 7, 1, 2, 1, 3, 4, 5)) == 15
    assert len(pr.encode(pr.BROADCAST, pr.SYNC, 0, pr.pack(pr.SYNC, 1))) == 11


@pytest.mark.parametrize("mtype,values", [
    (pr.HELLO, (1,)), (pr.HELLO_ACK, (1, 2)), (pr.SYNC, (2**32 - 1,)),
    (pr.STATUS, (-123456, 12.5, 0x0F, 255, 65535, 3, 200)), (pr.SETPOINT, (24.0, -3.25, 100.0)),
    (pr.RESET, ()), (pr.SENSOR_REQUEST, (1,)), (pr.SENSOR_REPORT, (9, 1023, 0, 1, 512, 511, 7)),
    (pr.ERROR, (pr.ERR_TYPE, 0x55))])
def test_every_message_round_trips(mtype, values):
    frame = pr.encode(0x05, mtype, 77, pr.pack(mtype, *values))
    frames = pr.Parser().feed(frame)
    assert len(frames) == 1
    fr = frames[0]
    assert (fr.addr, fr.type, fr.seq) == (0x05, mtype, 77)
    assert pr.unpack(mtype, fr.payload) == values
    assert fr.raw == frame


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
                      pr.pack(pr.STATUS, i, 0.5, 0, 0, 0, 0, i & 0xFF))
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
    f = parse_faults("loss=0.05,corrupt=1e-4,latency=0.002,jitter=0.001,cut_at=5,"
                     "slave_reset=3@4;5@1,master_stall=2@0.1,sensor_stop=7")
    assert f == FaultSpec(loss=0.05, corrupt=1e-4, latency=0.002, jitter=0.001, cut_at=5.0,
                          slave_reset=((3.0, 4), (5.0, 1)), master_stall=((2.0, 0.1),),
                          sensor_stop=7.0)
    assert parse_faults(f.text()) == f
    assert parse_faults("") == FaultSpec() and FaultSpec().clean


@pytest.mark.parametrize("spec,field", [
    ("loss=2", "--faults loss"), ("loss=x", "--faults loss"), ("drop=0.1", "--faults"),
    ("loss", "--faults"), ("slave_reset=3@9", "--faults slave_reset"),
    ("slave_reset=3", "--faults slave_reset"), ("loss=0.1,loss=0.2", "--faults loss"),
    ("latency=-1", "--faults latency"), ("loss=nan", "--faults loss")])
def test_bad_fault_specs_name_the_item(spec, field):
    with pytest.raises(ConfigError) as e:
        parse_faults(spec)
    assert e.value.path == field
    assert "\n" not in str(e.value)


def test_wire_loses_delays_and_cuts_as_specified():
    frame = pr.encode(1, pr.SYNC, 0, pr.pack(pr.SYNC, 0))
    n = 20000
    w = Wire(FaultSpec(loss=0.05, latency=0.002), np.random.default_rng(4), "bus")
    for i in range(n):
        w.carry(i * 1e-3, "to_robot", frame)
    assert w.due(n * 1e-3 - 0.0025, "to_master") == b""
    lost = w.lost["to_robot"]
    # Binomial(20000, 0.05): sd 31; 5 sd either way.
    assert abs(lost - 0.05 * n) < 5 * math.sqrt(n * 0.05 * 0.95)
    # Nothing is due before its latency; everything else is, in order.
    first = w.due(0.0019, "to_robot")
    assert first == b""
    rest = w.due(n * 1e-3 + 0.01, "to_robot")
    assert len(rest) == (n - lost) * len(frame)
    w2 = Wire(FaultSpec(cut_at=0.5), np.random.default_rng(5), "bus")
    for i in range(10):
        w2.carry(0.1 * i, "to_master", frame, 0.1 * i)
    assert len(w2.due(10.0, "to_master")) == 5 * len(frame)
    assert w2.cut["to_master"] == 5


def test_wire_corruption_is_caught_by_the_crc():
    frame = pr.encode(2, pr.SETPOINT, 9, pr.pack(pr.SETPOINT, 1.0, 2.0, 3.0))
    w = Wire(FaultSpec(corrupt=0.01), np.random.default_rng(6), "bus")
    for i in range(2000):
        w.carry(0.0, "to_robot", frame)
    p = pr.Parser()
    got = p.feed(w.due(1.0, "to_robot"))
    damaged = w.corrupted["to_robot"]
    # 152 bits, p = 0.01 per bit: 1 - 0.99^152 = 78 % of the frames damaged.
    assert 0.7 < damaged / 2000 < 0.86
    assert all(f.raw == frame for f in got)
    assert len(got) >= 2000 - damaged - 5     # a damaged frame may hide the next one's start
