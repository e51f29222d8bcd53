"""Write the golden time series of every built-in scenario (run only to accept a change).

Usage: python tests/golden/make_golden.py [NAME...]
       python tests/golden/make_golden.py --claims [NAME...]

``--claims`` rewrites only the stored claims (when what a claim measures or how it is
judged changes, issue 12): each scenario is rerun, its rows must still match the stored
ones and its metrics the stored metrics (the tolerance of tests/test_golden.py), and then
its claims are replaced. The time series stays the reference written at 043d4f2.

For each built-in it runs the scenario with the compiled engine (analytic
plants: the whole path; the MuJoCo twin: the first ``TWIN_DURATION`` s) and
stores, in ``tests/golden/NAME.npz``, the rows listed by :func:`golden_rows`
(the first 20 control steps, then every 500th, and the last), with the column
names, the run's status and its metrics and claims (omms.analysis). ``tests/test_golden.py`` reruns each scenario and
compares. The files were first written at commit 043d4f2, before the kernel
redesign of issue 9; regenerating them moves the reference, so a commit that
does must say by how much and why the numbers moved (``realistic`` and
``experiment_hardware`` were rewritten in issue 19: tests/test_golden.py says why).
"""
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
TWIN_DURATION = 20.0
DENSE, EVERY = 20, 500


def golden_rows(n: int) -> np.ndarray:
    """Indices of the stored rows of a run of ``n`` rows."""
    k = np.arange(n)
    keep = (k < DENSE) | (k % EVERY == 0) | (k == n - 1)
    return k[keep]


def golden_duration(scenario):
    """Simulated time of the golden run of ``scenario`` (None: the whole path)."""
    return None if scenario.plant == "analytic" else TWIN_DURATION


def main(names=None):
    import omms
    from omms import analysis, scenario as sc
    sys.path.insert(0, os.path.dirname(HERE))
    from test_golden import load_golden_scenario
    for name in names or sc.builtin_names():
        s = load_golden_scenario(name)
        r = omms.simulate(s, duration=golden_duration(s))
        rows = golden_rows(r.t.size)
        summary = json.dumps({"metrics": analysis.metrics(r), "claims": analysis.claims(r)})
        np.savez_compressed(os.path.join(HERE, f"{name}.npz"), rows=rows,
                            data=np.asarray(r.data)[rows], columns=np.array(r.columns),
                            status=np.array(r.status), n=np.array(r.t.size),
                            summary=np.array(summary))
        print(f"{name}: {r.t.size} rows, {rows.size} stored, {r.status}")


def claims_only(names=None):
    """Rewrite the claims of the stored summaries, after checking the rows and metrics."""
    import omms
    from omms import analysis, scenario as sc
    sys.path.insert(0, os.path.dirname(HERE))
    from test_golden import _close, _compare_numbers, load_golden_scenario
    for name in names or sc.builtin_names():
        path = os.path.join(HERE, f"{name}.npz")
        with np.load(path) as z:
            g = {k: z[k] for k in z.files}
        s = load_golden_scenario(name)
        r = omms.simulate(s, duration=golden_duration(s))
        assert r.t.size == int(g["n"]) and r.status == str(g["status"]), name
        for j, col in enumerate(g["columns"]):
            want = g["data"][:, j]
            finite = want[np.isfinite(want)]
            scale = float(np.max(np.abs(finite))) if finite.size else 0.0
            assert _close(np.asarray(r[str(col)])[g["rows"]], want, scale).all(), (name, col)
        old = json.loads(str(g["summary"]))
        got = json.loads(json.dumps(analysis.metrics(r)))
        _compare_numbers({k: got[k] for k in old["metrics"]}, old["metrics"], "metrics")
        g["summary"] = np.array(json.dumps({"metrics": old["metrics"],
                                            "claims": analysis.claims(r)}))
        np.savez_compressed(path, **g)
        print(f"{name}: claims rewritten ({len(old['claims'])} -> "
              f"{len(analysis.claims(r))}); rows and metrics unchanged")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--claims"]:
        claims_only(sys.argv[2:])
    else:
        main(sys.argv[1:])
