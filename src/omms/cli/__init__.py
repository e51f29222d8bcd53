"""Command line: ``omms run | batch | tune | compare | report | animate | realtime | scenarios |
show``, one module a command (``omms.cli.run`` ...), each with its ``add_parser`` and its
``command``; what they share is in ``common`` and ``progress``.

``main()`` only parses, loads, runs and writes; errors in the input end in one
line on stderr naming the field and the reason, and exit status 2. Where a
command writes, and when it may, is omms.io.outdir's rule (checked before a run
starts, like its size). ``omms ... | head`` ends quietly (exit 141, as a
SIGPIPE would) when the reader stops.
"""
from __future__ import annotations

import argparse
import os
import select
import sys

from ..config import ConfigError
from . import animate, batch, compare, realtime, report, run, scenarios, tune
from .common import kernels_cold, version

__all__ = ["main", "build_parser", "kernels_cold"]

#: The commands in the order ``omms --help`` lists them.
COMMANDS = (run, batch, tune, compare, report, animate, realtime, scenarios)


def build_parser() -> argparse.ArgumentParser:
    """The ``omms`` parser: each command's module adds its own."""
    ap = argparse.ArgumentParser(prog="omms", description=(
        "Simulate the tracking control of a three-wheeled omnidirectional mobile manipulator."))
    ap.add_argument("--version", action="version", version=f"omms {version()}")
    sub = ap.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return ap


#: Exit status when stdout's reader went away: the shell's for a death by SIGPIPE.
EXIT_PIPE = 141


def _stdout_gone() -> bool:
    """Whether stdout is a pipe (or socket) whose reader has closed it."""
    try:
        poll = select.poll()
        poll.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & select.POLLERR for _fd, ev in poll.poll(0))
    except (AttributeError, OSError, ValueError):
        return False


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()    # a closed pipe shows here, not in the interpreter's last flush
        return code
    except ConfigError as exc:
        print(f"omms: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("omms: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        if not _stdout_gone():
            raise                                 # another pipe broke: not ours to hide
        # `omms scenarios | head`: stop quietly, as tools killed by SIGPIPE do; what is
        # still buffered goes to /dev/null, not to a second BrokenPipeError at exit.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_PIPE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
