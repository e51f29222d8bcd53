"""What the commands share: messages, the checks made before a run starts, the arguments
several commands take."""
from __future__ import annotations

import errno
import glob
import math
import os
import sys

from ..config import ConfigError, install_hint
from ..model.kinds import Plant

__all__ = ["say", "check_duration", "kernels_cold", "require_plants", "note_compile",
           "source_dir", "write_error", "require_html", "html_report", "version", "FORCE_HELP",
           "html_argument", "parallel_arguments", "scenario_arguments"]


def say(msg: str) -> None:
    print(f"omms: {msg}", file=sys.stderr)


def check_duration(duration: float | None) -> None:
    """``--duration`` must be a finite time >= 0 s; 0, as omitting it (and as
    ``omms.simulate(duration=0)`` and ``sim.duration = 0``), runs the path's full time."""
    if duration is not None and not (math.isfinite(duration) and duration >= 0):
        raise ConfigError("--duration", f"must be a finite time >= 0 s (0 or omitted: the "
                          f"path's full time), got {duration:g}")


def kernels_cold(scenarios) -> bool:
    """Whether running ``scenarios`` starts by compiling the kernels (omms.engine).

    True when one of them uses the compiled engine and its cache folder
    (:func:`omms.engine.cache_dir`: ``$OMMS_CACHE_DIR`` or ``~/.cache/omms/numba``) holds
    no index of the compiled loop (``loop.run_chunk-*.nbi``), numba's mark of a cached
    function: the first run, or the first after a kernel changed. Costs the import of
    numba and of the kernels (which the run needs anyway) and one hash of their sources;
    nothing is compiled.
    """
    if not any(s.engine == "compiled" for s in scenarios):
        return False
    try:
        import numba
        from .. import engine
        from ..kernels import loop
        folder = engine.cache_dir(engine.kernel_modules(), numba.__version__)
    except Exception:      # pragma: no cover - no numba: the engine says so itself
        return False
    try:   # numba's own name for the loop's source folder inside the cache
        from numba.core.caching import _CacheLocator
        sub = glob.escape(_CacheLocator.get_suitable_cache_subpath(loop.__file__))
    except Exception:      # pragma: no cover - another numba layout
        sub = "*"
    return not glob.glob(os.path.join(glob.escape(folder), sub, "loop.run_chunk-*.nbi"))


def require_plants(scenarios) -> None:
    """A twin scenario without mujoco installed: its one-line error now, before an output
    folder is made or the kernels are compiled for a run that cannot start."""
    if any(s.plant == Plant.MUJOCO for s in scenarios):
        from ..twin.runtime import require_mujoco
        require_mujoco("plant", "the MuJoCo twin (plant = 'mujoco')")


def note_compile(scenarios) -> None:
    if kernels_cold(scenarios):
        say("compiling the simulation kernels (first run only, ~20-30 s)")


def source_dir(arg: str) -> str | None:
    """The folder of a scenario given as a file (a run's scenario.toml), else None."""
    return os.path.dirname(os.path.abspath(arg)) if os.path.isfile(arg) else None


#: errno of a write that failed for want of room: disk full, quota, ``ulimit -f``.
_NO_ROOM = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


def write_error(exc: OSError, out: str) -> int:
    """An output in ``out`` could not be written (disk full, ``ulimit -f``, the folder
    gone): one line, exit 1 (the run stopped for a reason). Other OSErrors are raised."""
    inside = exc.filename is not None and os.path.abspath(exc.filename).startswith(
        os.path.abspath(out) + os.sep)
    if not inside and exc.errno not in _NO_ROOM:
        raise exc
    where = exc.filename if inside else f"the outputs in {out}"
    say(f"error: --out: cannot write {where}: {exc.strerror or exc}")
    return 1


def require_html(html: bool) -> None:
    """``--html`` on a command whose page plots signals, without plotly: its one-line error
    before the run starts, not after it."""
    if not html:
        return
    try:
        import plotly  # noqa: F401
    except ImportError:
        raise ConfigError("--html", "the HTML page of a run plots its signals with plotly: "
                          + install_hint("html")) from None


def html_report(out: str, results=None) -> str:
    """``--html``: ``report.html`` into the output folder ``out``, its path on stderr
    (``results``: a comparison's runs, still in memory)."""
    from ..html import write_report
    path = write_report([out], os.path.join(out, "report.html"), results)
    say(f"report: {path}")
    return path


def version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("omms")
    except PackageNotFoundError:     # run from a source tree that is not installed
        from .._version import __version__
        return __version__


#: ``--force`` (run, compare, realtime): omms.io.outdir's rule.
FORCE_HELP = ("write into --out (or runs/NAME) even if it holds another run or files omms "
              "did not write: omms's own files there are removed first, others are kept")


def html_argument(p, where: str) -> None:
    """``--html``, the same on every command that writes a folder (omms.html)."""
    p.add_argument("--html", action="store_true",
                   help=f"also write report.html into {where}: one offline HTML page "
                   "(omms report)")


def parallel_arguments(p) -> None:
    """The options ``omms batch`` and ``omms tune`` share: where the runs go, and how long."""
    p.add_argument("--workers", type=int, metavar="W",
                   help="local worker processes (default: the cores; 1: in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask distributed scheduler address, e.g. tcp://host:8786")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="how long to try to reach --scheduler, s (default: %(default)g)")
    p.add_argument("--duration", type=float, metavar="S",
                   help="simulated time per run, s (default, or 0: the path's duration)")




def scenario_arguments(p, default: str | None, set_help: str = "override a scenario value, "
                       "e.g. --set seed=3 (repeatable)") -> None:
    """The scenario (a built-in name or a TOML file; ``default`` None: required) and
    ``--set KEY=VALUE``."""
    if default is None:
        p.add_argument("name", help="built-in scenario name or TOML file")
    else:
        p.add_argument("scenario", nargs="?", default=default,
                       help="built-in scenario name or TOML file (default: %(default)s)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help=set_help)
