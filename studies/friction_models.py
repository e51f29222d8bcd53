"""Which friction model of Eq. 14 reproduces the ranges of Figs. 10-12?

The paper reports f_1d, f_2d, f_3d within +-8 N, +-8 N, +-2.16 N m over the full
run (f_Mi up to 4 N, f_Ai up to 3 N).  Runs the paper scenario with every
friction model, with and without the axle-direction forces f_A, and prints
max |f_d| per component.  Usage: python studies/friction_models.py [--duration S]
"""
import itertools

import numpy as np

import omms
from omms.model.disturbance import FRICTION_MODELS

from common import duration

DURATION = duration(None)   # s; None: the whole path

print(f"{'friction':<10} {'axial':<6} {'max|fd1| N':>11} {'max|fd2| N':>11} {'max|fd3| Nm':>12}"
      f" {'max|e1| mm':>11} {'max|e3| deg':>11}")
for model, axial in itertools.product(FRICTION_MODELS, (False, True)):
    if model == "none" and axial:
        continue
    s = omms.load("paper", [f'disturbance.friction="{model}"', f"disturbance.axial={str(axial).lower()}"])
    r = omms.simulate(s, duration=DURATION)
    late = r.t >= min(10.0, 0.5 * r.t[-1])   # after the transient (a short run: its second half)
    print(f"{model:<10} {str(axial):<6} {np.abs(r['fd1']).max():11.3f} {np.abs(r['fd2']).max():11.3f}"
          f" {np.abs(r['fd3']).max():12.3f} {1e3*np.abs(r['e1'][late]).max():11.3f}"
          f" {np.degrees(np.abs(r['e3'][late]).max()):11.3f}  {r.status}")
print("paper      -      8.000       8.000        2.160")
