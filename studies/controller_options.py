"""Causal definitions of the quantities the paper leaves undefined, and the gain mapping.

Runs the paper scenario (first DURATION s: the first straight, the first arc
and its junctions) with each candidate and prints the errors after the
transient.  Usage: python studies/controller_options.py [DURATION] [MODE...] [--duration S]
"""
import sys

import numpy as np

import omms
from common import duration

DURATION = duration(None)
DURATION = DURATION or (float(sys.argv[1]) if len(sys.argv) > 1 else 80.0)
CASES = [
    ("paper default", []),
    ("theta_dd_d = zero", ['controller.theta_dd_d="zero"']),
    ("qdd_ref = difference", ['controller.qdd_ref="difference"']),
    ("qdd_ref = zero", ['controller.qdd_ref="zero"']),
    ("omega_dot = difference", ['controller.omega_dot="difference"']),
    ("omega_dot = zero", ['controller.omega_dot="zero"']),
    ("phi_dot_E = measured", ['controller.phi_dot_E="measured"']),
    ("switching = sign", ['controller.switching="sign"']),
    ("gains: P=0.3, Pv=0.2 (swapped)", ["controller.gains.P=[0.3,0.3,0.3]", "controller.gains.Pv=[0.2,0.2,0.2]"]),
    ("gains: P=Pv=0.3", ["controller.gains.P=[0.3,0.3,0.3]", "controller.gains.Pv=[0.3,0.3,0.3]"]),
    ("gains: P=Pv=0.2", ["controller.gains.P=[0.2,0.2,0.2]", "controller.gains.Pv=[0.2,0.2,0.2]"]),
    ("dt_control = 1 ms", ["sim.dt_control=0.001", "sim.substeps=1"]),
    ("no arm torque disturbance", ["disturbance.tau_amplitude=[0,0,0]"]),
]
MODES = sys.argv[2:] or ["known", "unknown"]


def row(label, r):
    late = r.t >= 10.0
    if not late.any():  # stopped during the transient: report what there is
        late = r.t >= 0.0
    mm = lambda n: 1e3 * np.abs(r[n][late]).max()
    dg = lambda n: np.degrees(np.abs(r[n][late]).max())
    u = max(np.abs(r[f"u{i}"][late]).max() for i in (1, 2, 3))
    tau = max(np.abs(r[f"tau{i}"][late]).max() for i in (1, 2, 3))
    tv = sum(np.abs(np.diff(r[f"u{i}"])).sum() for i in (1, 2, 3)) / r.t[-1]
    return (f"{label:<32} {mm('e1'):8.3f} {mm('e2'):8.3f} {dg('e3'):8.3f} {mm('e4'):8.3f} "
            f"{mm('e5'):8.3f} {dg('e6'):8.3f} {u:8.1f} {tau:7.3f} {tv:9.0f}  {r.status}")


for mode in MODES:
    print(f"\ndisturbance {mode}, first {DURATION:g} s, max |.| for t >= 10 s")
    print(f"{'case':<32} {'e1 mm':>8} {'e2 mm':>8} {'e3 deg':>8} {'e4 mm':>8} {'e5 mm':>8} "
          f"{'e6 deg':>8} {'u V':>8} {'tau Nm':>7} {'TV(u) V/s':>9}")
    for label, sets in CASES:
        s = omms.load("paper", sets + [f'controller.disturbance="{mode}"'])
        print(row(label, omms.simulate(s, duration=DURATION)), flush=True)
