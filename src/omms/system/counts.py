"""The master's view of one slave's encoder: continuous across restarts, predicted when missing.

Each STATUS carries the slave's encoder count (counts since the slave's power-up) latched
when a SYNC arrived, and the SYNC's tick (its low byte). The master needs a count at every
tick; :class:`EncoderTrack` gives it:

* a STATUS of this tick gives the count itself;
* a STATUS that is missing (lost, or late) is predicted from the two latest counts it has,
  at their rate (a late STATUS, which answers an earlier tick, still counts as data about
  that tick): a linear extrapolation, whose error is about the acceleration times the
  gap squared;
* a slave that restarted (power lost, a reset) counts from 0 again; the master re-bases it
  on the prediction for that tick, so that its angle stays continuous (the motion during
  the gap is then the prediction's error).

Counts are in encoder counts (floats once predicted); ticks are the master's tick numbers.
"""
from __future__ import annotations

__all__ = ["EncoderTrack", "full_tick", "WRAP"]

#: The slaves' encoder counters are int32: they wrap every 2^32 counts.
WRAP = 2 ** 32


def full_tick(low: int, k: int) -> int:
    """The most recent tick ``<= k`` whose low byte is ``low`` (a STATUS's ``tick`` field)."""
    return k - ((k - low) & 0xFF)


class EncoderTrack:
    """One slave's counts at the master (module docstring).

    Parameters
    ----------
    horizon : int
        Ticks after the latest count for which the rate is extrapolated; beyond it the count
        is held (a slave silent that long is not moving as it was: its watchdog stopped it).
    """

    def __init__(self, horizon: int = 10):
        self.horizon = horizon
        self.offset = 0.0
        self.known: list[tuple[int, float]] = []     # (tick, count), the latest two, in order

    def predict(self, k: int) -> float:
        """The count at tick ``k`` from what is known (exact at a tick that was observed)."""
        if not self.known:
            return 0.0
        k1, c1 = self.known[-1]
        if k == k1 or len(self.known) == 1 or k - k1 > self.horizon:
            return c1
        k2, c2 = self.known[-2]
        return c1 + (c1 - c2) * (k - k1) / (k1 - k2)

    def observe(self, tick: int, raw: int, restarted: bool = False) -> None:
        """A STATUS's ``raw`` count of ``tick``; ``restarted``: the slave counts from 0 again.

        The slave's counter is 32 bits and wraps; the count is unwrapped to the one
        nearest the prediction.
        """
        if restarted:
            self.offset = self.predict(tick) - raw
        elif self.known:
            miss = raw + self.offset - self.predict(tick)
            self.offset -= WRAP * round(miss / WRAP)
        if self.known and tick <= self.known[-1][0]:
            return                       # older than what is known, or a duplicate
        self.known = (self.known + [(tick, raw + self.offset)])[-2:]
