"""The control system end to end: master and robot processes over pseudo-terminals.

Every assertion is on lockstep runs (``omms realtime --clock lockstep``, the default): the
robot advances only as the master's messages say, so a run is the same on any host at any
load and nothing here depends on the host keeping real time (one wall-clock run checks only
that it ends honestly). A lockstep run on an ideal wire is ``omms run`` of the same scenario
and seed, to the bit; with faults it repeats from its seed; each fault is seen where it
should be; processes end together, and say why, whichever part is killed; the master runs
alone against firmware processes on a bus of pseudo-terminals; the byte-timed bus refuses
what it cannot carry and carries the rest without a collision.
"""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from omms.scenario import load as load_scenario
from omms.sim.simulation import simulate

WATCHDOG = 0.05          # s, five master periods (docs/protocol.md)
DT_SLAVE = 1e-3          # s, the slaves' period in the realistic scenario


def _cli(tmp_path, *args, scenario="realistic", duration="2", name="run", compare=False):
    out = tmp_path / name
    cmd = [sys.executable, "-m", "omms.cli", "realtime", scenario, "--duration", duration,
           "--out", str(out), "--no-figures", "--quiet", *args]
    if not compare:
        cmd.append("--no-compare")
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    return p, out


def load(out):
    with open(out / "summary.json") as fh:
        summary = json.load(fh)
    with open(out / "timing.json") as fh:
        timing = json.load(fh)
    robot = np.load(out / "robot.npz") if (out / "robot.npz").exists() else None
    return summary, timing, robot


def series(out):
    return np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)


def alive(tag: str) -> list:
    """The processes whose command line holds ``tag`` (a run's folder): the process table."""
    pids = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                cmd = fh.read()
            with open(f"/proc/{pid}/stat") as fh:
                state = fh.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if tag.encode() in cmd and state != "Z":
            pids.append(int(pid))
    return pids


def _gone(tag: str, within: float = 20.0) -> list:
    end = time.time() + within
    while time.time() < end:
        left = alive(tag)
        if not left:
            return []
        time.sleep(0.1)
    return alive(tag)


# --------------------------------------------------------------------------- lockstep = offline


@pytest.mark.parametrize("scenario,robot,duration,extra", [
    ("realistic", "sim", "3", ()),
    ("realistic", "sim", "2", ("--set", "controller.disturbance=unknown")),
    ("realistic_single_rate", "sim", "2", ()), ("realistic", "twin", "1", ())])
def test_lockstep_equals_the_offline_run_to_the_bit(tmp_path, scenario, robot, duration, extra):
    """On an ideal wire the control system computes what ``omms run`` computes: every column
    identical (the issue asks for 1e-9; the slaves' model does the firmware's arithmetic, so
    nothing is left to round differently). Covers the hierarchy (realistic), the unknown
    disturbance, the single-rate loop (slaves passing the command through, the plant in
    omms.simulate's RK4 steps) and the MuJoCo twin."""
    if robot == "twin":
        pytest.importorskip("mujoco")
    p, out = _cli(tmp_path, "--robot", robot, *extra, scenario=scenario, duration=duration,
                  compare=True)
    assert p.returncode == 0, p.stderr
    summary, tm, robot_log = load(out)
    assert summary["status"] == "completed"
    ag = json.loads((out / "agreement.json").read_text())
    assert ag["equal"]["identical_columns"] == ag["equal"]["columns"] == 80, ag["equal"]
    assert ag["equal"]["worst"] == 0.0
    # And by hand, against a fresh offline run: every column, every row.
    data = series(out)
    off = simulate(load_scenario(str(out / "scenario.toml")), duration=float(duration))
    assert data.size == off.t.size == int(round(float(duration) / 0.01)) + 1
    for name in data.dtype.names:
        a, b = data[name], off[name]
        assert np.array_equal(a, b, equal_nan=True), name
    assert tm["clock"] == "lockstep" and tm["missing_replies"] == {"status": 0, "report": 0}
    assert tm["links"]["bus"]["master_resent"] == 0
    assert "identical to the bit" in p.stderr


def test_lockstep_runs_are_bit_identical_and_faults_repeat_from_the_seed(tmp_path):
    spec = "loss=0.02,corrupt=1e-4,truncate=0.01,garbage=0.01,latency=0.0002,jitter=0.0001"
    runs = [_cli(tmp_path, "--faults", spec, name=f"f{i}") for i in range(2)]
    other = _cli(tmp_path, "--faults", spec, "--set", "seed=7", name="seed7")
    for p, _out in runs + [other]:
        assert p.returncode == 0, p.stderr
    a, b = (series(out) for _p, out in runs)
    for name in a.dtype.names:
        assert np.array_equal(a[name], b[name], equal_nan=True), name
    ta, tb = (load(out)[1] for _p, out in runs)
    for key in ("missing_replies", "unanswered", "stale_status", "late_replies"):
        assert ta[key] == tb[key], key
    assert ta["links"] == tb["links"]
    assert ta["links"]["bus"]["lost"] > 0 and ta["links"]["bus"]["master_resent"] > 0
    # Another seed: other faults, other numbers.
    c = series(other[1])
    assert not np.array_equal(a["e1"], c["e1"])


# --------------------------------------------------------------------------- each fault


@pytest.mark.parametrize("spec,check", [
    ("loss=0.05", "loss"), ("corrupt=0.0003", "corrupt"), ("truncate=0.02", "truncate"),
    ("garbage=0.02", "garbage"), ("latency=0.0002,jitter=0.0001", "latency"),
    ("slave_reset=1@4;1.2@2", "reset"), ("master_stall=1@0.1", "stall"),
    ("sensor_stop=1", "sensor")])
def test_faults_run_to_the_end_and_are_seen(tmp_path, spec, check):
    p, out = _cli(tmp_path, "--faults", spec)
    assert "Traceback" not in p.stderr, p.stderr
    summary, tm, robot = load(out)
    assert summary["status"] == "completed", summary["status"]
    assert tm["faults"] == spec
    data = series(out)
    for name in ("e1", "e2", "e3", "e4", "e5", "e6"):
        assert np.all(np.isfinite(data[name]))
    e_max = max(np.max(np.abs(data[n])) for n in ("e1", "e2", "e4", "e5"))
    events = " | ".join(e[1] for e in tm["events"])
    bus, sen = tm["links"]["bus"], tm["links"]["sensors"]
    if check == "loss":
        assert bus["lost"] > 0 and sen["lost"] > 0
        # A lost request or answer is asked again within the tick; what stays missing is a
        # lost SYNC (a slave that missed it has only an older snapshot: no resend can latch
        # the tick that passed), about 5 % a slave.
        assert bus["master_resent"] > 0 and tm["stale_status"] > 0
        assert tm["missing_replies"]["status"] < 0.1 * 6 * tm["ticks"]
        assert tm["unanswered"]["poll"] + tm["unanswered"]["setpoint"] < 0.01 * 6 * tm["ticks"]
        assert e_max < 0.05, (e_max, tm["missing_replies"])
    elif check == "corrupt":
        caught = (bus["corrupted_at_slaves"] + bus["corrupted_at_master"]
                  + sen["corrupted_at_board"] + sen["corrupted_at_master"])
        assert bus["corrupted"] > 0 and caught > 0
        assert bus["rejected_at_master"] == 0            # a damaged frame never passes as good
    elif check == "truncate":
        assert bus["truncated"] > 0
        # The inter-byte timeout drops the cut frames at both ends of the bus.
        assert bus["timed_out_at_slaves"] + bus["timed_out_at_master"] > 0
        assert e_max < 0.05
    elif check == "garbage":
        assert bus["garbage"] > 0
        assert bus["rejected_at_master"] == 0
        assert e_max < 0.05
    elif check == "latency":
        # Each poll waits for its answer, 2 x 0.2-0.3 ms away: the polling takes that long.
        assert tm["polling_s"]["min"] >= 6 * 2 * 0.0002
        assert tm["missing_replies"]["status"] == 0
        assert e_max < 0.05
    elif check == "reset":
        assert "slave 4 restarted: its count re-based" in events
        assert "slave 2 restarted: its count re-based" in events
        assert tm["resets_sent"] >= 2 and e_max < 0.05
    elif check == "stall":
        assert "master stalls for 0.1 s" in events
        # The stall (0.1 s) outlasts the watchdog (0.05 s): every slave trips, is reset; the
        # ticks it missed are skipped, not run late in a burst.
        assert tm["watchdog_trips_during_run"] == 6 and tm["resets_sent"] == 6
        assert 9 <= tm["skipped_ticks"] <= 11 and tm["ticks"] + tm["skipped_ticks"] == 201
    elif check == "sensor":
        assert tm["missing_replies"]["report"] >= 95      # t > 1 s: 100 ticks, no report
        assert "the touch sensor is read as lost" in events


def test_a_link_too_slow_for_six_polls_still_asks_every_slave(tmp_path):
    """1 ms each way (a USB adapter's latency timer): a poll's round trip is over 2 ms and
    the 5 ms reply window holds two. The master starts each tick with the next slave, so
    every slave is asked every few ticks and none is starved into "link lost". (The loop,
    on counts a few ticks old, then loses its tracking: that stop is the master's rule.)"""
    p, out = _cli(tmp_path, "--faults", "latency=0.001", "--reply-timeout", "3")
    summary, tm, robot = load(out)
    assert "link lost" not in summary["status"], summary["status"]
    ticks = tm["ticks"]
    assert ticks > 20
    per = tm["status_per_slave"]
    assert all(0.15 * ticks <= per[str(a)] <= 0.6 * ticks for a in range(1, 7)), per
    assert all(tm["not_polled"][str(a)] > 0 for a in range(1, 7))


def test_link_cut_stops_the_motors_within_the_watchdog_time(tmp_path):
    cut = 1.0
    p, out = _cli(tmp_path, "--faults", f"cut_at={cut}", duration="3")
    summary, tm, robot = load(out)
    assert p.returncode == 1                       # the master ends the run: the link is lost
    assert "link lost: no answer from any slave for 10 ticks" in summary["status"]
    periods = robot["periods"]
    t, outputs = periods[:, 0], periods[:, 16:22]
    # Driven before the cut; from the robot's side, every motor at exactly 0 once the
    # watchdog's time has passed since the last set-point could arrive (the cut).
    assert np.all(np.any(outputs[(t > 0.5) & (t < cut)] != 0.0, axis=0))
    after = t >= cut + WATCHDOG + DT_SLAVE
    assert after.sum() > 10
    assert np.all(outputs[after] == 0.0)
    trips = robot["trips"]
    assert sorted(int(a) for a in trips[:, 1]) == [1, 2, 3, 4, 5, 6]
    assert np.all((trips[:, 0] >= cut) & (trips[:, 0] <= cut + WATCHDOG + DT_SLAVE))
    assert tm["links"]["bus"]["cut"] > 0


def test_lost_tracking_stops_the_run_on_the_measured_errors(tmp_path):
    # The offline stop (sim.lost_*, omms.sim.simulation.LostWatch) on what the master measures:
    # a bound of 20 um is passed at once, so the run stops after lost_time; the master's
    # broadcast RESET stops the motors at the next sample.
    p, out = _cli(tmp_path, "--set", "sim.lost_error=2e-5", "--set", "sim.lost_time=0.2",
                  duration="3")
    assert p.returncode == 1, p.stderr
    summary, tm, robot = load(out)
    assert summary["status"].startswith("stopped at t = "), summary["status"]
    assert ("lost tracking (the measured errors): max(|e1|, |e2|, |e4|, |e5|) above "
            "sim.lost_error = 2e-05 m for 0.2 s") in summary["status"]
    t_stop = float(summary["status"].split("=")[1].split()[0])
    assert 0.2 <= t_stop < 1.0
    assert tm["watchdog_trips"] == 0          # RESET, not the watchdog, stopped them
    periods = robot["periods"]
    assert np.all(periods[periods[:, 0] > t_stop + DT_SLAVE, 16:22] == 0.0)


def test_a_python_law_runs_on_the_control_system(tmp_path):
    law = os.path.join(os.path.dirname(__file__), "..", "examples", "pd_law.py")
    # PDLaw commands (tau, u); with the hierarchy a law also gives the slaves' set-points
    # (omms.sim.laws.SlaveCommand), so here the slaves pass its command through.
    p, out = _cli(tmp_path, "--set", f"controller.law={os.path.abspath(law)}:PDLaw",
                  "--set", "hierarchy.enabled=false", duration="1.5", compare=True)
    assert p.returncode == 0, p.stderr
    summary, tm, robot = load(out)
    assert summary["status"] == "completed"
    assert summary["law"]["ref"].endswith("pd_law.py:PDLaw")
    # The same tick as omms run's: the Python law through the same slot, to the bit.
    ag = json.loads((out / "agreement.json").read_text())
    assert ag["equal"]["worst"] == 0.0


# --------------------------------------------------------------------------- the byte-timed bus


def test_the_byte_timed_bus_refuses_115200_baud_in_one_line(tmp_path):
    p, out = _cli(tmp_path, "--wire", "bytes", "--baud", "115200")
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("omms: error")]
    assert len(lines) == 1 and "--baud" in lines[0] and "473 bytes" in lines[0], p.stderr
    assert not out.exists()


@pytest.mark.parametrize("baud", [1_000_000, 2_000_000])
def test_the_byte_timed_bus_carries_a_tick_without_a_collision(tmp_path, baud):
    p, out = _cli(tmp_path, "--wire", "bytes", "--baud", str(baud), duration="3", compare=True)
    assert p.returncode == 0, p.stderr
    summary, tm, robot = load(out)
    assert summary["status"] == "completed"
    bus = tm["links"]["bus"]
    assert bus["collided"] == 0 and bus["master_resent"] == 0
    assert tm["missing_replies"] == {"status": 0, "report": 0}
    # Every byte took its time on the line: 473 bytes a tick at 10 bits each (the
    # document's budget), plus the power-up's exchanges.
    per_tick = bus["wire"]["line_s"] * baud / 10 / tm["ticks"]
    assert 473 <= per_tick <= 473 * 1.05, per_tick
    # The polling took the bytes' time (six POLL + STATUS, their turnarounds).
    assert tm["polling_s"]["min"] >= 6 * (7 + 29) * 10 / baud
    # The set-points act 1.5-5.6 ms after the tick instead of at it: the run is no longer
    # the offline run's bit for bit, but within Section 5.2's bands of it after the start.
    data = series(out)
    off = simulate(load_scenario(str(out / "scenario.toml")), duration=3.0)
    late = off.t >= 0.5
    for name, band in (("e1", 0.7e-3), ("e2", 0.8e-3), ("e4", 1.3e-3), ("e5", 0.6e-3)):
        assert np.max(np.abs(data[name] - off[name])[late]) < band, name
    ag = json.loads((out / "agreement.json").read_text())
    assert ag["equal"]["worst"] > 0


# --------------------------------------------------------------------------- lifetimes


def _start(tmp_path, name, *args, duration="60"):
    out = tmp_path / name
    proc = subprocess.Popen([sys.executable, "-m", "omms.cli", "realtime", "realistic",
                             "--duration", duration, "--out", str(out), "--no-figures",
                             "--no-compare", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, out


def _ticking(proc, lines: int = 2, within: float = 120.0) -> str:
    """Read the master's progress until ``lines`` lines of it ("t ...", every 2 s of the
    wall clock, the first at tick 0): it is ticking."""
    seen, text = 0, []
    end = time.time() + within
    while seen < lines and time.time() < end:
        line = proc.stderr.readline()
        if not line:
            break
        text.append(line)
        seen += line.startswith("t ")
    assert seen == lines, "".join(text)
    return "".join(text)


def _robot_pid(out, within: float = 60.0) -> int:
    end = time.time() + within
    while time.time() < end:
        pids = [p for p in alive(str(out / "robot.json"))]
        if pids:
            return pids[0]
        time.sleep(0.05)
    raise AssertionError("no robot process")


@pytest.mark.parametrize("sig,code,tag", [(signal.SIGINT, 130, "SIGINT"),
                                          (signal.SIGTERM, 143, "SIGTERM"),
                                          (signal.SIGHUP, 129, "SIGHUP")])
def test_a_signal_to_the_master_stops_every_part_and_writes_the_results(tmp_path, sig, code,
                                                                        tag):
    proc, out = _start(tmp_path, "sig")
    try:
        head = _ticking(proc)
        proc.send_signal(sig)
        _stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    stderr = head + stderr
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr
    summary, tm, robot = load(out)
    assert summary["status"].startswith("interrupted at t = ") and f"({tag})" in summary["status"]
    t_stop = float(summary["status"].split("=")[1].split()[0])
    assert 0.0 < t_stop < 60.0
    # The master's broadcast RESET stopped every motor; the robot ended after it.
    assert np.all(robot["periods"][-5:, 16:22] == 0.0)
    assert abs(series(out)["t"][-1] - t_stop) < 1e-9
    assert _gone(str(out)) == []


def test_sigkill_of_the_master_ends_the_robot(tmp_path):
    """Before and after the first SYNC: the robot ends with its master (its life pipe
    closes; the parent-death signal), writes its log after the first SYNC, and nothing is
    left in the process table."""
    # After: ticking.
    proc, out = _start(tmp_path, "after")
    try:
        _ticking(proc)
        proc.kill()
        proc.wait(timeout=30)
        assert _gone(str(out)) == []
    finally:
        proc.kill()
    with np.load(out / "robot.npz") as z:
        c = json.loads(str(z["counters"]))
        assert len(z["syncs"]) > 0
    assert c["status"] in ("the master's process ended (its life pipe closed)",
                           "stopped by signal SIGTERM", "the master closed its links")
    # Before: the robot has started (it is loading), the master not yet ticking.
    proc, out = _start(tmp_path, "before")
    try:
        _robot_pid(out)
        proc.kill()
        proc.wait(timeout=30)
        assert _gone(str(out)) == []
    finally:
        proc.kill()
    if (out / "robot.npz").exists():
        with np.load(out / "robot.npz") as z:
            assert len(z["syncs"]) == 0


def test_sigkill_of_the_robot_is_link_lost_and_the_results_are_the_masters(tmp_path):
    """The robot's ports close under the master (EIO / hang-up on the pseudo-terminal): the
    master ends the run ("link lost"), exit 1, and writes what it has, its own log, saying
    that the true errors are unknown."""
    proc, out = _start(tmp_path, "kill_robot")
    try:
        _ticking(proc)
        os.kill(_robot_pid(out), signal.SIGKILL)
        _stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 1, stderr
    assert "Traceback" not in stderr
    summary, tm, robot = load(out)
    assert robot is None
    assert "link lost: the " in summary["status"] and "port failed" in summary["status"]
    assert "the true errors are unknown" in summary["status"]
    assert summary["true_errors"].startswith("unknown")
    data = series(out)
    assert np.all(np.isnan(data["e1"])) and np.isfinite(data["e1_meas"][:-1]).all()
    assert _gone(str(out)) == []


def test_sigterm_of_the_robot_ends_the_run_with_the_robots_log(tmp_path):
    proc, out = _start(tmp_path, "term_robot")
    try:
        _ticking(proc)
        os.kill(_robot_pid(out), signal.SIGTERM)
        _stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 1, stderr
    summary, tm, robot = load(out)
    assert robot is not None
    assert "link lost" in summary["status"], summary["status"]
    assert json.loads(str(robot["counters"]))["status"] == "stopped by signal SIGTERM"
    assert _gone(str(out)) == []


def test_sigkill_of_the_robot_before_the_first_sync(tmp_path):
    proc, out = _start(tmp_path, "kill_robot_early")
    try:
        os.kill(_robot_pid(out), signal.SIGKILL)
        _stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert "Traceback" not in stderr
    assert proc.returncode in (1, 2), stderr
    assert "link" in stderr or "port" in stderr, stderr
    assert _gone(str(out)) == []


# --------------------------------------------------------------------------- real devices


def _devices(tmp_path, n_slaves=6):
    """A hub of pseudo-terminals (the bus) and one omms_slave_posix per address on it."""
    from omms.sim import pack
    from omms.system import firmware as fw
    from omms.system.robot import slave_configs
    s = load_scenario("realistic")
    run, _x0, _st = pack.run_records(s, 10)
    cfgs = slave_configs(run.servo, run.servo.dt, s.sim.dt_control)
    hub = subprocess.Popen([sys.executable, "-m", "omms.system.hub", str(n_slaves + 1)],
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert hub.stdout.readline().strip() == "ready"
    ends = [hub.stdout.readline().strip() for _ in range(n_slaves + 1)]
    shell = str(fw.posix_shell())
    slaves = []
    for i, c in enumerate(cfgs[:n_slaves]):
        args = [shell, ends[i + 1], "--address", str(c["address"]),
                "--kind", "wheel" if c["kind"] == fw.WHEEL else "joint",
                "--counts-per-rad", repr(c["counts_per_rad"]), "--dt", repr(c["dt"]),
                "--kp", repr(c["kp"]), "--ki", repr(c["ki"]), "--gain", repr(c["gain"]),
                "--limit", repr(c["limit"]), "--watchdog", repr(c["watchdog"]),
                "--ramp", "1" if c["ramp"] else "0"]
        sl = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
        assert sl.stdout.readline().strip() == "ready"
        slaves.append(sl)
    return hub, ends[0], slaves


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def test_the_master_alone_against_firmware_processes_on_a_bus(tmp_path):
    """``--bus DEV``: no simulated robot; six C slaves, each its own process on the hub's
    line (their encoders read 0: nothing turns), the master on the wall clock. The run
    folder is the master's own log: measured errors, commands, link counters, timing."""
    hub, bus, slaves = _devices(tmp_path)
    try:
        p, out = _cli(tmp_path, "--bus", bus, duration="1")
        assert p.returncode in (0, 1), p.stderr
        assert "Traceback" not in p.stderr
        summary, tm, robot = load(out)
        assert robot is None
        assert summary["true_errors"].startswith("unknown")
        # It ran: the slaves answered their polls and took set-points. (The status is
        # "completed", or, on a host that lost real time, names what it lost; a loaded host
        # skips ticks, so only a few of the 101 are asked for.)
        assert tm["ticks"] >= 20
        assert tm["links"]["bus"]["master_received"] > 6 * 20
        assert tm["devices"]["0x04"]["firmware"] == "2.0.0"
        assert tm["devices"]["0x04"]["config"]["kind"] == 1.0
        data = series(out)
        # A row for every tick: the ticks the master ran hold its measured errors, those it
        # skipped (late, on a busy host) are NaN; the true errors are unknown throughout.
        assert data.size == tm["ticks"] + tm["skipped_ticks"]
        assert np.isfinite(data["e1_meas"]).sum() == tm["ticks"]
        assert np.all(np.isnan(data["e1"]))
        if summary["status"] == "completed":
            assert p.returncode == 0
        # Now one slave's process killed mid-run: the master calls it lost, stops.
        proc, out2 = _start(tmp_path, "slave_killed", "--bus", bus, duration="30")
        try:
            _ticking(proc)
            slaves[2].kill()
            _stdout, stderr = proc.communicate(timeout=120)
        finally:
            proc.kill()
        summary2, _tm, _r = load(out2)
        assert proc.returncode == 1, stderr
        assert "link lost: no answer from slave 3 for 10 ticks" in summary2["status"]
        assert _gone(str(out2)) == []
    finally:
        _stop(slaves + [hub])


# --------------------------------------------------------------------------- wall clock


def test_a_wall_clock_run_ends_honestly(tmp_path):
    """No assertion on timing (benchmarks/realtime.py measures it): the run completes, or
    says it lost real time; timing.json holds the wall-clock figures and whether the
    process got the real-time scheduler and locked memory."""
    p, out = _cli(tmp_path, "--clock", "wall", "--speed", "0.5", duration="1")
    assert p.returncode in (0, 1), p.stderr
    summary, tm, robot = load(out)
    st = summary["status"]
    assert st == "completed" or "lost real time" in st or "behind the wall clock" in st, st
    assert tm["clock"] == "wall" and tm["speed"] == 0.5
    assert tm["wall_period_s"]["p50"] is not None
    assert set(tm["realtime"]) == {"sched_fifo", "mlockall"}


@pytest.mark.parametrize("args,field", [
    (["--faults", "loss=2"], "--faults loss"),
    (["--faults", "drop=0.1"], "--faults"),
    (["--clock", "wall", "--speed", "0"], "--speed"),
    (["--reply-window", "1.5"], "--reply-window"),
    (["--retries", "50"], "--retries"),
    (["--bus", "/dev/null", "--clock", "lockstep"], "--clock"),
    (["--sensors", "/dev/null"], "--sensors"),
    (["--set", "sensors.mode=ideal"], "sensors.mode"),
])
def test_bad_input_is_one_line(tmp_path, args, field):
    p, out = _cli(tmp_path, *args)
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("omms: error")]
    assert len(lines) == 1 and field in lines[0], p.stderr
    assert "Traceback" not in p.stderr
