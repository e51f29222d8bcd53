"""Why the paper's loop diverges on the coupled robot, and what makes it run.

Usage: python studies/twin_coupling.py [DURATION_S] [--duration S]

Runs the paper scenario (disturbance known, Table 1's motors, no limits) for
DURATION_S (default 60 s) on:

* the MuJoCo twin as it is (``experiment``), and with single changes that isolate
  the cause: joint 1's motor reacting against the world instead of the platform
  (``twin.motor_reaction = false``, a diagnostic), a platform with four times
  Table 1's yaw inertia, the capsule wheels;
* the analytic plant with the coupling (``robot.coupled = true``);
* with the coupling in the controller's model too (``controller.coupling = model``),
  on the twin, the coupled analytic plant and the decoupled one.

Prints each run's status and max |e| after 10 s (mm, deg).
"""
import math
import sys

import numpy as np

import omms
from omms.sim import simulation

from common import duration as duration_option

duration = duration_option(None) or (float(sys.argv[1]) if len(sys.argv) > 1 else 60.0)
CASES = [
    ("paper, analytic (Eqs. 12, 18)", "paper", []),
    ("paper on the twin (experiment)", "experiment", []),
    ("  joint 1's motor reacts on the world", "experiment", ["twin.motor_reaction=false"]),
    ("  platform yaw inertia x 4", "experiment", ["robot.platform.I=0.76",
                                                  "model.robot.platform.I=0.76"]),
    ("  motor reaction off, capsule wheels", "experiment",
     ["twin.motor_reaction=false", "twin.wheel_model=capsule"]),
    ("paper, analytic, coupled plant", "paper", ["robot.coupled=true"]),
    ("coupling in the model, twin (experiment_coupled)", "experiment_coupled", []),
    ("  capsule wheels", "experiment_coupled", ["twin.wheel_model=capsule"]),
    ("coupling in the model, analytic coupled plant", "experiment_coupled", ["plant=analytic"]),
    ("coupling in the model, analytic decoupled plant", "paper", ["controller.coupling=model"]),
]
SCALE = {"e1": 1e3, "e2": 1e3, "e3": 180 / math.pi, "e4": 1e3, "e5": 1e3, "e6": 180 / math.pi}

print(f"paper loop, {duration:g} s; max |e| after 10 s (mm, mm, deg, mm, mm, deg)")
print(f"{'case':<52} {'status':<32}" + "".join(f"{e:>8}" for e in SCALE))
for label, name, sets in CASES:
    r = simulation.simulate(omms.load(name, sets), duration=duration)
    sel = r.t > 10.0
    cells = "".join(f"{np.abs(r[e][sel]).max() * f:8.2f}" if sel.any() else f"{'-':>8}"
                    for e, f in SCALE.items())
    print(f"{label:<52} {r.status[:32]:<32}{cells}", flush=True)
