"""All nine of Section 5.2's bounds on the MuJoCo twin, over held-out seeds (issue 14, item 2).

Usage: python studies/twin_nine_bounds.py [RUNS] [--seed S] [--workers W] [--plain]
                                           [--duration S]

Runs ``examples/experiment_hardware_tape.toml`` (the robot's own sensors and the tape
along the rail) with the tape's zero laid to 0.05 mm and the joints' homing fixture held
to 0.02 deg (docs/tuning.md), on RUNS seeds (default 20) from S (default 3), each run
judged as ``omms tune`` judges it (omms.tune.run_metrics): the true e1..e6 after 10 s
over their bounds, and the joint angles theta1..3 against the analytic plant on the same
seed and scenario over theirs. ``--plain`` runs the example as it is (tape zero 0.2 mm,
fixture 0.05 deg). Prints per bound the worst ratio and on how many seeds it holds.
"""
import os
import sys

import omms
from omms import batch
from omms.tune import BOUNDS, JOINT_BOUNDS, TrialRun, measure

from common import duration as duration_option

HERE = os.path.dirname(os.path.abspath(__file__))
TAPE = os.path.join(HERE, "..", "examples", "experiment_hardware_tape.toml")
TIGHT = ["sensors.tape.zero_sd_mm=0.05", "sensors.calibration.fixture_sd_deg=0.02"]


def _opt(name, default, kind=int):
    if name in sys.argv:
        i = sys.argv.index(name)
        v = kind(sys.argv[i + 1])
        del sys.argv[i:i + 2]
        return v
    return default


def main():
    duration = duration_option(None)
    seed = _opt("--seed", 3)
    workers = _opt("--workers", 2)
    plain = "--plain" in sys.argv
    if plain:
        sys.argv.remove("--plain")
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    base = omms.load(TAPE, [] if plain else TIGHT)
    jobs = [TrialRun(scenario=omms.load(TAPE, ([] if plain else TIGHT) + [f"seed={seed + i}"]),
                     run=i, drawn={}, duration=duration,
                     transient=10.0 if duration is None or duration > 10.0 else 0.0)
            for i in range(runs)]
    rows = sorted(batch.execute(jobs, workers, fn=measure), key=lambda r: r["seed"])
    bad = [r for r in rows if r["status"] != "completed"]
    print(f"{base.name}{'' if plain else ' (' + ', '.join(TIGHT) + ')'}: seeds "
          f"{seed}..{seed + runs - 1}, {len(rows) - len(bad)} of {runs} completed")
    for r in bad:
        print(f"  seed {r['seed']}: {r['status']}")
    ok = [r for r in rows if r["status"] == "completed"]
    print(f"{'bound':8s} {'X':>6s} {'worst ratio':>12s} {'worst':>9s}  holds on")
    for name, bound, scale, unit in BOUNDS + JOINT_BOUNDS:
        ratios = [r[f"{name}_ratio"] for r in ok]
        worst = max(ratios) if ratios else float("nan")
        held = sum(x <= 1.0 for x in ratios)
        print(f"{name:8s} {bound:6.2f} {worst:12.3f} {worst * bound:7.3f} {unit:3s} "
              f"{held} of {len(ok)}")


if __name__ == "__main__":
    main()
