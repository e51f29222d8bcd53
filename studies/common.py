"""What the studies share: the ``--duration S`` option.

Every study takes ``--duration S`` (simulated seconds per run, overriding its default)
besides its own arguments; tests/test_studies.py runs each one for a second so that none
of them can rot.
"""
import sys

__all__ = ["duration"]


def duration(default=None):
    """``--duration S`` from the command line (taken out of ``sys.argv``), else ``default``."""
    if "--duration" in sys.argv:
        i = sys.argv.index("--duration")
        value = float(sys.argv[i + 1])
        del sys.argv[i:i + 2]
        return value
    return default
