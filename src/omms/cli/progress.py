"""One progress line on stderr, for every command: redrawn in place on a terminal, printed
every tenth of the way when stderr is a file or a pipe (a log keeps ten lines, not
thousands), and ended before any message so that a message never lands mid-line."""
from __future__ import annotations

import sys
import time

__all__ = ["Line", "bar", "fraction_bar"]


def bar(frac: float, width: int = 25) -> str:
    """``[#####    ]`` for ``frac`` (0-1) of the way."""
    return "[" + f"{'#' * int(max(0.0, min(1.0, frac)) * width):<{width}}" + "]"


class Line:
    """A progress line on ``stream``.

    ``show(msg, frac)`` draws ``msg``: on a terminal in place (``\\r``), elsewhere only when
    ``frac`` (0-1, None: every call) enters a new tenth, and always with ``final``, which
    also ends the line. ``min_interval`` (s) throttles the non-final redraws. ``say(msg)``
    prints ``omms: msg`` on a line of its own, ending a drawn line first; ``end()`` ends a
    line left open (a run that stopped short of 100 %).
    """

    def __init__(self, stream=None, *, min_interval: float = 0.0):
        self.stream = sys.stderr if stream is None else stream
        self.tty = self.stream.isatty()
        self.min_interval = min_interval
        self.open = False
        self._tenth = None
        self._last = -float("inf")

    def show(self, msg: str, frac: float | None = None, final: bool = False) -> None:
        now = time.perf_counter()
        if not final and now - self._last < self.min_interval:
            return
        if self.tty:
            self.stream.write("\r" + msg + ("\n" if final else ""))
            self.open = not final
        else:
            if frac is not None and not final:
                tenth = int(frac * 10)
                if tenth == self._tenth:
                    return
                self._tenth = tenth
            self.stream.write(msg + "\n")
        self._last = now
        self.stream.flush()

    def end(self) -> None:
        if self.open:
            self.stream.write("\n")
            self.stream.flush()
            self.open = False

    def say(self, msg: str) -> None:
        self.end()
        print(f"omms: {msg}", file=self.stream, flush=True)


def fraction_bar(stream=None, label: str = "simulating", clock_at_first: bool = False):
    """``show(fraction)`` for a long computation that reports the fraction done: ``label
    [####   ]  42%  3.1 s``, redrawn at each whole per cent on a terminal; its clock starts
    now, or at its first call with ``clock_at_first`` (a later phase: the CSV). ``show.end()``
    ends a bar left short of 100 %."""
    line = Line(stream)
    state = {"pct": None, "t0": None if clock_at_first else time.perf_counter()}

    def show(frac: float) -> None:
        pct = int(frac * 100)
        if pct == state["pct"]:
            return
        state["pct"] = pct
        if state["t0"] is None:
            state["t0"] = time.perf_counter()
        el = time.perf_counter() - state["t0"]
        line.show(f"{label} {bar(frac)} {pct:3d}%  {el:5.1f} s", frac, final=pct == 100)

    show.end = line.end
    return show
