"""What each assumption costs: Section 5.2's bounds, true and as measured, per start procedure
and with slipping wheels (issue 13).

Usage: python studies/calibration.py [SCENARIO] [SEEDS] [--duration S]
Runs SCENARIO (default: realistic_ideal_calibration, i.e. `realistic` with the robot
starting exactly where it believes) with seeds 0..SEEDS-1 (default 3) under each start
procedure of omms.sensors.calibration, and prints the worst max |e| after 10 s of each
error, true and as the controller measured it (e*_meas), with the paper's bounds
(docs/sensors.md, "Calibration"; docs/realistic.md).
"""
import sys

import omms
from omms.sim import experiment
from omms import scenario as sc

from common import duration

POTS = ["sensors.joint.linearity=0.0025", "sensors.calibration.pot_offset_sd_deg=1.0"]
#: The slip of examples/realistic_slip.toml (omms.model.wheels): the odometry drifts.
SLIP = ["robot.wheels.radius_error=0.0015", "robot.wheels.radius_error_sd=0.001",
        "robot.wheels.ripple=0.0014", "robot.wheels.rollers=6", "robot.wheels.creep=0.0667",
        "robot.wheels.axial_creep_sd=0.002"]
PROCEDURES = {
    "ideal (before issue 13)": [],
    "pots as mounted: 1 deg, 0.25 %": POTS,
    "joints homed in a fixture": POTS + ["sensors.calibration.joints='fixture'"],
    "placed by hand: 2 mm, 0.3 deg": ["sensors.calibration.start_sd_mm=2.0",
                                      "sensors.calibration.start_heading_sd_deg=0.3"],
    "docking fixture: 0.2 mm, 0.05 deg": ["sensors.calibration.start_sd_mm=0.2",
                                          "sensors.calibration.start_heading_sd_deg=0.05"],
    "wheels slip (examples/realistic_slip)": SLIP,
    "realistic's default (hand, homed)": POTS + [
        "sensors.calibration.joints='fixture'", "sensors.calibration.start_sd_mm=2.0",
        "sensors.calibration.start_heading_sd_deg=0.3"],
    "realistic's default and slip": SLIP + POTS + [
        "sensors.calibration.joints='fixture'", "sensors.calibration.start_sd_mm=2.0",
        "sensors.calibration.start_heading_sd_deg=0.3"],
}


def worst(name: str, seeds: int, duration=0.0) -> dict:
    """{procedure: {signal: (true, measured)}}: the worst max |e| after 10 s over seeds
    0..seeds-1 of ``name`` under each of PROCEDURES (mm for e1, e2, e4, e5; deg for e3, e6)."""
    out = {}
    signals = [b[0] for b in experiment.PAPER_BOUNDS[:6]]
    for label, sets in PROCEDURES.items():
        w = {s: [0.0, 0.0] for s in signals}
        for seed in range(seeds):
            scen = sc.load(name, sets + [f"seed={seed}", "sim.stop_on_lost=false"])
            rows = experiment.bounds_table(omms.simulate(scen, duration=duration), after=10.0) \
                or experiment.bounds_table(omms.simulate(scen, duration=max(duration, 11.0)))
            for r in rows:
                w[r["signal"]][0] = max(w[r["signal"]][0], r["true"])
                w[r["signal"]][1] = max(w[r["signal"]][1], r["measured"])
        out[label] = {s: tuple(v) for s, v in w.items()}
    return out


if __name__ == "__main__":
    DURATION = duration(0.0)    # s per run; 0: the whole path
    name = sys.argv[1] if len(sys.argv) > 1 else "realistic_ideal_calibration"
    seeds = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    print(f"scenario {name}, seeds 0..{seeds - 1}, worst max |e| after 10 s: true / measured")
    signals = [b[0] for b in experiment.PAPER_BOUNDS[:6]]
    print(f"{'procedure':<36}" + "".join(f"{s:>15}" for s in signals))
    print(f"{'paper bound':<36}" + "".join(f"{b[1]:>15g}" for b in experiment.PAPER_BOUNDS[:6]))
    for label, row in worst(name, seeds, DURATION).items():
        print(f"{label:<36}" + "".join(f"{t:>8.3g} /{m:>5.2g}" for t, m in row.values()),
              flush=True)
    print("(mm for e1, e2, e4, e5; deg for e3, e6)")
