"""Files written whole or not at all, and folders held by one process: once, for all of omms.

* :func:`write_atomic`: ``data`` replaces ``path`` whole (a temporary file in the same
  folder, ``fsync``, ``os.replace``, the folder ``fsync``-ed): a kill, a full disk or a crash
  leaves the old file or the new one, never half of one (the batch's table, its summaries,
  the HTML pages, the run folders' files).
* :func:`replacing`: the same for a file that another library writes by its path (an
  animation, a compiled program): it writes the temporary name, the rename follows.
* :func:`lock`: an exclusive ``flock`` on a file, waited for or refused: one batch a folder,
  one writer of a study's outputs at a time.
"""
from __future__ import annotations

import contextlib
import errno
import os
from typing import Iterator

__all__ = ["write_atomic", "write_all", "replacing", "lock", "Busy"]


class Busy(RuntimeError):
    """The lock is held by another process (``lock(..., wait=False)``); ``holder`` is what it
    wrote into the lock file (its pid), or ""."""

    def __init__(self, path: str, holder: str):
        super().__init__(f"{path} is held by pid {holder or '?'}")
        self.path, self.holder = path, holder


def _fsync_dir(folder: str) -> None:
    with contextlib.suppress(OSError):  # the rename itself durable (not on every file system)
        fd = os.open(folder or ".", os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_all(fd: int, data: bytes) -> None:
    """Every byte of ``data`` to the descriptor ``fd`` (``os.write`` may write fewer)."""
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def write_atomic(path: str, data: bytes | str, mode: int = 0o644) -> None:
    """Replace ``path`` by ``data`` (bytes, or text written as UTF-8) whole.

    Raises the ``OSError`` of a write that failed (ENOSPC, EFBIG, ...), after removing the
    temporary file: ``path`` is then as it was.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    tmp = os.path.join(os.path.dirname(path), "." + os.path.basename(path) + ".tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
        try:
            write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(os.path.dirname(path))


@contextlib.contextmanager
def replacing(path: str, tag: str = "partial") -> Iterator[str]:
    """A temporary name beside ``path`` (``.NAME.TAG.EXT``, the extension kept for writers
    that choose a format by it), renamed to ``path`` when the block ends without an error,
    removed otherwise."""
    folder, name = os.path.split(path)
    stem, ext = os.path.splitext(name)
    tmp = os.path.join(folder, f".{stem}.{tag}.{os.getpid()}{ext}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    _fsync_dir(folder)


@contextlib.contextmanager
def lock(path: str, wait: bool = True) -> Iterator[int]:
    """Hold ``path`` (an exclusive ``flock``, the file made if needed) for the block.

    ``wait=False`` refuses at once with :class:`Busy` if another process holds it; the
    holder writes its pid into the file, for the refusal to name it. The lock goes with the
    process, whatever way it ends.
    """
    import fcntl
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
            raise Busy(path, holder) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield fd
    finally:
        os.close(fd)                      # releases the lock
