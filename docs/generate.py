"""Writes the numbers and tables that the README and docs/ quote, from the code and from runs.

Usage::

    python docs/generate.py                 # rewrite every block in place
    python docs/generate.py --check         # exit 1, naming the blocks, if any no longer match
    python docs/generate.py --only claims   # the blocks named (see --list)
    python docs/generate.py --no-twin       # leave out the blocks that run the MuJoCo twin

A block sits between ``<!-- docs/generate.py:NAME -->`` and ``<!-- end -->`` in its file;
everything between is replaced, everything outside is kept as written by hand. The runs
are the built-in scenarios at their stated seeds over the whole path, so the same code gives
the same text on any machine (the runs are bit for bit reproducible). ``tests/test_docs.py``
regenerates every block and fails on a difference: a quoted table cannot go stale.

Timings are not generated here: they depend on the host, and the benchmarks write their own
(``benchmarks/realtime.py`` into docs/control-system.md, ``benchmarks/run.py``).
"""
from __future__ import annotations

import argparse
import functools
import math
import os
import re
import sys
from dataclasses import dataclass
from typing import Callable

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MM, DEG = 1e3, 180 / math.pi

#: Section 5.2's bounds on e1..e6 (name, bound in display units, scale from SI, unit).
BOUNDS = (("e1", 0.7, MM, "mm"), ("e2", 0.8, MM, "mm"), ("e3", 2.3, DEG, "deg"),
          ("e4", 1.3, MM, "mm"), ("e5", 0.6, MM, "mm"), ("e6", 1.4, DEG, "deg"))
SEEDS = 20                    # seeds 0..19 of each "worst of N seeds" table
ONE_MS = ("sim.dt_control=0.001", "sim.substeps=1")


@dataclass(frozen=True)
class Block:
    """One generated block: the file it lives in (from the project's root), its name, the
    function that writes its text, and whether it runs the MuJoCo twin."""

    path: str
    name: str
    make: Callable[[], str]
    twin: bool = False
    runs: bool = True         # whether it simulates (False: read from the code only)


# --- runs, each done once per process --------------------------------------------------------

@functools.lru_cache(maxsize=None)
def run(name: str, seed: int | None = None, overrides: tuple[str, ...] = ()):
    """The whole-path run of built-in ``name`` (a SimulationResult)."""
    import omms
    return omms.simulate(name, seed=seed, overrides=list(overrides))


def _g(x: float, digits: int = 3) -> str:
    """``x`` with ``digits`` significant figures, as the docs print them."""
    return f"{x:.{digits}g}"


def _ended(r) -> str:
    return "completed" if r.completed else f"stopped at {r.stop_time:.2f} s: {r.stop_reason}"


def _late_max(r, name: str, after: float = 10.0) -> float:
    late = r.t >= after
    return float(np.abs(r[name][late]).max()) if late.any() else float("nan")


# --- blocks read from the code ----------------------------------------------------------------

def _subcommands():
    from omms.cli import build_parser
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    return [(name, helps.get(name, ""), p) for name, p in sub.choices.items()]


def commands_table() -> str:
    """README: one line per command, from the parser's own help."""
    lines = ["| command | what it does |", "|---|---|"]
    for name, text, _ in _subcommands():
        lines.append(f"| `omms {name}` | {text} |")
    return "\n".join(lines)


def _option(action) -> str:
    if not action.option_strings:
        name = action.metavar or action.dest
        return f"`{name}{' ...' if action.nargs in ('+', '*') else ''}`"
    flags = ", ".join(action.option_strings)
    if action.nargs == 0:
        return f"`{flags}`"
    meta = action.metavar or action.dest.upper()
    return f"`{flags} {meta}`"


def commands_reference() -> str:
    """docs/commands.md: every command's arguments, from the parser itself."""
    out = []
    for name, text, p in _subcommands():
        out += [f"### `omms {name}`", "", text[0].upper() + text[1:] + ".", ""]
        if p.description:
            out += [" ".join(p.description.split()), ""]
        out += ["| argument | meaning | default |", "|---|---|---|"]
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            default = a.default
            shown = "" if default in (None, False, argparse.SUPPRESS) or a.nargs == 0 \
                else f"`{default}`"
            help_text = " ".join((a.help or "").split()).replace("|", "\\|")
            if "%(default)s" in help_text:
                help_text = help_text.replace("%(default)s", str(default))
            out.append(f"| {_option(a)} | {help_text} | {shown} |")
        out.append("")
    return "\n".join(out).rstrip()


def scenarios_table() -> str:
    """docs/scenarios.md: the built-ins with their base, plant and description."""
    from omms import scenario as sc
    import tomllib
    lines = ["| name | starts from | plant | what |", "|---|---|---|---|"]
    for name in sc.builtin_names():
        base = tomllib.loads(sc.builtin_text(name)).get("base", "")
        s = sc.load(name)
        lines.append(f"| `{name}` | {f'`{base}`' if base else ''} | {s.plant} | "
                     f"{s.description} |")
    return "\n".join(lines)


def layout_table() -> str:
    """docs/develop.md: every package of omms with the first paragraph of its docstring."""
    import ast
    import omms
    src = os.path.dirname(omms.__file__)
    lines = ["| package | what | modules |", "|---|---|---|"]
    for entry in sorted(os.listdir(src)):
        path = os.path.join(src, entry)
        init = os.path.join(path, "__init__.py")
        if os.path.isdir(path) and os.path.exists(init):
            mods = sorted(f[:-3] for f in os.listdir(path)
                          if f.endswith(".py") and f != "__init__.py")
            subs = sorted(d + "/" for d in os.listdir(path)
                          if os.path.exists(os.path.join(path, d, "__init__.py")))
            what_of, name = init, entry + "/"
        elif entry.endswith(".py") and entry != "__init__.py":
            mods, subs, what_of, name = [], [], path, entry[:-3]
        else:
            continue
        with open(what_of) as fh:
            doc = ast.get_docstring(ast.parse(fh.read())) or ""
        what = " ".join(doc.split("\n\n")[0].split()).replace("|", "\\|")
        lines.append(f"| `{name}` | {what} | {', '.join(subs + mods)} |")
    return "\n".join(lines)


def estimators_table() -> str:
    """docs/sensors.md: each rate estimator's lag and frequency response (exact, from
    omms.sensors.estimators), at the 10 ms period."""
    import cmath
    from omms.sensors.estimators import (VelocityEstimatorSpec, estimator_response,
                                         low_frequency_lag)
    T, omegas = 0.01, (2.0, 10.0, 30.0, 100.0)
    rows = (("`difference` (default)", "`(z_k - z_{k-1})/T`", "T/2",
             VelocityEstimatorSpec(method="difference")),
            ("`lowpass`, tau = 20 ms", "the difference through `y += a (d - y)`, `a = 1 - "
             "exp(-T/tau)` (exact ZOH discretisation)", "T/2 + T p/(1 - p), p = exp(-T/tau)",
             VelocityEstimatorSpec(method="lowpass", tau=0.02)),
            ("`alpha_beta`, omega_n = 100 rad/s", "alpha-beta tracker on the positions, double "
             "pole p = exp(-omega_n T): alpha = 1 - p^2, beta = (1 - p)^2",
             "T/2 + 2T p/(1 - p)", VelocityEstimatorSpec(method="alpha_beta", omega_n=100.0)))
    lines = ["| method (`VelocityEstimatorSpec.method`) | estimate | low-frequency lag | gain at "
             "2 / 10 / 30 / 100 rad/s | lag at 2 / 10 / 30 / 100 rad/s (ms) |",
             "|---|---|---|---|---|"]
    for name, what, lag_form, spec in rows:
        ep = spec.params(T)
        h = [estimator_response(w, ep) for w in omegas]
        gains = ", ".join(f"{abs(x):.3f}" for x in h)
        lags = ", ".join(f"{-cmath.phase(x) / w * 1e3:.1f}" for x, w in zip(h, omegas))
        lines.append(f"| {name} | {what} | {lag_form} = **{low_frequency_lag(ep) * 1e3:.1f} "
                     f"ms** | {gains} | {lags} |")
    return "\n".join(lines)


# --- blocks from runs -------------------------------------------------------------------------

def _claims(overrides=()):
    return run("paper", None, tuple(overrides)).claims()


def claims_table() -> str:
    """docs/claims.md: Section 5.1's claims on `paper` at 10 ms, as `omms run` writes them."""
    from omms.report import claims_markdown
    from omms.analysis import count_claims
    c = _claims()
    held = count_claims(c).held
    return (f"`omms run` (scenario `paper`, seed 0, 10 ms sampling): **{held} of {len(c)}** "
            f"claims hold.\n\n" + claims_markdown({"claims": c}).rstrip())


def claims_facts() -> str:
    """docs/claims.md: the numbers its reading of the table quotes."""
    r, fast = run("paper"), run("paper", None, ONE_MS)
    from omms.analysis import count_claims
    c1 = _claims(ONE_MS)
    m1 = fast.metrics()
    settle = max(m1[n]["settling_time_s"] for n in ("e1", "e2", "e3"))
    u = max(r.metrics()[f"u{i}"]["max_after_transient"] for i in (1, 2, 3))
    off = run("paper", None, ("disturbance.tau_amplitude=[0,0,0]",))
    lines = [
        f"- **The settling claims do not hold at 10 ms.** The paper proves convergence in "
        f"continuous time, but the sampled loop holds its compensation of the 2 rad/s arm "
        f"disturbance for a whole period. That leaves a steady +-{_g(_late_max(r, 'e1') * MM)} "
        f"mm / +-{_g(_late_max(r, 'e3') * DEG)} deg oscillation of e_o (max after 10 s).",
        f"  - At 1 ms sampling (`--set sim.dt_control=0.001 --set sim.substeps=1`), e_o "
        f"settles in {settle:.2f} s and {count_claims(c1).held} of {len(c1)} "
        f"claims hold.",
    ]
    lines.append(f"  - With the arm disturbance off (`--set disturbance.tau_amplitude=[0,0,0]`), "
                 f"the residual of e1 drops to {_g(_late_max(off, 'e1') * MM, 2)} mm.")
    lines += [
        f"- **The voltage bound:** with Table 1's alpha = 0.087 N/V, cancelling 4 N of friction "
        f"takes 46 V per wheel. After the transient the raw voltage still reaches {_g(u)} V; only "
        f"its 1 s average stays within 24 V.",
        f"- **The full time** is {r.t[-1]:.1f} s: the printed 260.4 s does not match the "
        f"printed path.",
        f"- **The disturbance itself:** like the paper, `paper` gives the controller the true "
        f"disturbance (`controller.disturbance = \"known\"`), which no real robot can do. "
        f"Without it (`paper_unknown`) the same controller misses the path by "
        f"{_g(_late_max(run('paper_unknown'), 'e1') * MM)} mm (max e1 after 10 s).",
    ]
    return "\n".join(lines)


def readme_paper() -> str:
    """README: what omms reproduces of the paper, in five lines."""
    r = run("paper")
    from omms.analysis import count_claims
    c, c1 = _claims(), _claims(ONE_MS)
    held, held1 = (count_claims(cs).held for cs in (c, c1))
    real = _seeds("realistic")
    e1 = max(real["e1"]["true"])
    e1m = max(real["e1"]["meas"])
    u = max(r.metrics()[f"u{i}"]["max_after_transient"] for i in (1, 2, 3))
    return "\n".join([
        f"- **Section 5.1** (`omms run`): {held} of {len(c)} of the paper's claims hold at its "
        f"10 ms sampling, {held1} of {len(c1)} at 1 ms; the sampled loop leaves a "
        f"{_g(_late_max(r, 'e1') * MM)} mm residual that the continuous-time proofs do not "
        f"see, the raw voltage reaches {_g(u)} V against the 24 V claimed for its average, and "
        f"the path takes {r.t[-1]:.1f} s, not the printed 260.4 s ([claims](docs/claims.md)).",
        f"- **The disturbance:** the paper hands its controller the true disturbance; without "
        f"it the same law misses by {_g(_late_max(run('paper_unknown'), 'e1') * MM)} mm. The "
        f"`realistic` loop (an observer, encoders and odometry, slaves at 1 kHz, 24 V, a 20-25 % "
        f"model error) tracks to {_g(e1m)} mm as its sensors see it, {_g(e1)} mm truly after a "
        f"start placed by hand (worst of {SEEDS} seeds, [realistic](docs/realistic.md)).",
        "- **Section 5.2** on a MuJoCo twin: the paper's loop diverges on the coupled robot; with "
        "the coupling in its model it holds the experiment's bounds ([twin](docs/twin.md)).",
        "- **Sections 4.3-4.4:** the master, six slaves in C and the sensor board run as "
        "processes speaking a byte protocol over serial links; in lockstep they give `omms run`'s "
        "numbers to the bit ([control system](docs/control-system.md)).",
        "- **Where the paper is wrong or silent**, omms derives, decides and tests, in "
        "[paper-notes](docs/paper-notes.md).",
    ])


@functools.lru_cache(maxsize=None)
def _seeds(name: str) -> dict:
    """Max |e_i| after 10 s over seeds 0..SEEDS-1 of ``name``, true and measured, display units."""
    out = {e: {"true": [], "meas": []} for e, *_ in BOUNDS}
    det, done = math.inf, 0
    for seed in range(SEEDS):
        r = run(name, seed)
        done += r.completed
        det = min(det, float(np.abs(r["detJ"]).min()))
        for e, _, scale, _ in BOUNDS:
            out[e]["true"].append(_late_max(r, e) * scale)
            out[e]["meas"].append(_late_max(r, e + "_meas") * scale)
    out["_det"], out["_done"] = det, done
    return out


def seeds_table(name: str) -> Callable[[], str]:
    def make() -> str:
        from omms import scenario as sc
        from omms.sim.experiment import has_sensors
        d = _seeds(name)
        sensors = has_sensors(sc.load(name))
        head = ["error", "bound (Section 5.2)", f"worst of {SEEDS}, true", "median, true",
                "holds"] + (["worst, measured (`e*_meas`)", "holds"] if sensors else [])
        lines = [f"`python docs/generate.py --only seeds-{name}`: `{name}`, seeds 0-{SEEDS - 1}, "
                 f"the whole path, max |e| after the first 10 s; {d['_done']} of {SEEDS} runs "
                 f"completed, min |det J| {d['_det']:.4f} m^2.", "",
                 "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for e, bound, _, unit in BOUNDS:
            worst, med = max(d[e]["true"]), float(np.median(d[e]["true"]))
            cells = [e, f"{bound} {unit}", f"{worst:.3f} {unit}", f"{med:.3f} {unit}",
                     "yes" if worst <= bound else "**no**"]
            if sensors:
                m = max(d[e]["meas"])
                cells += [f"{m:.3f} {unit}", "yes" if m <= bound else "**no**"]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)
    return make


def compare_table() -> str:
    """docs/realistic.md: every analytic built-in at seed 0 over the whole path."""
    from omms import scenario as sc
    from omms.model.kinds import Plant
    from omms.report.compare import comparison_row
    names = [n for n in sc.builtin_names() if sc.load(n).plant == Plant.ANALYTIC]
    head = ["scenario"] + [f"max {e} ({u})" for e, _, _, u in BOUNDS] + \
        ["max u (V)", "saturated (s)", "TV u (V/s)", "TV tau (N m/s)", "run"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n in names:
        r = run(n)
        row = comparison_row(r)
        cells = [f"`{n}`"] + [_g(row[f"{e}_max"] * s) for e, _, s, _ in BOUNDS]
        cells += [_g(row["u_max"]), _g(row["saturation_time_s"]), _g(row["chattering_u"], 4),
                  _g(row["chattering_tau"], 4),
                  "completed" if r.completed else f"stopped at {r.stop_time:.1f} s"]
        lines.append("| " + " | ".join(cells) + " |")
    return ("`python docs/generate.py --only compare` (the `omms compare` metrics of each "
            "analytic built-in, seed 0, the whole path, after the first 10 s; TV is the "
            "chattering index, the total variation per second):\n\n" + "\n".join(lines))


def calibration_table() -> str:
    """docs/realistic.md: what each start procedure costs (studies/calibration.py)."""
    import importlib.util
    studies = os.path.join(ROOT, "studies")
    sys.path.insert(0, studies)       # the study imports its neighbour, common.py
    try:
        spec = importlib.util.spec_from_file_location("calibration",
                                                      os.path.join(studies, "calibration.py"))
        study = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(study)
    finally:
        sys.path.remove(studies)
    seeds = 3
    table = study.worst("realistic_ideal_calibration", seeds)
    head = ["procedure"] + [e for e, *_ in BOUNDS]
    lines = [f"`python studies/calibration.py` (`realistic_ideal_calibration` under each start "
             f"procedure, seeds 0-{seeds - 1}, the whole path; the worst max |e| after 10 s, "
             f"true / as the robot's sensors measured it; mm and deg):", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head),
             "| paper bound | " + " | ".join(f"{b}" for _, b, _, _ in BOUNDS) + " |"]
    for label, row in table.items():
        cells = [label] + [f"{_g(t)} / {_g(m, 2)}" for t, m in row.values()]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def eq47_tables() -> str:
    """docs/sensors.md: Eq. 47's reconstruction error along the paper's path, printed and
    compensated, for three roller offsets b (omms.sensors.touch.eq47_error_along_path)."""
    from omms.model.path import Path, PathSpec
    from omms.sensors.touch import TouchSensorSpec, eq47_error_along_path
    path = Path(PathSpec())
    s = np.arange(0.0, path.length, 0.0005)
    kappa = np.asarray(path.at_arclength(s)[3])
    inner = path.junctions[1:-1]
    near = np.min(np.abs(s[:, None] - inner[None, :]), axis=1) <= 0.025
    zones = (("line interior", ~near & (kappa == 0.0)), ("arc interior", ~near & (kappa != 0.0)),
             ("junctions (+-25 mm)", near))
    placements = ((0.0, 0.0), (0.002, math.radians(2.0)), (-0.002, -math.radians(2.0)))

    def cell(err, mask):
        m = np.abs(err[mask]).max(axis=0)
        e1, e2, e3 = m[0] * MM, m[1] * MM, m[2] * DEG
        return ", ".join("0" if v < 5e-4 else f"{v:.3f} {u}"
                         for v, u in ((e1, "mm"), (e2, "mm"), (e3, "deg")))

    head = ["rollers", "Eq. 47"] + [f"{z}: e1, e2, e3" for z, _ in zones]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for b, modes in ((0.010, (False, True)), (0.020, (False, True)), (0.030, (False,))):
        spec = TouchSensorSpec(roller_offset=b)
        for comp in modes:
            err = np.max([np.abs(eq47_error_along_path(path, spec, s, e2, e3=e3,
                                                        compensate=comp))
                          for e2, e3 in placements], axis=0)
            cells = [f"b = {b * 1e3:.0f} mm", "compensated" if comp else "printed"]
            cells += [cell(err, m) for _, m in zones]
            if b == 0.020 and not comp:
                cells = [f"**{c}**" for c in cells]
                cells[0] = f"**b = {b * 1e3:.0f} mm (default)**"
            lines.append("| " + " | ".join(cells) + " |")
    # The profile across the first junction (line into the first arc), E on the path.
    sj = float(inner[0])
    ds = np.arange(-0.020, 0.0201, 0.005)
    spec = TouchSensorSpec()
    printed = eq47_error_along_path(path, spec, sj + ds)
    comp = eq47_error_along_path(path, spec, sj + ds, compensate=True)
    lines += ["", "The profile across the first junction (line into the first arc; default "
              "rollers, e = 0; errors in mm, mm, deg):", "",
              "| s - s_j (mm) | " + " | ".join(f"{d * 1e3:+.0f}".replace("+0", "0")
                                               for d in ds) + " |",
              "|---|" + "---|" * len(ds)]
    for name, col, scale, src in (("e1", 0, MM, printed), ("e2 printed", 1, MM, printed),
                                  ("e2 compensated", 1, MM, comp), ("e3", 2, DEG, printed)):
        vals = [src[i, col] * scale for i in range(len(ds))]
        lines.append(f"| {name} | " + " | ".join("0" if abs(v) < 5e-4 else f"{v:.3f}"
                                                 for v in vals) + " |")
    return "\n".join(lines)


TWIN_RUNS = ("experiment_coupled", "experiment_realistic", "experiment_hardware")


def twin_table() -> str:
    """docs/twin.md: Section 5.2 on the twin, the experiment within +-X of the simulation."""
    from omms.sim.experiment import PAPER_BOUNDS, experiment_table
    tables = {n: experiment_table(run(n))[0] for n in TWIN_RUNS}
    div = run("experiment")
    head = ["signal", "paper's bound"] + [f"`{n}`" for n in TWIN_RUNS] + ["unit"]
    lines = ["`python docs/generate.py --only twin` (each scenario on the twin over the whole "
             "path, seed 0, against the same scenario on the analytic plant; max |twin - "
             "simulation|, truly, and in brackets as the twin's sensors measured it):", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i, (name, bound, _, unit) in enumerate(PAPER_BOUNDS):
        cells = [name, f"{bound}"]
        for n in TWIN_RUNS:
            row = tables[n][i]
            mark = "" if row["holds_true"] else "**"
            cell = f"{mark}{_g(row['true'], 2)}{mark}"
            if name.startswith("e") and row["measured"] != row["true"]:
                cell += f" ({_g(row['measured'], 2)})"
            cells.append(cell)
        lines.append("| " + " | ".join(cells + [unit]) + " |")
    held = {n: sum(r["holds_true"] for r in tables[n]) for n in TWIN_RUNS}
    lines += ["", "Bounds held, truly (of 9): " +
              ", ".join(f"`{n}` {held[n]}" for n in TWIN_RUNS) +
              f". `experiment` (the paper scenario on the twin): {_ended(div)}."]
    return "\n".join(lines)


BLOCKS = (
    Block("README.md", "commands", commands_table, runs=False),
    Block("README.md", "paper", readme_paper),
    Block("docs/commands.md", "reference", commands_reference, runs=False),
    Block("docs/scenarios.md", "builtins", scenarios_table, runs=False),
    Block("docs/develop.md", "layout", layout_table, runs=False),
    Block("docs/sensors.md", "estimators", estimators_table, runs=False),
    Block("docs/sensors.md", "eq47", eq47_tables),
    Block("docs/claims.md", "claims", claims_table),
    Block("docs/claims.md", "claims-facts", claims_facts),
    Block("docs/realistic.md", "seeds-realistic", seeds_table("realistic")),
    Block("docs/realistic.md", "seeds-realistic_ideal_calibration",
          seeds_table("realistic_ideal_calibration")),
    Block("docs/realistic.md", "seeds-realistic_ideal_sensors",
          seeds_table("realistic_ideal_sensors")),
    Block("docs/realistic.md", "calibration", calibration_table),
    Block("docs/realistic.md", "compare", compare_table),
    Block("docs/twin.md", "twin", twin_table, twin=True),
)


def _pattern(name: str) -> re.Pattern:
    return re.compile(r"(<!-- docs/generate\.py:" + re.escape(name) + r" -->\n)(.*?)(<!-- end -->)",
                      re.S)


def current(block: Block) -> str:
    """The text now between the block's markers (ValueError if the markers are missing)."""
    with open(os.path.join(ROOT, block.path)) as fh:
        m = _pattern(block.name).search(fh.read())
    if m is None:
        raise ValueError(f"{block.path}: no block '{block.name}' "
                         f"(<!-- docs/generate.py:{block.name} --> ... <!-- end -->)")
    return m.group(2)


def text(block: Block) -> str:
    """What the block should hold now."""
    return block.make().rstrip("\n") + "\n"


def write(block: Block, body: str) -> bool:
    """Put ``body`` into the block; returns whether the file changed."""
    path = os.path.join(ROOT, block.path)
    with open(path) as fh:
        old = fh.read()
    new, n = _pattern(block.name).subn(lambda m: m.group(1) + body + m.group(3), old, count=1)
    if n == 0:
        current(block)      # raises with the block's name
    if new != old:
        with open(path, "w") as fh:
            fh.write(new)
    return new != old


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 on a difference")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="these blocks only")
    ap.add_argument("--no-twin", action="store_true", help="leave out the twin's blocks")
    ap.add_argument("--list", action="store_true", help="list the blocks and exit")
    args = ap.parse_args(argv)
    if args.list:
        for b in BLOCKS:
            print(f"{b.name:<36} {b.path}{'  (twin)' if b.twin else ''}")
        return 0
    chosen = [b for b in BLOCKS if (not args.only or b.name in args.only)
              and not (args.no_twin and b.twin)]
    unknown = set(args.only or ()) - {b.name for b in BLOCKS}
    if unknown:
        print(f"generate.py: no block {', '.join(sorted(unknown))} (see --list)", file=sys.stderr)
        return 2
    stale = []
    for b in chosen:
        body = text(b)
        if args.check:
            if current(b) != body:
                stale.append(b)
        elif write(b, body):
            print(f"wrote {b.path}: {b.name}")
    for b in stale:
        print(f"{b.path}: block '{b.name}' no longer matches the code "
              f"(python docs/generate.py --only {b.name})", file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
