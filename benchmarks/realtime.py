"""Benchmarks of the control system (issues 10, 19): the wall clock, lockstep, faults, the bus.

Usage::

    python benchmarks/realtime.py [--part all|wall|loaded|lockstep|bus|faults|loss]
                                  [--duration 60] [--json benchmarks/realtime.json]
                                  [--docs docs/control-system.md]

Every run is ``omms realtime`` of the ``realistic`` scenario.

* ``wall``: ``--duration`` s on a clean link at real-time speed (``--clock wall``): the
  master's period (``min``, ``p50``, ``p99``, ``max``), missed deadlines and skipped ticks,
  the robot's lag behind the wall clock, whether the processes got SCHED_FIFO and locked
  memory, and the agreement with the offline run (max |e_i| after 10 s of both). Beside
  them the host's load: the 1-minute load average before and after, and the CPU time
  stolen by the hypervisor during the run (``/proc/stat``), which is what takes a 10 ms
  loop's timing away on a virtual machine.
* ``loaded``: ``wall`` with two other processes keeping both cores busy: what the
  real-time scheduler buys.
* ``lockstep``: the same duration in lockstep: how long it takes (wall s per simulated s)
  and that it is ``omms run`` to the bit.
* ``bus``: the byte-timed bus (``--wire bytes``) at 1,000,000 and 2,000,000 baud, lockstep:
  the bytes a tick, the polling's time, and the errors against the offline run (the
  set-points now act 1.5-5.6 ms after the tick).
* ``faults``: each fault of ``--faults`` on 20 s, lockstep (so each row repeats, on any
  machine, from the scenario's seed): what the errors become.
* ``loss``: frame loss from 5 % up, 60 s each, lockstep, until Section 5.2's bounds break.

Prints a table per part, writes the JSON, and, with ``--docs``, rewrites the blocks of the
document marked ``<!-- benchmarks/realtime.py:PART -->`` ... ``<!-- end -->`` from it (a
test, tests/test_benchmark_docs.py, checks that the document's blocks are the JSON's).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

#: Section 5.2's bounds, as docs/realistic.md holds them (mm, deg): max |e_i| after 10 s.
BOUNDS = {"e1": 0.7, "e2": 0.8, "e3": 2.3, "e4": 1.3, "e5": 0.6, "e6": 1.4}
SIGNALS = ("e1", "e2", "e3", "e4", "e5", "e6")
#: What a fault may cost against the clean link (omms.system.agreement's margin): 20 % of
#: max |e_i| after 10 s, or these floors (mm, deg), whichever is larger.
MARGIN, FLOORS = 0.20, {"e1": 0.1, "e2": 0.1, "e3": 0.05, "e4": 0.1, "e5": 0.1, "e6": 0.05}


def as_clean(row: dict, clean: dict):
    """Whether ``row``'s max |e_i| after 10 s are the clean run's within the margin (None
    if either has none)."""
    a, b = row["max_after_10s"], clean["max_after_10s"]
    if any(a[n] is None or b[n] is None for n in SIGNALS):
        return None
    return all(abs(a[n] - b[n]) <= max(MARGIN * b[n], FLOORS[n]) for n in SIGNALS)

#: The fault cases: (label, --faults SPEC).
FAULTS = (
    ("clean link", ""),
    ("loss 5 %", "loss=0.05"),
    ("loss 10 %", "loss=0.1"),
    ("bit errors 1e-4", "corrupt=1e-4"),
    ("bit errors 1e-3", "corrupt=1e-3"),
    ("frames cut short 2 %", "truncate=0.02"),
    ("garbage bursts 2 %", "garbage=0.02"),
    ("latency 0.2 ms + jitter 0.1 ms", "latency=0.0002,jitter=0.0001"),
    ("latency 1 ms", "latency=0.001"),
    ("slave 4 (joint 1) restarts at 5 s", "slave_reset=5@4"),
    ("slave 1 (wheel 1) restarts at 5 s", "slave_reset=5@1"),
    ("master stalls 0.1 s at 5 s", "master_stall=5@0.1"),
    ("sensor board stops at 5 s", "sensor_stop=5"),
    ("link cut at 5 s", "cut_at=5"),
)


def _steal() -> tuple[int, int]:
    """(steal, total) jiffies of all CPUs so far (/proc/stat), or (0, 0)."""
    try:
        with open("/proc/stat") as fh:
            f = [int(v) for v in fh.readline().split()[1:]]
        return f[7] if len(f) > 7 else 0, sum(f)
    except OSError:
        return 0, 0


def run(duration: float, out: str, **kw) -> dict:
    """One ``run_realtime``; the figures the tables show, and the host's load around it."""
    from omms import scenario as sc
    from omms.system.realtime import run_realtime
    s = sc.load("realistic")
    load0, steal0 = os.getloadavg()[0], _steal()
    t0 = time.perf_counter()
    summary = run_realtime(s, out, duration=duration, figures=False, **kw)
    wall = time.perf_counter() - t0
    steal1 = _steal()
    tm = summary["timing"]
    row = {"status": summary["status"], "wall_s": round(wall, 1),
           "load_before": round(load0, 2), "load_after": round(os.getloadavg()[0], 2),
           "steal_pct": round(100.0 * (steal1[0] - steal0[0])
                              / max(1, steal1[1] - steal0[1]), 1),
           "ticks": tm["ticks"], "skipped": tm["skipped_ticks"],
           "missed_deadlines": tm["missed_deadlines"],
           "missing": tm["missing_replies"], "stale": tm["stale_status"],
           "unanswered": tm["unanswered"], "resent": tm["links"]["bus"]["master_resent"],
           "trips_during_run": tm["watchdog_trips_during_run"],
           "polling_s": tm["polling_s"], "realtime": tm["realtime"],
           "bus": {k: tm["links"]["bus"].get(k) for k in ("lost", "corrupted", "truncated",
                                                          "garbage", "collided", "cut")}}
    if tm["clock"] == "wall":
        row["period_s"] = tm["wall_period_s"]
        row["robot_lag_max_s"] = tm["robot_lag_max_s"]
    if "wire" in tm["links"]["bus"] and tm["links"]["bus"]["wire"]["baud"]:
        b = tm["links"]["bus"]["wire"]
        row["bytes_per_tick"] = round(b["line_s"] * b["baud"] / 10 / max(1, tm["ticks"]), 1)
    ag = summary.get("agreement")
    if ag is not None:
        row["equal"] = ag["equal"]
        row["after_10s"] = {r["signal"]: {"rt": r["realtime"], "off": r["offline"],
                                          "holds": r["holds"]} for r in ag["margin"]}
    import numpy as np
    data = np.genfromtxt(os.path.join(out, "timeseries.csv"), delimiter=",", names=True)
    t = data["t"]
    late = t >= 10.0
    row["max_after_10s"] = {}
    for n in SIGNALS:
        scale = 1e3 if n in ("e1", "e2", "e4", "e5") else 180 / math.pi
        v = data[n][late] if late.any() else data[n][:0]
        row["max_after_10s"][n] = round(float(np.nanmax(np.abs(v))) * scale, 3) if v.size else None
    row["bounds_hold"] = (all(row["max_after_10s"][n] is not None
                              and row["max_after_10s"][n] <= BOUNDS[n] for n in SIGNALS)
                          if late.any() else None)
    return row


def part_wall(duration: float, tmp: str) -> dict:
    return {"duration_s": duration,
            "run": run(duration, os.path.join(tmp, "wall"), clock="wall", speed=1.0)}


def part_loaded(duration: float, tmp: str) -> dict:
    """``wall`` with both cores kept busy by two other processes (ordinary priority), with
    and without the real-time scheduler: what it buys the master and the robot."""
    import subprocess
    out = {"duration_s": duration, "hogs": 2}
    for key, rt in (("run", True), ("plain", False)):
        hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                for _ in range(2)]
        try:
            time.sleep(2.0)
            out[key] = run(duration, os.path.join(tmp, f"loaded_{key}"), clock="wall",
                           speed=1.0, realtime=rt)
        finally:
            for h in hogs:
                h.kill()
                h.wait()
    return out


def part_lockstep(duration: float, tmp: str) -> dict:
    return {"duration_s": duration, "run": run(duration, os.path.join(tmp, "lockstep"))}


def part_bus(duration: float, tmp: str) -> dict:
    return {"duration_s": duration,
            "runs": {str(b): run(duration, os.path.join(tmp, f"bus{b}"), wire="bytes", baud=b)
                     for b in (1_000_000, 2_000_000)}}


def part_faults(duration: float, tmp: str) -> dict:
    rows = []
    for i, (label, spec) in enumerate(FAULTS):
        r = run(duration, os.path.join(tmp, f"fault{i}"), faults=spec, compare=False)
        r["as_clean"] = as_clean(r, rows[0]) if rows else True
        rows.append({"label": label, "faults": spec, **r})
        print(f"  {label}: {r['status']}", file=sys.stderr)
    return {"duration_s": duration, "rows": rows}


def part_loss(duration: float, tmp: str) -> dict:
    rows = []
    for p in (0.0, 0.05, 0.1, 0.15, 0.2, 0.3):
        spec = f"loss={p:g}" if p else ""
        r = run(duration, os.path.join(tmp, f"loss{p}"), faults=spec, compare=False)
        r["as_clean"] = as_clean(r, rows[0]) if rows else True
        rows.append({"loss": p, **r})
        print(f"  loss {p:g}: {r['status']} {r['max_after_10s']}", file=sys.stderr)
        if r["as_clean"] is not True:
            break
    return {"duration_s": duration, "rows": rows}


PARTS = {"wall": (part_wall, 60.0), "loaded": (part_loaded, 60.0),
         "lockstep": (part_lockstep, 60.0), "bus": (part_bus, 20.0),
         "faults": (part_faults, 20.0), "loss": (part_loss, 60.0)}


# --------------------------------------------------------------------------- tables


def _ms(v) -> str:
    return "-" if v is None else f"{v * 1e3:.2f}"


def _errs(r) -> str:
    m = r["max_after_10s"]
    return " | ".join("-" if m[n] is None else f"{m[n]:.3g}" for n in SIGNALS)


def table_wall(d: dict) -> str:
    r = d["run"]
    p = r["period_s"]
    rt = r["realtime"]
    lines = [f"`python benchmarks/realtime.py --part wall` ({d['_date']}, {d['_machine']}): "
             f"{d['duration_s']:g} s at speed 1, the analytic robot, a clean link. Host: "
             f"1-minute load {r['load_before']:g} before, {r['load_after']:g} after; "
             f"{r['steal_pct']:g} % of the CPU time stolen by the hypervisor during the run. "
             f"SCHED_FIFO: {'granted' if rt['sched_fifo'] is True else rt['sched_fifo']}; "
             f"mlockall: {'granted' if rt['mlockall'] is True else rt['mlockall']}.", "",
             "| | min | p50 | p99 | max |", "|---|---|---|---|---|",
             f"| master period (ms) | {_ms(p['min'])} | {_ms(p['p50'])} | {_ms(p['p99'])} | "
             f"{_ms(p['max'])} |",
             f"| polling, SYNC to the last STATUS (ms) | {_ms(r['polling_s']['min'])} | "
             f"{_ms(r['polling_s']['p50'])} | {_ms(r['polling_s']['p99'])} | "
             f"{_ms(r['polling_s']['max'])} |", "",
             f"Status: {r['status']}. Ticks {r['ticks']}, skipped {r['skipped']}, missed "
             f"deadlines {r['missed_deadlines']}; STATUS missing {r['missing']['status']} of "
             f"{6 * r['ticks']}, requests asked again {r['resent']}; the robot at most "
             f"{(r['robot_lag_max_s'] or 0) * 1e3:.1f} ms behind the wall clock; watchdog trips "
             f"during the run {r['trips_during_run']}."]
    if r.get("after_10s"):
        lines += ["", "| max \\|e\\| after 10 s | " + " | ".join(SIGNALS) + " |",
                  "|---" * 7 + "|",
                  "| wall clock | " + " | ".join(f"{r['after_10s'][n]['rt']:.3g}" for n in SIGNALS)
                  + " |",
                  "| offline (`omms run`) | " + " | ".join(f"{r['after_10s'][n]['off']:.3g}"
                                                        for n in SIGNALS) + " |"]
    return "\n".join(lines) + "\n"


def table_loaded(d: dict) -> str:
    lines = [f"`python benchmarks/realtime.py --part loaded` ({d['_date']}): the same, with "
             f"{d['hogs']} other processes keeping both cores busy, with the real-time "
             "scheduler and without it (`realtime=False`):", "",
             "| | load before / after | stolen | period p50 / p99 / max (ms) | skipped | "
             "missed deadlines | STATUS missing | robot behind (ms) | e1, e4 after 10 s (mm) "
             "| status |", "|---" * 10 + "|"]
    for key, label in (("run", "SCHED_FIFO + mlockall"), ("plain", "ordinary processes")):
        r = d.get(key)
        if r is None:
            continue
        p = r["period_s"]
        m = r["max_after_10s"]
        st = r["status"] if len(r["status"]) < 60 else r["status"][:57] + "..."
        lines.append(f"| {label} | {r['load_before']:g} / {r['load_after']:g} | "
                     f"{r['steal_pct']:g} % | {_ms(p['p50'])} / {_ms(p['p99'])} / "
                     f"{_ms(p['max'])} | {r['skipped']} | {r['missed_deadlines']} | "
                     f"{r['missing']['status']} | {(r['robot_lag_max_s'] or 0) * 1e3:.1f} | "
                     f"{m['e1']:g}, {m['e4']:g} | {st} |")
    return "\n".join(lines) + "\n"


def table_lockstep(d: dict) -> str:
    r = d["run"]
    eq = r.get("equal", {})
    return (f"`python benchmarks/realtime.py --part lockstep` ({d['_date']}): {d['duration_s']:g} "
            f"s of `realistic` in lockstep took {r['wall_s']:g} s of the wall clock "
            f"({r['wall_s'] / d['duration_s']:.2f} s a simulated second, the offline run "
            f"for the agreement included; 1-minute load {r['load_before']:g}); "
            f"{eq.get('identical_columns')} of {eq.get('columns')} columns identical to "
            f"`omms run`'s (worst difference {eq.get('worst', float('nan')):.3g} of a "
            f"column's scale).\n")


def table_bus(d: dict) -> str:
    lines = [f"`python benchmarks/realtime.py --part bus` ({d['_date']}): {d['duration_s']:g} s, "
             "lockstep, `--wire bytes`. max \\|e\\| after 10 s (mm, deg), and the largest "
             "difference from the offline run over the run after 0.5 s is in agreement.md.", "",
             "| baud | bytes a tick | polling (ms, p50) | collisions | " + " | ".join(SIGNALS)
             + " | status |", "|---" * 11 + "|"]
    for baud, r in d["runs"].items():
        lines.append(f"| {int(baud):,} | {r['bytes_per_tick']:g} | "
                     f"{_ms(r['polling_s']['p50'])} | {r['bus']['collided']} | {_errs(r)} | "
                     f"{r['status']} |")
    return "\n".join(lines) + "\n"


def table_faults(d: dict) -> str:
    lines = [f"`python benchmarks/realtime.py --part faults` ({d['_date']}): {d['duration_s']:g} s "
             "of `realistic` each, lockstep (each row repeats from the scenario's seed), the "
             "analytic robot. max \\|e\\| after 10 s (mm, deg); *as clean*: all six within 20 % "
             "(or 0.1 mm, 0.05 deg) of the clean link's, the margin of agreement.md. (The clean "
             "link itself is outside Section 5.2's e1 and e2: `realistic` places the robot on "
             "its rail by hand, docs/tuning.md.)", "",
             "| fault | " + " | ".join(SIGNALS) + " | STATUS missing | asked again | "
             "watchdog trips in the run | as clean | status |", "|---" * 12 + "|"]
    for r in d["rows"]:
        hold = {True: "yes", False: "no", None: "-"}[r.get("as_clean")]
        st = r["status"] if len(r["status"]) < 70 else r["status"][:67] + "..."
        lines.append(f"| {r['label']} | {_errs(r)} | {r['missing']['status']} | {r['resent']} | "
                     f"{r['trips_during_run']} | {hold} | {st} |")
    return "\n".join(lines) + "\n"


def table_loss(d: dict) -> str:
    lines = [f"`python benchmarks/realtime.py --part loss` ({d['_date']}): {d['duration_s']:g} s "
             "each, lockstep, frame loss rising until the errors leave the clean link's margin. "
             "max \\|e\\| after 10 s (mm, deg):", "",
             "| loss | " + " | ".join(SIGNALS) + " | STATUS missing | asked again | as clean |",
             "|---" * 10 + "|"]
    for r in d["rows"]:
        hold = {True: "yes", False: "no", None: "-"}[r.get("as_clean")]
        lines.append(f"| {r['loss']:.0%} | {_errs(r)} | {r['missing']['status']} | "
                     f"{r['resent']} | {hold} |")
    return "\n".join(lines) + "\n"


TABLES = {"wall": table_wall, "loaded": table_loaded, "lockstep": table_lockstep,
          "bus": table_bus,
          "faults": table_faults, "loss": table_loss}


def blocks(results: dict) -> dict:
    """The markdown of each part in ``results`` (the JSON), by part name."""
    return {name: TABLES[name](d) for name, d in results.items() if name in TABLES}


MARK = re.compile(r"(<!-- benchmarks/realtime\.py:(\w+) -->\n)(.*?)(<!-- end -->)", re.S)


def write_docs(path: str, results: dict) -> int:
    """Rewrite the marked blocks of ``path`` from ``results``; returns how many."""
    with open(path) as fh:
        text = fh.read()
    got = blocks(results)
    n = 0

    def sub(m):
        nonlocal n
        if m.group(2) not in got:
            return m.group(0)
        n += 1
        return m.group(1) + got[m.group(2)] + m.group(4)
    text = MARK.sub(sub, text)
    with open(path, "w") as fh:
        fh.write(text)
    return n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default="all", choices=("all", *PARTS))
    ap.add_argument("--duration", type=float, help="s of each run (default: the part's)")
    ap.add_argument("--json", default=os.path.join(HERE, "realtime.json"))
    ap.add_argument("--docs", help="rewrite this document's marked blocks from the JSON")
    args = ap.parse_args(argv)
    try:
        with open(args.json) as fh:
            results = json.load(fh)
    except (OSError, ValueError):
        results = {}
    results = {k: v for k, v in results.items() if k in PARTS}
    names = list(PARTS) if args.part == "all" else [args.part]
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            fn, default = PARTS[name]
            print(f"part {name}", file=sys.stderr)
            d = fn(args.duration or default, tmp)
            d["_date"] = time.strftime("%Y-%m-%d")
            d["_machine"] = f"{os.cpu_count()} cores, {platform.machine()}"
            results[name] = d
            print(TABLES[name](d))
    with open(args.json, "w") as fh:
        json.dump(results, fh, indent=1)
        fh.write("\n")
    if args.docs:
        print(f"{write_docs(args.docs, results)} blocks of {args.docs} rewritten",
              file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
