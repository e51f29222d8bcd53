"""The sensor board (address 0x10) of the robot process: the touch sensor's and the joints'
potentiometers through its ADC, answering on its own link (docs/protocol.md).

It reads the plant through the robot process that holds it (omms.system.robot.Robot): the
touch sensor's codes of a tick from the state the master's SYNC latched, the potentiometers'
power-up readings from the run's own noise stream.
"""
from __future__ import annotations

import struct

import numpy as np

from ..sim import pack
from . import protocol as pr

__all__ = ["Board"]


class Board:
    """The sensor board (address 0x10): the touch sensor's and the joints' potentiometers
    through its ADC, on its own link (docs/protocol.md).

    SYNC latches the touch sensor's codes (the run's noise sample of that tick); SENSOR_REQUEST
    0 returns them, 1 the next of the potentiometers' power-up readings.
    """

    def __init__(self, robot):
        self.robot = robot
        self.parser = pr.Parser()
        self.seq = 0
        self.rejected = 0
        self.not_for_me = 0
        self.answered = 0
        self.pot_next = 0
        self.latched = (pr.NO_TICK, 0, 0, 0)

    def _frame(self, mtype: int, payload: bytes) -> bytes:
        f = pr.encode(pr.BOARD, mtype, self.seq, payload)
        self.seq = (self.seq + 1) & 0xFF
        return f

    def _error(self, code: int, detail: int) -> bytes:
        self.rejected += 1
        return self._frame(pr.ERROR, pr.pack(pr.ERROR, code, detail & 0xFF))

    def rx(self, data: bytes, x) -> list[bytes]:
        """The board's answers to the bytes ``data``; ``x`` the plant's state now."""
        return self._handle(self.parser.feed(data), x)

    def timeout(self, x) -> list[bytes]:
        return self._handle(self.parser.timeout(), x)

    def _handle(self, frames, x) -> list[bytes]:
        out = []
        for fr in frames:
            mine = fr.addr == pr.BOARD
            if not mine and fr.addr != pr.BROADCAST or fr.type in pr.DEVICE_TYPES:
                self.not_for_me += 1
                continue
            try:
                fields = pr.unpack(fr.type, fr.payload)
            except KeyError:
                if mine:
                    out.append(self._error(pr.ERR_TYPE, fr.type))
                else:
                    self.rejected += 1
                continue
            except struct.error:
                if mine:
                    out.append(self._error(pr.ERR_LENGTH, fr.type))
                else:
                    self.rejected += 1
                continue
            if fr.type == pr.SYNC:
                self.latched = self._touch(fields[0], x)
            elif not mine and fr.type == pr.RESET:
                pass                         # taken, with nothing to reset
            elif not mine:
                self.rejected += 1           # a broadcast of another type: never answered
            elif fr.type == pr.HELLO:
                if fields[0] != pr.VERSION:
                    out.append(self._error(pr.ERR_VERSION, fields[0]))
                else:
                    out.append(self._frame(pr.HELLO_ACK, pr.pack(pr.HELLO_ACK, pr.VERSION,
                                                                 pr.KIND_BOARD)))
            elif fr.type == pr.VERSION_READ:
                out.append(self._frame(pr.VERSION_REPLY, pr.pack(
                    pr.VERSION_REPLY, pr.VERSION, pr.KIND_BOARD, *pr.FIRMWARE_VERSION)))
            elif fr.type == pr.SENSOR_REQUEST and fields[0] in (0, 1):
                tick, slider, bar, ok = self.latched
                pots = self._pots() if fields[0] == 1 else (0, 0, 0)
                if fields[0] == 1:
                    slider = bar = ok = 0
                out.append(self._frame(pr.SENSOR_REPORT, pr.pack(
                    pr.SENSOR_REPORT, tick, slider, bar, ok, *pots)))
            elif fr.type == pr.SENSOR_REQUEST:
                out.append(self._error(pr.ERR_VALUE, fr.type))
            else:
                out.append(self._error(pr.ERR_TYPE, fr.type))
        self.answered += len(out)
        return out

    def _touch(self, tick: int, x) -> tuple:
        r = self.robot
        slider = bar = ok = 0
        if r.sensing.touch:
            k = min(tick, r.n) if tick != pr.NO_TICK else 0
            rd = r.K.sensing.raw_readings(k, x, r.sensing, r.true)
            ok, slider, bar = int(rd.touch_ok), int(rd.slider_code), int(rd.bar_code)
        return (tick & 0xFFFFFFFF, slider, bar, ok)

    def _pots(self) -> tuple:
        r = self.robot
        if self.pot_next >= len(r.pot_codes):
            # More requests than the power-up average takes (an answer was lost): the next
            # readings, their noise from a stream of their own.
            more = pack.startup_pot_codes(r.scenario, r.x0, r.pot_rng)
            r.pot_codes = np.concatenate([r.pot_codes, more])
        codes = tuple(int(c) for c in r.pot_codes[self.pot_next])
        self.pot_next += 1
        return codes

    def counters(self) -> dict:
        p = self.parser
        return {"corrupted": p.corrupted + p.oversize, "timed_out": p.timed_out,
                "rejected": self.rejected, "not_for_me": self.not_for_me,
                "answered": self.answered}
