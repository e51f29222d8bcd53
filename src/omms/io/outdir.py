"""Output folders: where ``omms run``, ``compare`` and ``realtime`` write, and when they may.

The rules, checked before a run starts (each refusal is one ``ConfigError`` line, exit 2):

Path
    ``--out DIR`` must be a writable directory or a path where one can be made:
    ``--out ''``, a file, ``/dev/null``, a path through a file (``file/sub``) or a
    place the process cannot write (``/proc/x``, a read-only mount) is refused,
    naming ``--out`` and the reason. :func:`check_dir`.
Default folder
    Without ``--out`` a run goes to ``runs/NAME`` (``runs/NAME_realtime``,
    ``runs/compare_A_B``, ``runs/NAME_batch``). A scenario ``name`` that is not one
    plain folder name (empty, ``.``, ``..``, or with ``/``, ``\\`` or a control
    character) is refused,
    not rewritten: a rewritten name could silently land on another run's folder.
    ``--out`` takes any name. :func:`default_dir`.
Whose folder
    omms marks each folder it writes with :data:`MANIFEST` (the kind of output and
    a hash of each resolved scenario), before the run starts. A folder may be
    written without ``--force`` if it is missing or empty, or if it holds only
    omms's files (:func:`owned`) from the *same* output: same kind and identical
    resolved scenarios (a rerun gives the same numbers). Then omms first removes
    its old files there (figures, ``experiment.md``, animations...), so that no
    stale file sits beside the new ones. A folder holding another run, or any
    file omms does not write, is refused unless ``--force``; with ``--force`` omms
    removes its own files and writes, and never touches the others.
No run over the run it reproduces
    ``omms run runs/X/scenario.toml`` (without ``--out``) never writes into
    ``runs/X``. Without ``--out``, omms takes the first of ``runs/NAME``,
    ``runs/NAME-2``, ``runs/NAME-3``, ... that is not the scenario file's folder and
    may be written by the rule above, and says why it skipped the others (with
    ``--force``: the first that is not the scenario file's folder, replaced). An
    explicit ``--out`` naming the scenario file's folder needs ``--force``.
Size
    :func:`estimate_size` gives the memory and the CSV size of a run before it
    starts; :func:`check_size` refuses a run that does not fit in the memory or
    on the disk (or within the process's ``ulimit -v`` / ``ulimit -f``).

Batch folders keep their own resume rule (omms.batch, ``batch.toml``); only the
path rule and the default-name rule apply to them (:func:`batch_dir`).
"""
from __future__ import annotations

import glob
import hashlib
import json
import os
import resource
import shutil
import tempfile
from dataclasses import dataclass

from ..scenario import scenario_id
from ..config import ConfigError

__all__ = ["MANIFEST", "OUTPUTS", "check_dir", "default_dir", "batch_dir", "holding", "owned",
           "clean", "mark", "prepare", "scenario_id", "estimate_size", "check_size",
           "available_memory", "bytes_per_step", "CSV_BYTES_PER_VALUE", "FIGURES_BYTES",
           "SMALL_FILES_BYTES"]

#: The marker omms writes into each of its output folders.
MANIFEST = "manifest.json"
#: Every file omms writes at the top of an output folder, besides ``figures/*.png`` and
#: ``animation_*`` (omms animate). Any other file there is not omms's.
OUTPUTS = (MANIFEST, "scenario.toml", "timeseries.csv", "summary.json", "claims.md",
           "timeseries.parquet",                               # omms run --parquet
           "report.html",                                      # --html, omms report
           "experiment.md",                                    # the twin (omms.sim.experiment)
           "comparison.md", "comparison.json",                 # omms compare
           "timing.json", "agreement.json", "agreement.md",    # omms realtime
           "robot.json", "robot.npz")
FIGURES = "figures"
#: How omms's figure files start (omms.figures.plotting.FIGURE_STEMS, the compare overlays, the
#: twin's Figs. 30-38): which SVG and PDF files in figures/ are omms's.
_FIGURE_PREFIXES = ("fig", "sensors_", "observer_", "compare_")
_ANIMATIONS = ("animation_*.gif", "animation_*.mp4")
#: Where default folders go, from the current folder.
ROOT = "runs"


# ----------------------------------------------------------------------------- path


def _probe(folder: str) -> str | None:
    """Why ``folder`` (an existing directory) cannot take a new file (strerror), or None."""
    try:
        fd, name = tempfile.mkstemp(prefix=".omms-probe-", dir=folder)
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    os.unlink(name)
    return None


def check_dir(path: str, flag: str = "--out", create: bool = True) -> str:
    """Check that ``path`` is, or can become, a writable directory; returns ``path``.

    ``create=True`` makes the folder (and its parents); ``create=False`` only checks
    that the nearest existing ancestor is a writable directory (batch: its folder is
    made after its variants are validated). Raises ConfigError(``flag``, reason).
    """
    if not path or not path.strip():
        raise ConfigError(flag, "is empty; omit it for the default folder runs/NAME")
    if "\0" in path:
        raise ConfigError(flag, "contains a NUL character")
    if os.path.lexists(path) and not os.path.isdir(path):
        what = "a file" if os.path.isfile(path) else "not a directory"
        raise ConfigError(flag, f"{path} exists and is {what}")
    if os.path.isdir(path):
        reason = _probe(path)
        if reason:
            raise ConfigError(flag, f"cannot write in {path}: {reason}")
        return path
    if create:
        try:
            os.makedirs(path, exist_ok=True)
        except OSError as exc:
            raise ConfigError(flag, f"cannot create {path}: {exc.strerror}") from None
        reason = _probe(path)
        if reason:
            raise ConfigError(flag, f"cannot write in {path}: {reason}")
        return path
    parent = os.path.abspath(path)
    while not os.path.lexists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise ConfigError(flag, f"cannot create {path}: {parent} is not a directory")
    reason = _probe(parent)
    if reason:
        raise ConfigError(flag, f"cannot create {path}: {parent} takes no new entries "
                          f"({reason})")
    return path


def _name_problem(name: str) -> str | None:
    if not name.strip():
        return "is empty"
    if name in (".", ".."):
        return f"is {name!r}"
    for bad, what in (("/", "'/'"), ("\\", "'\\'")):
        if bad in name:
            return f"contains {what}"
    if any(ord(c) < 32 for c in name):
        return "contains a control character"
    return None


def default_dir(name: str, suffix: str = "", field: str = "name") -> str:
    """``runs/NAME`` + ``suffix``; refuses a ``name`` that is not one plain folder name.

    Raises ConfigError(``field``): the name would put the run outside ``runs/`` (``..``,
    ``/``) or into ``runs/`` itself (empty).
    """
    problem = _name_problem(name)
    if problem:
        raise ConfigError(field, f"{name!r} {problem}: it cannot name the default output "
                          f"folder {ROOT}/NAME{suffix} (give --out DIR, or a plain name)")
    return os.path.join(ROOT, name + suffix)


def batch_dir(out: str | None, name: str) -> str:
    """The folder of ``omms batch`` (``--out`` or ``runs/NAME_batch``), path-checked only."""
    return check_dir(out if out is not None else default_dir(name, "_batch"), create=False)


# ----------------------------------------------------------------------------- ownership


def owned(path: str) -> list[str]:
    """omms's files in folder ``path`` (relative paths): :data:`OUTPUTS`,
    ``animation_*.gif|mp4`` and ``figures/*.png``. Only regular files and links."""
    def files(pattern):
        return [os.path.relpath(p, path) for p in glob.glob(os.path.join(glob.escape(path),
                                                                          pattern))
                if os.path.isfile(p) or os.path.islink(p)]
    mine = [f for f in OUTPUTS if os.path.isfile(os.path.join(path, f))
            or os.path.islink(os.path.join(path, f))]
    patterns = _ANIMATIONS
    if not os.path.islink(os.path.join(path, FIGURES)):   # never into a linked folder
        patterns += (os.path.join(FIGURES, "*.png"),)
        # SVG and PDF (--figure-format) of omms's own figures only: a user's sketch.svg
        # beside them stays the user's.
        patterns += tuple(os.path.join(FIGURES, f"{stem}*.{ext}") for stem in _FIGURE_PREFIXES
                          for ext in ("svg", "pdf"))
    for pattern in patterns:
        mine += files(pattern)
    return sorted(mine)


@dataclass(frozen=True)
class Holding:
    """What an output folder holds.

    ``kind`` ("run", "compare", or None: no omms output), ``scenarios`` (their
    :func:`scenario_id`, None if unknown), ``mine`` (omms's files) and ``foreign``
    (every other entry, relative paths).
    """

    kind: str | None
    scenarios: tuple | None
    mine: tuple
    foreign: tuple

    @property
    def empty(self) -> bool:
        return not self.mine and not self.foreign


def holding(path: str) -> Holding:
    """What folder ``path`` holds (an empty Holding if it does not exist)."""
    if not os.path.isdir(path):
        return Holding(None, None, (), ())
    mine = owned(path)
    entries = []
    for entry in sorted(os.listdir(path)):
        full = os.path.join(path, entry)
        if entry == FIGURES and os.path.isdir(full) and not os.path.islink(full):
            entries += [os.path.join(FIGURES, e) for e in sorted(os.listdir(full))]
        else:
            entries.append(entry)
    foreign = tuple(e for e in entries if e not in mine)
    kind, scens = None, None
    try:
        with open(os.path.join(path, MANIFEST)) as fh:
            man = json.load(fh)
        kind, scens = man.get("kind"), tuple(man.get("scenarios") or ()) or None
    except (OSError, ValueError, AttributeError):
        # A folder from before the manifest: a run is known by its scenario.toml.
        if "scenario.toml" in mine and ("summary.json" in mine or "timeseries.csv" in mine):
            kind = "run"
            with open(os.path.join(path, "scenario.toml"), "rb") as fh:
                scens = (hashlib.sha256(fh.read()).hexdigest(),)
        elif "comparison.json" in mine:
            kind = "compare"
    return Holding(kind, scens, tuple(mine), foreign)


def clean(path: str) -> list[str]:
    """Remove omms's files (:func:`owned`) from folder ``path``, and ``figures/`` if that
    leaves it empty; never any other file. Returns what was removed."""
    gone = owned(path)
    for f in gone:
        os.remove(os.path.join(path, f))
    fig = os.path.join(path, FIGURES)
    if os.path.isdir(fig) and not os.path.islink(fig) and not os.listdir(fig):
        os.rmdir(fig)
    return gone


def mark(path: str, kind: str, scenarios, complete: bool) -> None:
    """Write :data:`MANIFEST` into ``path``: this folder holds omms output ``kind`` of
    ``scenarios`` (Scenario objects), ``complete`` once every file is written."""
    from .._version import __version__
    man = {"kind": kind, "scenarios": [scenario_id(s) for s in scenarios],
           "names": [s.name for s in scenarios], "complete": bool(complete),
           "omms_version": __version__}
    with open(os.path.join(path, MANIFEST), "w") as fh:
        json.dump(man, fh, indent=2)
        fh.write("\n")


def _same(path: str, source: str | None) -> bool:
    return source is not None and os.path.realpath(path) == os.path.realpath(source)


def _refusal(path: str, h: Holding, kind: str, ids: tuple) -> str | None:
    """Why ``path`` may not be written without --force, or None."""
    if h.empty:
        return None
    if h.foreign:
        more = f" and {len(h.foreign) - 3} more" if len(h.foreign) > 3 else ""
        return f"{path} holds files omms did not write ({', '.join(h.foreign[:3])}{more})"
    what = {"run": "another run", "compare": "another comparison"}.get(h.kind,
                                                                      "other omms output")
    if h.kind != kind:
        return f"{path} holds {what}"
    if h.scenarios != ids:
        return f"{path} holds {what} (its scenarios differ)"
    return None


def prepare(out: str | None, name: str, kind: str, scenarios, *, force: bool = False,
            source: str | None = None, suffix: str = "", log=None) -> str:
    """The folder a run writes to, checked, cleared of omms's old files and marked.

    Parameters
    ----------
    out : str or None
        ``--out``; None for the default folder (:func:`default_dir` of ``name`` and
        ``suffix``, numbered ``-2``, ``-3``... when taken).
    name : str
        The default folder's name (a scenario's name, or ``compare_A_B``).
    kind : str
        "run" (omms run, omms realtime) or "compare".
    scenarios : list of Scenario
        What will be written: a folder holding the same ``kind`` of the same
        scenarios may be reused without ``force``.
    force : bool
        Write even over another output; only omms's own files are removed.
    source : str, optional
        The folder of the scenario file being run: never the default folder, and an
        explicit ``out`` there needs ``force``.
    log : callable, optional
        Called with one line saying why a default folder was skipped.

    Returns
    -------
    str
        The folder, existing, writable and holding only :data:`MANIFEST` and the files
        omms did not write.
    """
    ids = tuple(scenario_id(s) for s in scenarios)
    if out is not None:
        check_dir(out)
        h = holding(out)
        if _same(out, source) and h.kind is not None and not force:
            raise ConfigError("--out", f"{out} holds the run this scenario file comes from; "
                              "give another --out, or --force to replace it")
        reason = _refusal(out, h, kind, ids)
        if reason and not force:
            raise ConfigError("--out", reason + "; give another --out, or --force to replace "
                              "omms's files there (other files are kept)")
        folder = out
    else:
        base = default_dir(name, suffix)
        folder = None
        for i in range(1, 100):
            cand = base if i == 1 else f"{base}-{i}"
            check_dir(cand, create=False)
            h = holding(cand)
            if _same(cand, source) and h.kind is not None:
                if log is not None:
                    log(f"{cand} holds the run being reproduced; not writing over it")
                continue
            reason = None if force else _refusal(cand, h, kind, ids)
            if reason is None:
                folder = cand
                break
            if log is not None:
                log(f"{reason}; not writing there (--out DIR to choose, --force to replace it)")
        if folder is None:
            raise ConfigError("--out", f"{base} and {base}-2 .. -99 are all taken; give --out DIR")
        check_dir(folder)
    clean(folder)
    mark(folder, kind, scenarios, complete=False)
    return folder


# ----------------------------------------------------------------------------- size

#: Memory a run holds per control step, bytes: the time series (one float64 per column of
#: omms.kernels.records.COLUMNS) plus 24 float64 of inputs and temporaries (1 time, 9
#: reference, 6 friction samples, sensor noise, the reference's evaluation). Measured
#: (tracemalloc, 20 s against 40 s runs): 767 B/step on ``paper``, 695 on ``realistic``,
#: against 832 estimated with 80 columns.
EXTRA_VALUES_PER_STEP = 24
#: Characters per value in timeseries.csv: ``%.17g`` writes at most 23 (sign, 17 digits,
#: point, ``e-05``) and a comma. Measured: 1696 B/row on ``paper`` (80 columns: 21.2 a
#: value), 1640 on the twin; so the estimate is 1.13-1.2 x the real size.
CSV_BYTES_PER_VALUE = 24
#: The figures of a run in one format, bytes: measured 5.0 MB of PNG at 200 dpi for Figs.
#: 10-29 of a full paper run (issue 12; SVG 6.0 MB, PDF 2.2 MB), 4 more figures with
#: sensors; taken as 8 MB.
FIGURES_BYTES = 8_000_000
#: summary.json, claims.md, scenario.toml, the manifest: about 20 kB; taken as 200 kB.
SMALL_FILES_BYTES = 200_000


def bytes_per_step(columns: int) -> int:
    """Memory per control step of a run with ``columns`` logged values, bytes."""
    return 8 * (columns + EXTRA_VALUES_PER_STEP)


def estimate_size(steps: int, columns: int | None = None) -> tuple[int, int]:
    """``(memory, csv)`` in bytes of a run of ``steps`` control periods.

    memory = (steps + 1) x (columns + 24) x 8 B (:data:`EXTRA_VALUES_PER_STEP`);
    csv = (steps + 1) x columns x 24 B + the header (:data:`CSV_BYTES_PER_VALUE`).
    ``columns`` defaults to len(COLUMNS).
    """
    if columns is None:
        from ..kernels.records import COLUMNS
        columns = len(COLUMNS)
    rows = steps + 1
    return rows * bytes_per_step(columns), rows * columns * CSV_BYTES_PER_VALUE + 16 * columns


def _proc_status(key: str) -> int | None:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def available_memory() -> int:
    """Bytes this process can still take: /proc/meminfo's MemAvailable (else the physical
    memory), and no more than ``ulimit -v`` leaves beyond what the process maps now."""
    avail = None
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    if avail is None:
        avail = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        avail = min(avail, max(0, soft - (_proc_status("VmSize") or 0)))
    return avail


def _gb(n: float) -> str:
    return f"{n / 1e9:.2f} GB" if n >= 1e8 else f"{n / 1e6:.1f} MB"


def check_size(steps: int, out: str | None, field: str = "sim.duration",
               csv: bool = True, *, runs: int = 1, figures: bool = True) -> tuple[int, int]:
    """Refuse a run whose memory or files do not fit; returns :func:`estimate_size`.

    ``steps`` control periods per run, ``runs`` runs held at once (omms compare);
    ``out`` the output folder (or a path inside one; its nearest existing ancestor is
    measured), None to skip the disk; ``csv`` and ``figures``: whether they are written.
    Raises ConfigError(``field``) with the numbers.
    """
    mem, disk = estimate_size(steps)
    mem *= runs
    avail = available_memory()
    if mem > avail:
        raise ConfigError(field, f"{runs * (steps + 1):,} control steps need about "
                          f"{_gb(mem)} of memory and {_gb(avail)} are available; shorten the "
                          "run or raise sim.dt_control")
    if not csv or out is None:
        return mem, disk
    need = disk + SMALL_FILES_BYTES + (FIGURES_BYTES if figures else 0)
    where = os.path.abspath(out)
    while not os.path.exists(where):
        where = os.path.dirname(where)
    free = shutil.disk_usage(where).free
    if need > free:
        raise ConfigError(field, f"the run writes about {_gb(need)} (timeseries.csv, "
                          f"{steps + 1:,} rows) and {where} has {_gb(free)} free; shorten "
                          "the run or give another --out")
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    if soft != resource.RLIM_INFINITY and disk > soft:
        raise ConfigError(field, f"timeseries.csv would be about {_gb(disk)}, over this "
                          f"process's file-size limit (ulimit -f) of {_gb(soft)}")
    return mem, disk
