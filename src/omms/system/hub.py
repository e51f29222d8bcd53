"""A multi-drop serial line made of pseudo-terminals: every byte one end writes, all others read.

An RS-485 bus joins one master and several devices on one pair of wires: each hears every
byte. Pseudo-terminals join two ends only; this hub joins N, so that the master
(``omms realtime --bus DEV``) and six firmware processes (``omms_slave_posix DEV
--address A``) share one line on a computer with no serial hardware::

    python -m omms.system.hub 7
    ready
    /dev/pts/5
    /dev/pts/6
    ...

It prints ``ready`` and the N device paths (one per line; any may be the master's), copies
what arrives at each end to every other end, and ends on SIGTERM, SIGINT or when its
standard input closes. The line has no baud rate and no faults: bytes pass as they come.
(It keeps each end's other side open itself, so that an end whose process exits stays a
quiet end of the line, as a device unplugged from a bus.)
"""
from __future__ import annotations

import os
import select
import signal
import sys
import tty

__all__ = ["Hub", "main"]


class Hub:
    """N pseudo-terminals joined as one line (module docstring)."""

    def __init__(self, n: int):
        if not 2 <= n <= 64:
            raise ValueError(f"a hub joins 2 to 64 ends (got {n})")
        self.ends = []
        self.paths = []
        self._keep = []
        for _ in range(n):
            m, s = os.openpty()
            tty.setraw(m)
            tty.setraw(s)
            os.set_blocking(m, False)
            self.ends.append(m)
            self.paths.append(os.ttyname(s))
            self._keep.append(s)
        self.bytes = 0

    def pump(self, timeout: float = 0.1) -> None:
        """Copy what has arrived at each end to every other end (waits up to ``timeout``)."""
        r, _, _ = select.select(self.ends, [], [], timeout)
        for fd in r:
            try:
                data = os.read(fd, 65536)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                continue
            if not data:
                continue
            self.bytes += len(data)
            for other in self.ends:
                if other != fd:
                    try:
                        os.write(other, data)
                    except OSError:          # a full buffer: an end nobody reads loses bytes
                        pass

    def close(self) -> None:
        for fd in self.ends + self._keep:
            try:
                os.close(fd)
            except OSError:
                pass


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        n = int(argv[0]) if argv else 7
        hub = Hub(n)
    except ValueError as exc:
        print(f"omms.system.hub: {exc}", file=sys.stderr)
        return 2
    stop = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_a: stop.append(1))
    print("ready")
    for p in hub.paths:
        print(p)
    sys.stdout.flush()
    stdin = sys.stdin.fileno()
    try:
        while not stop:
            hub.pump(0.05)
            r, _, _ = select.select([stdin], [], [], 0)
            if r and not os.read(stdin, 4096):
                break
    finally:
        hub.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
