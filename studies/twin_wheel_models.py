"""The twin's wheel models side by side: what the rollers cost and what the capsule loses.

Usage: python studies/twin_wheel_models.py [DURATION_S] [--duration S]

For each wheel model (``twin.wheel_model``: six rollers per wheel, or one capsule with
anisotropic contact friction) and MuJoCo step (``twin.timestep``), prints

* open loop: the platform twist that constant voltages give, against Eqs. 5-12
  (straight, sideways, rotation; mean over 1-3 s), its jitter (standard deviation)
  and the ripple of the platform's height (the rolling radius), and the cost of one
  MuJoCo step (best of three, in this process);
* closed loop: ``experiment_realistic`` over DURATION_S (default: the whole path):
  the real-time factor, max |e| after 10 s, max |twin - analytic simulation| (the
  Section 5.2 measure) and max |this twin - rollers at 1 ms| (what the model loses).
"""
import math
import sys
import time

import mujoco
import numpy as np

import omms
from omms.sim import simulation
from omms.kernels.platform import wheel_directions, wheel_matrix
from omms.kernels.records import COLUMNS
from omms.twin.model import TwinSpec, build_mjcf

from common import duration as duration_option

VARIANTS = [("rollers", 0.001), ("rollers", 0.002), ("capsule", 0.001), ("capsule", 0.002),
            ("capsule", 0.005)]
TWISTS = {"straight": (0.05, 0.0, 0.0), "sideways": (0.0, 0.05, 0.0), "rotation": (0.0, 0.0, 0.3)}
ERRORS = {"e1": 1e3, "e2": 1e3, "e3": 180 / math.pi, "e4": 1e3, "e5": 1e3, "e6": 180 / math.pi}
duration = duration_option(None) or (float(sys.argv[1]) if len(sys.argv) > 1 else None)
# Open loop: settle for 0.3 s, then average over [T_OPEN / 3, T_OPEN] (shorter for a short run).
T_OPEN = 3.0 if duration is None else min(3.0, max(duration, 0.3))


def open_loop(robot, spec):
    m = mujoco.MjModel.from_xml_string(build_mjcf(robot, spec))
    p = robot.platform
    rows, cost = {}, []
    for name, twist in TWISTS.items():
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        for _ in range(int(0.3 / spec.timestep)):
            mujoco.mj_step(m, d)
        z = np.array(wheel_matrix(*wheel_directions(0.0), p.L)).reshape(3, 3) @ np.array(twist) / p.r
        d.ctrl[:3] = p.beta_eff * p.r * z / p.alpha_eff   # Eq. 11 with no net rim force
        seen = []
        t0 = time.perf_counter()
        for i in range(int(T_OPEN / spec.timestep)):
            mujoco.mj_step(m, d)
            if i * spec.timestep >= T_OPEN / 3:
                seen.append((d.qvel[0], d.qvel[1], d.qvel[5], d.qpos[2]))
        cost.append((time.perf_counter() - t0) / (T_OPEN / spec.timestep))
        s = np.array(seen)
        rows[name] = (s[:, :3].mean(axis=0), s[:, :3].std(axis=0), np.ptp(s[:, 3]))
    return rows, min(cost)


def max_after(data, col, t0=10.0):
    sel = data[:, 0] > t0
    return np.abs(data[sel, COLUMNS.index(col)]).max()


robot = omms.load("paper", ["robot.platform.motor_constants=physical"]).robot
print("open loop: twist (vx, vy in m/s, wz in rad/s), mean over 1-3 s; error relative to the "
      "commanded speed (wz weighed by L)")
print(f"{'model':<8} {'step':>6} {'twist':<9} {'mean':>26} {'error %':>8} {'jitter (std)':>26} "
      f"{'height ripple mm':>17} {'us/step':>8}")
for wm, h in VARIANTS:
    rows, cost = open_loop(robot, TwinSpec(wheel_model=wm, timestep=h))
    for name, (mean, std, ripple) in rows.items():
        want = np.array(TWISTS[name])
        w = np.array([1.0, 1.0, robot.platform.L])
        err = 100 * np.abs((mean - want) * w).max() / np.abs(want * w).max()
        print(f"{wm:<8} {h * 1e3:4.0f}ms {name:<9} {np.array2string(mean, precision=5):>26} "
              f"{err:8.2f} {np.array2string(std, precision=5):>26} {ripple * 1e3:17.3f} "
              f"{cost * 1e6:8.1f}")

print()
print("closed loop: experiment_realistic" + (f", {duration:g} s" if duration else ", full path")
      + "; max after 10 s")
sim = simulation.simulate(omms.load("experiment_realistic", ["plant=analytic"]), duration=duration)
base = None
hdr = "  ".join(f"{e:>20}" for e in ERRORS)
print(f"{'model':<8} {'step':>6} {'status':<10} {'wall s':>7} {'RTF':>6}  "
      f"each: max|e| / vs sim / vs rollers 1 ms\n{'':<42}{hdr}")
for wm, h in VARIANTS:
    sc = omms.load("experiment_realistic", [f"twin.wheel_model={wm}", f"twin.timestep={h}"])
    simulation.simulate(sc, duration=0.5)    # warm the kernels
    t0 = time.perf_counter()
    r = simulation.simulate(sc, duration=duration)
    wall = time.perf_counter() - t0
    if base is None:
        base = r.data
    n = min(len(r.data), len(sim.data), len(base))
    cells = []
    for e, f in ERRORS.items():
        c = COLUMNS.index(e)
        sel = r.data[:n, 0] > min(10.0, 0.5 * r.data[n - 1, 0])   # a short run: its second half
        own = np.abs(r.data[:n][sel, c]).max() * f
        vs_sim = np.abs(r.data[:n][sel, c] - sim.data[:n][sel, c]).max() * f
        vs_base = np.abs(r.data[:n][sel, c] - base[:n][sel, c]).max() * f
        cells.append(f"{own:6.3f}/{vs_sim:6.3f}/{vs_base:6.3f}")
    t_end = r.data[-1, 0]
    print(f"{wm:<8} {h * 1e3:4.0f}ms {r.status[:10]:<10} {wall:7.1f} {t_end / wall:6.1f}  "
          + "  ".join(f"{c:>20}" for c in cells), flush=True)
