"""Faults to inject into the control system: the links, the slaves, the master, the sensors.

``omms realtime ... --faults SPEC``: a comma-separated list of ``name=value``:

================  ==================  =================================================
name              value               fault
================  ==================  =================================================
``loss``          probability         each frame, either way, is lost
``corrupt``       probability         each bit of a frame, either way, flips
``truncate``      probability         each frame loses its tail (from a uniformly drawn
                                      byte on: a sender reset in the middle of it)
``garbage``       probability         a burst of 1-16 random bytes on the line before
                                      each frame
``latency``       s                   each frame is delivered this much later
``jitter``        s                   plus a uniform delay in [0, jitter]
``cut_at``        s                   from this time on, nothing passes either link
``slave_reset``   ``t@addr``          the slave at ``addr`` (1-6) restarts at ``t`` s
                                      (its state lost, as at power-up); repeatable
                                      with ``;``: ``slave_reset=3@4;5@1``
``master_stall``  ``t@d``             the master stops for ``d`` s at ``t`` s
``sensor_stop``   s                   from this time on, the sensor board does not answer
================  ==================  =================================================

Times are simulated seconds from the start of the run. The random faults draw from a
generator seeded by the scenario's seed (stream 2), in the order the frames are sent: in a
lockstep run (``--clock lockstep``) that order is the same every time, so a run and its
faults repeat bit for bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..config import ConfigError

__all__ = ["FaultSpec", "parse_faults"]


@dataclass(frozen=True)
class FaultSpec:
    """The faults of a real-time run (module docstring); the defaults are a clean system."""

    loss: float = 0.0
    corrupt: float = 0.0
    truncate: float = 0.0
    garbage: float = 0.0
    latency: float = 0.0
    jitter: float = 0.0
    cut_at: float = math.inf
    slave_reset: tuple = ()       # ((t, addr), ...)
    master_stall: tuple = ()      # ((t, d), ...)
    sensor_stop: float = math.inf

    @property
    def clean(self) -> bool:
        return self == FaultSpec()

    def text(self) -> str:
        """The spec back as ``--faults`` text (empty for a clean system)."""
        parts = []
        for name in ("loss", "corrupt", "truncate", "garbage", "latency", "jitter", "cut_at",
                     "sensor_stop"):
            v = getattr(self, name)
            if v != getattr(FaultSpec, name):
                parts.append(f"{name}={v:g}")
        if self.slave_reset:
            parts.append("slave_reset=" + ";".join(f"{t:g}@{a}" for t, a in self.slave_reset))
        if self.master_stall:
            parts.append("master_stall=" + ";".join(f"{t:g}@{d:g}" for t, d in self.master_stall))
        return ",".join(parts)


def _number(name: str, text: str, lo: float = 0.0, hi: float = math.inf) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ConfigError(f"--faults {name}", f"expected a number, got {text!r}") from None
    if not (lo <= v <= hi) or math.isnan(v):
        raise ConfigError(f"--faults {name}", f"must be between {lo:g} and {hi:g} (got {v:g})")
    return v


def _pairs(name: str, text: str, second) -> tuple:
    out = []
    for item in text.split(";"):
        t, sep, rest = item.partition("@")
        if not sep:
            raise ConfigError(f"--faults {name}", f"expected TIME@VALUE, got {item!r}")
        out.append((_number(name, t), second(rest)))
    return tuple(out)


def parse_faults(spec: str | None) -> FaultSpec:
    """A :class:`FaultSpec` from ``--faults`` text; ConfigError (one line) on a bad item."""
    if not spec:
        return FaultSpec()
    values = {}
    for item in spec.split(","):
        name, sep, value = item.strip().partition("=")
        name = name.strip()
        if not sep:
            raise ConfigError("--faults", f"expected NAME=VALUE, got {item.strip()!r}")
        if name in values:
            raise ConfigError(f"--faults {name}", "given twice")
        if name in ("loss", "corrupt", "truncate", "garbage"):
            values[name] = _number(name, value, 0.0, 1.0)
        elif name in ("latency", "jitter"):
            values[name] = _number(name, value, 0.0, 1.0)
        elif name in ("cut_at", "sensor_stop"):
            values[name] = _number(name, value)
        elif name == "slave_reset":
            def addr(text):
                a = _number(name, text, 1, 6)
                if a != int(a):
                    raise ConfigError(f"--faults {name}", f"a slave address is 1-6, got {text}")
                return int(a)
            values[name] = _pairs(name, value, addr)
        elif name == "master_stall":
            values[name] = _pairs(name, value, lambda text: _number(name, text, 0.0, 60.0))
        else:
            raise ConfigError("--faults", f"unknown fault {name!r} (known: loss, corrupt, "
                              "truncate, garbage, latency, jitter, cut_at, slave_reset, "
                              "master_stall, sensor_stop)")
    return FaultSpec(**values)
