"""Faults of ``omms batch``, each with real processes and real signals.

The batch driver is a ``python -m omms.cli batch`` subprocess. Killed (SIGKILL) at a
random point, its worker processes killed at a random point, its disk filled (a file
size limit, RLIMIT_FSIZE, in the subprocess: EFBIG; and a real ENOSPC on a small tmpfs
mounted in a private mount namespace, where one can be made), or run twice at once into
the same folder: the rows already finished survive, and the rerun of the same command
(for a killed worker, the batch itself, in new workers) completes the table, equal to an
uninterrupted batch's (rows minus ``wall_time_s``; the runs are deterministic per seed).
The kill points come from seeded ``random.Random``. Runs of 40 s simulated time (~0.1 s
each), so that kills land between rows too; the file takes ~40 s on two busy cores.
"""
import math
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import time

import pytest

from omms import batch

N = 8
# 40 s of simulated time: a run takes ~0.1 s, long enough for kills to land between rows.
CMD = [sys.executable, "-m", "omms.cli", "batch", "paper", "--runs", str(N), "--duration", "40",
       "--workers", "2", "--quiet", "--vary", "controller.gains.K[0]=uniform(1.5, 2.0)",
       "--vary", "disturbance.friction=choice(random, binary)"]
TIMEOUT = 180


def _cmd(out):
    return CMD + ["--out", str(out)]


def _run(out, **kw):
    p = subprocess.run(_cmd(out), capture_output=True, text=True, timeout=TIMEOUT, **kw)
    return p.returncode, p.stderr


def _start(out):
    return subprocess.Popen(_cmd(out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _table(out):
    """``(rows as dicts without wall times, damaged lines)`` of ``out/runs.csv``."""
    path = os.path.join(str(out), "runs.csv")
    if not os.path.exists(path):
        return {}, 0
    with open(path, encoding="utf-8", errors="replace", newline="") as fh:
        header, rows, damaged = batch.parse_table(fh.read())
    def fix(v):
        v = batch.cell_value(v)
        return "nan" if isinstance(v, float) and math.isnan(v) else v
    return {int(r[0]): {k: fix(v) for k, v in zip(header, r) if k != "wall_time_s"}
            for r in rows}, damaged


def _count_rows(out):
    try:
        with open(os.path.join(str(out), "runs.csv"), "rb") as fh:
            return max(0, fh.read().count(b"\n") - 1)
    except FileNotFoundError:
        return 0


def _children(pid):
    """Pids whose parent is ``pid`` (from /proc)."""
    kids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                kids.append(int(d))
    return kids


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _wait_for(cond, timeout=TIMEOUT, poll=0.005):
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out waiting")
        time.sleep(poll)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted batch: its rows and how long it took (s)."""
    out = tmp_path_factory.mktemp("reference")
    t0 = time.monotonic()
    rc, err = _run(out)
    assert rc == 0, err
    rows, damaged = _table(out)
    assert sorted(rows) == list(range(N)) and damaged == 0
    assert all(r["status"] == "completed" for r in rows.values())
    return rows, time.monotonic() - t0, out


def _assert_survivors(out, ref):
    """The whole rows in the table are the reference's; returns (their count, damaged)."""
    rows, damaged = _table(out)
    for i, r in rows.items():
        assert r == ref[i], f"run {i} differs from the uninterrupted batch"
    assert damaged <= 1       # at most a torn last row (a write cut by the kill)
    return len(rows), damaged


def _assert_resumes(out, ref, kept, damaged):
    rc, err = _run(out)
    assert rc == 0, err
    assert "Traceback" not in err
    rows, bad = _table(out)
    assert rows == ref and bad == 0
    if kept:
        assert f"resuming: {kept} of {N} runs already in" in err
    if damaged:
        assert "dropped 1 damaged row" in err
    return err


@pytest.mark.parametrize("trial", [0, 1])
def test_driver_killed_at_a_random_point(reference, tmp_path, trial):
    ref, wall, _ = reference
    rng = random.Random(20240 + trial)
    p = _start(tmp_path)
    if trial == 0:
        time.sleep(rng.uniform(0.0, wall))     # anywhere: start-up, lock, record, runs
    else:
        k = rng.randint(1, N - 1)              # among the rows
        _wait_for(lambda: _count_rows(tmp_path) >= k or p.poll() is not None)
        time.sleep(rng.uniform(0.0, 0.1))
    kids = _children(p.pid)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=TIMEOUT)
    kept, damaged = _assert_survivors(tmp_path, ref)
    if trial == 1:
        assert kept >= 1
    # The orphaned workers leave (they watch their parent), and hold no lock meanwhile.
    _wait_for(lambda: not any(_alive(k) for k in kids), timeout=20, poll=0.05)
    _assert_resumes(tmp_path, ref, kept, damaged)


def test_worker_killed_at_a_random_point(reference, tmp_path):
    ref, _, ref_dir = reference
    rng = random.Random(7)
    p = _start(tmp_path)
    _wait_for(lambda: _children(p.pid) or p.poll() is not None)
    # A random moment, then the first at which a worker runs. (A wait for a number of rows
    # first cannot work on a quiet host: the whole batch takes ~0.1 s there, and its rows
    # reach the table together at its end.)
    time.sleep(rng.uniform(0.0, 0.05))
    _wait_for(lambda: _children(p.pid) or p.poll() is not None, poll=0.0005)
    kids = sorted(_children(p.pid))
    assert kids and _count_rows(tmp_path) < N
    os.kill(rng.choice(kids), signal.SIGKILL)
    _, err = p.communicate(timeout=TIMEOUT)
    assert p.returncode == 0, err
    died = [ln for ln in err.splitlines() if ln.startswith("omms: a worker process died")]
    assert len(died) == 1, err
    # The runs in flight are run again; or none was (it died between two runs).
    assert "again, one at a time" in died[0] or "between runs" in died[0], died
    rows, damaged = _table(tmp_path)
    assert rows == ref and damaged == 0        # the batch went on in new workers: complete


def _ref_sizes(ref_dir):
    with open(os.path.join(ref_dir, "runs.csv"), "rb") as fh:
        lines = fh.read().splitlines(keepends=True)
    return len(lines[0]), [len(x) for x in lines[1:]]


def test_file_size_limit_stops_the_batch_and_it_resumes(reference, tmp_path):
    """RLIMIT_FSIZE in the driver's process: the write of a row fails with EFBIG."""
    ref, _, ref_dir = reference
    head, sizes = _ref_sizes(ref_dir)
    limit = head + int(2.5 * sum(sizes) / len(sizes))       # room for two rows
    assert os.path.getsize(ref_dir / "batch.toml") < limit

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    out = tmp_path / "b"
    rc, err = _run(out, preexec_fn=cap)
    assert rc == 1, err
    lines = err.strip().splitlines()
    assert lines[-1].startswith("omms: batch stopped: ") and "File too large" in lines[-1]
    assert "runs kept, rerun the same command to resume" in lines[-1]
    assert "Traceback" not in err
    kept, damaged = _assert_survivors(out, ref)
    assert kept == 2 and damaged == 0          # the row that did not fit was taken back
    assert os.path.getsize(out / "runs.csv") <= limit
    _assert_resumes(out, ref, kept, 0)


def _unshare():
    """The command prefix to a private mount namespace, or None."""
    if not shutil.which("unshare"):
        return None
    for pre in (["unshare", "-m"], ["unshare", "-rm"]):
        try:
            if subprocess.run(pre + ["true"], capture_output=True, timeout=20).returncode == 0:
                return pre
        except (OSError, subprocess.SubprocessError):
            pass
    return None


def test_full_tmpfs_stops_the_batch_and_it_resumes(reference, tmp_path):
    """A real ENOSPC: the batch writes into a small tmpfs (a private mount namespace)."""
    pre = _unshare()
    if pre is None:
        pytest.skip("no private mount namespace (unshare) to mount a tmpfs in")
    ref, _, ref_dir = reference
    total = os.path.getsize(ref_dir / "runs.csv")
    page = os.sysconf("SC_PAGE_SIZE")
    # A page for batch.lock, the pages of batch.toml, and whole pages for less than the
    # table (one page short of the whole table).
    toml_pages = -(-os.path.getsize(ref_dir / "batch.toml") // page)
    size = (1 + toml_pages + (total - 1) // page) * page
    mnt, keep = tmp_path / "mnt", tmp_path / "keep"
    mnt.mkdir()
    keep.mkdir()
    cmd = " ".join(f"'{c}'" for c in _cmd(mnt / "b"))
    script = f"""
mount -t tmpfs -o size={size} omms_full '{mnt}' || exit 99
{cmd} 2> '{keep}/err1'; echo $? > '{keep}/rc1'
cp '{mnt}/b/runs.csv' '{keep}/partial.csv'
mount -o remount,size=4m '{mnt}' || exit 98
{cmd} 2> '{keep}/err2'; echo $? > '{keep}/rc2'
mkdir '{keep}/b' && cp '{mnt}/b/runs.csv' '{keep}/b/runs.csv'
"""
    p = subprocess.run(pre + ["sh", "-c", script], capture_output=True, text=True,
                       timeout=2 * TIMEOUT)
    if p.returncode in (98, 99):
        pytest.skip(f"cannot mount a tmpfs here: {p.stderr.strip()}")
    assert p.returncode == 0, p.stderr
    err1 = (keep / "err1").read_text()
    assert (keep / "rc1").read_text().strip() == "1", err1
    last = err1.strip().splitlines()[-1]
    assert last.startswith("omms: batch stopped: ") and "the disk is full" in last
    assert "No space left on device" in last and "Traceback" not in err1
    part = tmp_path / "part"
    part.mkdir()
    shutil.copy(keep / "partial.csv", part / "runs.csv")
    kept, damaged = _assert_survivors(part, ref)
    assert 1 <= kept < N and damaged == 0
    err2 = (keep / "err2").read_text()
    assert (keep / "rc2").read_text().strip() == "0", err2
    assert f"resuming: {kept} of {N} runs already in" in err2
    rows, bad = _table(keep / "b")
    assert rows == ref and bad == 0


def test_two_batches_at_once_into_one_folder(reference, tmp_path):
    ref, _, ref_dir = reference
    a, b = _start(tmp_path), _start(tmp_path)
    ea, eb = a.communicate(timeout=TIMEOUT)[1], b.communicate(timeout=TIMEOUT)[1]
    codes = sorted([(a.returncode, ea), (b.returncode, eb)])
    assert [c for c, _ in codes] == [0, 2], (ea, eb)
    refused = codes[1][1].strip().splitlines()
    assert len(refused) == 1
    assert refused[0].startswith(f"omms: error: {tmp_path}: another batch (pid ")
    assert "is writing into this folder" in refused[0]
    rows, damaged = _table(tmp_path)
    assert rows == ref and damaged == 0
