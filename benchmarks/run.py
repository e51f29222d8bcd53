"""Benchmarks of the simulation engines, measured as ratios in one process.

Usage::

    python benchmarks/run.py [--quick] [--baseline REV] [--json benchmarks/results.json]

Prints a table and writes JSON with, per engine: the wall time of the paper
scenario after warm-up, control steps per second, real-time factor, and the
compiled/reference ratio; the compiled engine's first-call time with a cold
and a warm cache (fresh processes); batch throughput (full paper runs per
minute on all cores); peak memory of one run; and an estimate of the floor
(floating-point operations per control step against this machine's measured
scalar speed); a Python law (examples/pd_law.py, and the paper's law through the
law contract) over the whole path; what a batch row costs besides its run; the MuJoCo
twin's real-time factors. ``--quick`` shortens the reference measurement to a 20 s run
(the ratio is per control step either way). ``--baseline REV`` also times the paper run
of git revision REV, in fresh processes alternating with this checkout's (the machine's
speed drifts; alternating cancels it), and reports the ratio.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import omms
from omms import scenario as sc

HERE = os.path.dirname(os.path.abspath(__file__))


def time_run(engine: str, duration: float | None, repeat: int) -> tuple[float, int]:
    """Median wall time (s) of ``repeat`` runs after one warm-up, and the steps per run."""
    s = sc.load("paper", [f"engine={engine}"])
    r = omms.simulate(s, duration=duration if engine == "reference" else 1.0)  # warm-up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = omms.simulate(s, duration=duration)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), r.t.size


def first_call(cache_dir: str | None) -> float:
    """Seconds for a fresh process to import omms and run 1 s of the compiled engine."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["OMMS_CACHE_DIR"] = cache_dir
    code = ("import time; t0 = time.perf_counter(); import omms; "
            "omms.simulate(omms.load('paper'), duration=1.0); "
            "print(time.perf_counter() - t0)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return float(out.stdout.strip().splitlines()[-1])


def python_law(duration: float | None) -> dict:
    """Wall time (s) of the paper path with a Python law: examples/pd_law.py and PaperLaw."""
    from omms.sim import laws
    root = os.path.dirname(HERE)
    out = {}
    s = sc.load("paper", [f"controller.law={os.path.join(root, 'examples', 'pd_law.py')}:PDLaw"])
    for key, scen, law in (("pd_law.py:PDLaw", s, None),
                           ("omms.sim.laws.PaperLaw", sc.load("paper"), laws.PaperLaw())):
        omms.simulate(scen, duration=1.0, law=law)      # warm-up (compiles the Python path)
        t0 = time.perf_counter()
        r = omms.simulate(scen, duration=duration, law=law)
        out[key] = {"wall_s": time.perf_counter() - t0, "sim_s": float(r.t[-1]),
                    "status": r.status}
    return out


def row_overhead(repeat: int = 9) -> dict:
    """Median ms of a batch row (omms.batch.run_one) and of its run alone, same process."""
    from omms.batch import run_one
    s = sc.load("paper")
    run_one(s, 0, {})
    rows, runs = [], []
    for i in range(repeat):
        t0 = time.perf_counter()
        run_one(s, i, {})
        rows.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        omms.simulate(s)
        runs.append(time.perf_counter() - t0)
    row, run = statistics.median(rows), statistics.median(runs)
    return {"row_ms": 1e3 * row, "run_ms": 1e3 * run, "overhead_ms": 1e3 * (row - run)}


_AB_CODE = ("import omms, time, statistics; s = omms.load('paper'); "
            "omms.simulate(s, duration=1.0); ts = []\n"
            "for i in range(9):\n"
            "    t0 = time.perf_counter(); omms.simulate(s); ts.append(time.perf_counter() - t0)\n"
            "print(statistics.median(ts))")


def baseline(rev: str, rounds: int = 4) -> dict:
    """The paper run of git revision ``rev`` against this checkout's, alternating processes."""
    root = os.path.dirname(HERE)
    with tempfile.TemporaryDirectory() as d:
        wt = os.path.join(d, "baseline")
        subprocess.run(["git", "-C", root, "worktree", "add", "--detach", wt, rev], check=True,
                       capture_output=True)
        try:
            envs = {"baseline": dict(os.environ, PYTHONPATH=os.path.join(wt, "src"),
                                     OMMS_CACHE_DIR=os.path.join(d, "cache")),
                    "this": dict(os.environ, PYTHONPATH=os.path.join(root, "src"))}
            times = {k: [] for k in envs}
            for key, env in envs.items():        # compile both first
                subprocess.run([sys.executable, "-c", "import omms; omms.simulate("
                                "omms.load('paper'), duration=0.1)"], env=env, check=True,
                               capture_output=True)
            for _ in range(rounds):
                for key, env in envs.items():
                    out = subprocess.run([sys.executable, "-c", _AB_CODE], env=env, check=True,
                                         capture_output=True, text=True, cwd=d)
                    times[key].append(float(out.stdout.strip().splitlines()[-1]))
        finally:
            subprocess.run(["git", "-C", root, "worktree", "remove", "--force", wt],
                           capture_output=True)
    b, t = statistics.median(times["baseline"]), statistics.median(times["this"])
    return {"rev": rev, "baseline_ms": 1e3 * b, "this_ms": 1e3 * t, "ratio_this_over_baseline":
            t / b, "rounds_ms": {k: [1e3 * v for v in vs] for k, vs in times.items()}}


def peak_memory_mb() -> float:
    """Peak resident memory (MB) of a fresh process running the full paper scenario."""
    code = ("import resource, omms; omms.simulate(omms.load('paper')); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def batch_throughput(n_runs: int) -> float:
    """Full paper runs per minute with all cores (local processes)."""
    from omms.batch import run_batch
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run_batch(sc.load("paper"), n_runs, d, workers=os.cpu_count())
        return 60.0 * n_runs / (time.perf_counter() - t0)


def scalar_flops() -> float:
    """Measured scalar double-precision speed of compiled code (dependent FMA-like chain), flop/s."""
    import numba

    @numba.njit(cache=False)
    def chain(n, a, b):
        x0 = x1 = x2 = x3 = 1.0
        for _ in range(n):
            x0 = x0 * a + b
            x1 = x1 * a + b
            x2 = x2 * a + b
            x3 = x3 * a + b
        return x0 + x1 + x2 + x3
    chain(10, 0.999, 1e-3)
    n = 20_000_000
    t0 = time.perf_counter()
    chain(n, 0.999, 1e-3)
    return 8.0 * n / (time.perf_counter() - t0)


# Operation count per control step, by hand from the source (adds, multiplies,
# divides; a sin or cos counted as 20 flops): plant_rhs_t about 280 flops + 8
# sines and cosines (= 440), times 4 stages times `substeps`; the controller
# step about 700 flops + 20 sines and cosines (= 1100); RK4 bookkeeping about
# 60 per stage (the stage sums over 15 states).
def flops_per_step(substeps: int) -> int:
    return substeps * 4 * (440 + 60) + 1100


def twin_rtf(duration) -> dict:
    """Real-time factor of the MuJoCo twin in the loop (issue 4), per wheel model and step;
    ``duration`` None runs the whole path. Needs ``mujoco`` (the ``twin`` extra)."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return {}
    out = {}
    cases = {"experiment_realistic (rollers, 1 ms)": ("experiment_realistic", []),
             "experiment_realistic (rollers, 2 ms)": ("experiment_realistic",
                                                      ["twin.timestep=0.002"]),
             "experiment_realistic (capsule, 5 ms)": ("experiment_realistic",
                                                      ["twin.wheel_model=capsule",
                                                       "twin.timestep=0.005"]),
             "realistic on the twin (slaves at 1 kHz)": ("realistic", ["plant=mujoco"])}
    for key, (name, sets) in cases.items():
        s = sc.load(name, sets)
        omms.simulate(s, duration=0.5)                      # warm-up
        t0 = time.perf_counter()
        r = omms.simulate(s, duration=duration)
        wall = time.perf_counter() - t0
        out[key] = {"sim_s": float(r.t[-1]), "wall_s": wall,
                    "real_time_factor": float(r.t[-1]) / wall, "status": r.status}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shorter reference measurement")
    ap.add_argument("--json", default=os.path.join(HERE, "results.json"))
    ap.add_argument("--baseline", metavar="REV", help="also time git revision REV's paper run")
    args = ap.parse_args()

    results = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                           "numpy": np.__version__, "processor": platform.processor()}}
    ref_dur = 20.0 if args.quick else None
    t_ref, n_ref = time_run("reference", ref_dur, 1)
    t_cmp, n_cmp = time_run("compiled", None, 5)
    t_path = n_cmp * 0.01
    per_ref, per_cmp = t_ref / n_ref, t_cmp / n_cmp
    results["reference"] = {"wall_s": t_ref, "steps": n_ref, "steps_per_s": n_ref / t_ref,
                            "real_time_factor": n_ref * 0.01 / t_ref,
                            "paper_run_s_estimated": per_ref * n_cmp}
    results["compiled"] = {"wall_s": t_cmp, "steps": n_cmp, "steps_per_s": n_cmp / t_cmp,
                           "real_time_factor": t_path / t_cmp}
    results["ratio_reference_over_compiled_per_step"] = per_ref / per_cmp
    with tempfile.TemporaryDirectory() as cold:
        results["first_call_cold_cache_s"] = first_call(cold)
    results["first_call_warm_cache_s"] = first_call(None)
    results["peak_memory_mb"] = peak_memory_mb()
    # A short batch is dominated by starting the workers (imports, loading the numba cache);
    # a study's thousands of runs see the sustained rate.
    results["batch_paper_runs_per_minute_short"] = batch_throughput(4 * (os.cpu_count() or 1))
    results["batch_paper_runs_per_minute"] = batch_throughput(300)
    flops = scalar_flops()
    fps = flops_per_step(sc.load("paper").sim.substeps)
    results["floor"] = {"flops_per_step_estimate": fps, "machine_scalar_flops": flops,
                        "paper_run_floor_s": fps * n_cmp / flops}
    results["python_law"] = python_law(None)
    results["batch_row"] = row_overhead()
    results["mujoco_twin"] = twin_rtf(None)
    if args.baseline:
        results["baseline"] = baseline(args.baseline)

    rows = [
        ("paper run, reference engine", f"{results['reference']['paper_run_s_estimated']:.2f} s"
         + (" (from a 20 s run)" if args.quick else "")),
        ("paper run, compiled engine", f"{t_cmp * 1e3:.1f} ms"),
        ("control steps per second, reference", f"{n_ref / t_ref:,.0f}"),
        ("control steps per second, compiled", f"{n_cmp / t_cmp:,.0f}"),
        ("real-time factor, compiled", f"{t_path / t_cmp:,.0f}"),
        ("ratio reference / compiled (same process)", f"{per_ref / per_cmp:.0f}"),
        ("first call, cold cache (fresh process)", f"{results['first_call_cold_cache_s']:.1f} s"),
        ("first call, warm cache (fresh process)", f"{results['first_call_warm_cache_s']:.2f} s"),
        ("batch: full paper runs per minute, all cores (300 runs)",
         f"{results['batch_paper_runs_per_minute']:.0f}"),
        (f"batch: the same for {4 * (os.cpu_count() or 1)} runs, worker start-up included",
         f"{results['batch_paper_runs_per_minute_short']:.0f}"),
        ("peak memory of one run", f"{results['peak_memory_mb']:.0f} MB"),
        ("floor: flops per step (estimate)", f"{fps}"),
        ("floor: measured scalar speed", f"{flops / 1e9:.2f} Gflop/s"),
        ("floor: paper run at that speed", f"{results['floor']['paper_run_floor_s'] * 1e3:.1f} ms"),
    ]
    for key, pl in results["python_law"].items():
        rows.append((f"Python law, whole paper path: {key}", f"{pl['wall_s']:.1f} s ({pl['status']})"))
    br = results["batch_row"]
    rows.append(("batch row (run_one) / its run alone / overhead, same process",
                 f"{br['row_ms']:.1f} / {br['run_ms']:.1f} / {br['overhead_ms']:.1f} ms"))
    if "baseline" in results:
        b = results["baseline"]
        rows.append((f"paper run, this checkout / {b['rev']} (alternating processes)",
                     f"{b['this_ms']:.1f} / {b['baseline_ms']:.1f} ms, ratio "
                     f"{b['ratio_this_over_baseline']:.3f}"))
    for key, tw in results["mujoco_twin"].items():
        rows.append((f"twin real-time factor, {key}", f"{tw['real_time_factor']:.0f}"
                     f" ({tw['sim_s']:.0f} s in {tw['wall_s']:.1f} s, {tw['status']})"))
    w = max(len(a) for a, _ in rows)
    for a, b in rows:
        print(f"{a:<{w}}  {b}")
    with open(args.json, "w") as fh:
        json.dump(results, fh, indent=2)
    print(f"written {args.json}")


if __name__ == "__main__":
    main()
