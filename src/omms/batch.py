"""Batch runs: N variants of a scenario, in parallel, one row of metrics per run.

Variants
========
Run ``i`` (0-based) of a batch gets ``seed = base seed + i`` and, for each
``--vary KEY=SPEC``, a value drawn from a generator seeded by
``(base seed, i, position of the KEY in the list)``. The draws do not depend
on how many runs the batch has, nor on the order in which runs finish. SPEC is one of:

=========================  ===================================================
``uniform(a, b)``          uniform in [a, b)
``normal(mu, sigma)``      normal
``lognormal(mu, sigma)``   log-normal (of the underlying normal)
``choice(a, b, ...)``      one of the values, equally likely
``grid(a, b, n)``          n evenly spaced values from a to b
``values(a, b, ...)``      the listed values
=========================  ===================================================

``grid`` and ``values`` are not random: all of them together form a Cartesian
product, enumerated in order, and run ``i`` takes entry ``i mod size``.
KEY is a dotted scenario key (``controller.gains.Q``), optionally with an index
for one component of a vector (``controller.gains.K[2]``); a scalar drawn for a
vector key sets all its components.

Output
======
``DIR/batch.toml`` records the batch (resolved scenario, runs, vary specs).
``DIR/runs.csv`` gets one row per run as it finishes: ``run``, ``seed``, the drawn
values, ``status``, ``wall_time_s`` and the per-run metrics of
:func:`omms.analysis.metrics`, flattened as ``NAME_STAT``.  Rerunning the same
batch into the same DIR skips the runs already in ``runs.csv``.
"""
from __future__ import annotations

import ast
import csv
import dataclasses
import itertools
import math
import os
import re
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np
import tomli_w
import tomllib

from .config import ConfigError
from .scenario import Scenario, apply_overrides, dumps

__all__ = ["VarySpec", "parse_vary", "expand", "run_one", "run_batch", "read_table"]

_SPEC = re.compile(r"^\s*([a-z]+)\s*\((.*)\)\s*$")
_RANDOM = {"uniform": 2, "normal": 2, "lognormal": 2, "choice": None}
_FIXED = {"grid": 3, "values": None}


@dataclass(frozen=True)
class VarySpec:
    """One ``--vary KEY=SPEC``: the key, optional component index, kind and arguments."""

    key: str
    index: int | None
    kind: str
    args: tuple

    @property
    def column(self) -> str:
        return self.key if self.index is None else f"{self.key}[{self.index}]"

    def fixed_values(self) -> list:
        if self.kind == "grid":
            a, b, n = self.args
            return list(np.linspace(a, b, int(n)))
        return list(self.args)

    def draw(self, rng: np.random.Generator):
        if self.kind == "uniform":
            return float(rng.uniform(*self.args))
        if self.kind == "normal":
            return float(rng.normal(*self.args))
        if self.kind == "lognormal":
            return float(rng.lognormal(*self.args))
        return self.args[int(rng.integers(len(self.args)))]


def parse_vary(item: str) -> VarySpec:
    """Parse ``"KEY=SPEC"`` (see the module docstring); raises ConfigError."""
    key, sep, spec = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError("--vary", f"expected KEY=SPEC, got {item!r}")
    index = None
    m = re.match(r"^(.*)\[(\d+)\]$", key)
    if m:
        key, index = m.group(1), int(m.group(2))
    m = _SPEC.match(spec)
    if not m or m.group(1) not in {**_RANDOM, **_FIXED}:
        raise ConfigError(f"--vary {key}", "SPEC must be uniform(a,b), normal(mu,sigma), "
                          "lognormal(mu,sigma), choice(...), grid(a,b,n) or values(...)")
    kind = m.group(1)
    try:
        args = ast.literal_eval(f"({m.group(2)},)") if m.group(2).strip() else ()
    except (ValueError, SyntaxError):
        raise ConfigError(f"--vary {key}", f"cannot read the arguments of {spec.strip()!r}") from None
    need = {**_RANDOM, **_FIXED}[kind]
    if need is not None and len(args) != need:
        raise ConfigError(f"--vary {key}", f"{kind} takes {need} arguments, got {len(args)}")
    if not args:
        raise ConfigError(f"--vary {key}", f"{kind} needs at least one value")
    numeric = kind in ("uniform", "normal", "lognormal", "grid")
    if numeric and not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args):
        raise ConfigError(f"--vary {key}", f"{kind} takes numbers, got {spec.strip()!r}")
    if kind in ("normal", "lognormal") and args[1] < 0:
        raise ConfigError(f"--vary {key}", f"{kind}(mu, sigma) needs sigma >= 0")
    if kind == "uniform" and args[1] < args[0]:
        raise ConfigError(f"--vary {key}", "uniform(a, b) needs a <= b")
    if kind == "grid" and (int(args[2]) != args[2] or args[2] < 1):
        raise ConfigError(f"--vary {key}", "grid(a, b, n) needs a whole n >= 1")
    if not numeric and not all(isinstance(a, (int, float, str, bool)) for a in args):
        raise ConfigError(f"--vary {key}", f"{kind} takes numbers, strings or booleans")
    return VarySpec(key, index, kind, tuple(args))


def _override(base: Scenario, spec: VarySpec, value) -> str:
    current = base
    for part in spec.key.split("."):
        if not hasattr(current, part):
            raise ConfigError(spec.key, "unknown key")
        current = getattr(current, part)
    if dataclasses.is_dataclass(current) or (isinstance(current, tuple) and current
                                             and dataclasses.is_dataclass(current[0])):
        raise ConfigError(spec.column, "is a table; vary one of its values instead")
    if isinstance(current, tuple):
        vals = list(current)
        if spec.index is None:
            vals = [value] * len(vals)
        elif spec.index < len(vals):
            vals[spec.index] = value
        else:
            raise ConfigError(spec.column, f"index out of range (length {len(vals)})")
        return f"{spec.key}={_toml_value(vals)}"
    if spec.index is not None:
        raise ConfigError(spec.column, "is not a vector")
    return f"{spec.key}={_toml_value(value)}"


def _toml_value(v) -> str:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return tomli_w.dumps({"v": v})[4:].strip()


def expand(base: Scenario, n_runs: int, vary: Iterable[str] = ()) -> list[tuple[int, Scenario, dict]]:
    """The batch's runs: ``(run id, scenario, drawn values)`` for ``i = 0 .. n_runs-1``."""
    specs = [parse_vary(v) if isinstance(v, str) else v for v in vary]
    fixed = [s for s in specs if s.kind in _FIXED]
    product = list(itertools.product(*[s.fixed_values() for s in fixed])) or [()]
    runs = []
    for i in range(n_runs):
        drawn = {}
        overrides = []
        combo = dict(zip((s.column for s in fixed), product[i % len(product)]))
        for j, s in enumerate(specs):
            if s.kind in _FIXED:
                value = combo[s.column]
            else:
                value = s.draw(np.random.default_rng([base.seed, i, j]))
            value = value.item() if isinstance(value, np.generic) else value
            drawn[s.column] = value
            overrides.append(_override(base, s, value))
        run = apply_overrides(base, overrides) if overrides else base
        # The seed is a validated integer's sum: no need to validate the whole scenario again.
        runs.append((i, dataclasses.replace(run, seed=base.seed + i), drawn))
    return runs


def _flat_metrics(m: dict) -> dict:
    out = {}
    for name, val in m.items():
        if isinstance(val, dict):
            for stat, x in val.items():
                out[f"{name}_{stat}"] = x
        else:
            out[name] = val
    return out


def run_one(scen: Scenario, run_id: int, drawn: dict, duration: float | None = None) -> dict:
    """Simulate one run (the Scenario travels to a worker pickled) -> its table row."""
    from .analysis import claims, columns, metrics
    from .simulation import simulate
    t0 = time.perf_counter()
    res = simulate(scen, duration=duration)
    row = {"run": run_id, "seed": scen.seed, **drawn, "status": res.status,
           "wall_time_s": time.perf_counter() - t0, "claims_holding": 0}
    cols = columns(res)      # read the columns once for both
    row.update(_flat_metrics(metrics(cols)))
    row["claims_holding"] = sum(1 for c in claims(cols) if c["holds"])
    return row


def read_table(path: str) -> list[dict]:
    """Rows of a ``runs.csv`` (numbers as floats where they parse)."""
    if not os.path.exists(path):
        return []
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            rows.append({k: _num(v) for k, v in r.items()})
    return rows


def _num(v: str):
    try:
        f = float(v)
    except ValueError:
        return v
    return int(f) if f.is_integer() and "." not in v and "e" not in v.lower() else f


def _batch_record(base: Scenario, n_runs: int, vary: list[str], duration) -> dict:
    rec = {"runs": n_runs, "vary": list(vary), "scenario": tomllib.loads(dumps(base))}
    if duration is not None:
        rec["duration"] = duration
    return rec


def run_batch(base: Scenario, n_runs: int, out_dir: str, vary: Iterable[str] = (),
              workers: int | None = None, scheduler: str | None = None,
              duration: float | None = None,
              progress: Callable[[int, int], None] | None = None) -> list[dict]:
    """Run the batch into ``out_dir`` and return all its rows, sorted by run id.

    Parameters
    ----------
    base : Scenario
        The scenario every run starts from.
    n_runs : int
        Number of runs.
    vary : iterable of str
        ``KEY=SPEC`` items (module docstring).
    workers : int, optional
        Local worker processes (default: all cores); 1 runs in this process.
    scheduler : str, optional
        Address of a running Dask distributed scheduler; the runs go there instead.
    duration : float, optional
        Simulated time per run, s (default: the scenario's).
    progress : callable, optional
        Called as ``progress(done, total)`` after each run.
    """
    vary = list(vary)
    if n_runs < 1:
        raise ConfigError("--runs", "must be >= 1")
    if workers is not None and workers < 1:
        raise ConfigError("--workers", "must be >= 1")
    runs = expand(base, n_runs, vary)   # validates every variant before anything is written
    os.makedirs(out_dir, exist_ok=True)
    record = _batch_record(base, n_runs, vary, duration)
    rec_path = os.path.join(out_dir, "batch.toml")
    if os.path.exists(rec_path):
        with open(rec_path, "rb") as fh:
            old = tomllib.load(fh)
        if {k: v for k, v in old.items() if k != "runs"} != \
                {k: v for k, v in record.items() if k != "runs"}:
            raise ConfigError(out_dir, "holds a different batch (batch.toml differs); "
                              "use another --out")
    with open(rec_path, "wb") as fh:
        tomli_w.dump(record, fh)
    table = os.path.join(out_dir, "runs.csv")
    done = read_table(table)
    done_ids = {int(r["run"]) for r in done}
    todo = [(i, s, d) for i, s, d in runs if i not in done_ids]
    total = n_runs
    count = len(done_ids)
    if progress is not None:
        progress(count, total)
    fields = list(done[0].keys()) if done else None
    rows = list(done)
    jobs = [(s, i, d, duration) for i, s, d in todo]
    with open(table, "a", newline="") as fh:
        writer = None
        if fields is not None:
            writer = csv.DictWriter(fh, fieldnames=fields)
        for row in _execute(jobs, workers, scheduler):
            if writer is None:
                fields = list(row.keys())
                writer = csv.DictWriter(fh, fieldnames=fields)
                writer.writeheader()
            writer.writerow({k: _csv(row.get(k)) for k in fields})
            fh.flush()
            rows.append(row)
            count += 1
            if progress is not None:
                progress(count, total)
    return sorted(read_table(table), key=lambda r: r["run"])


def _csv(v):
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return v


def _execute(jobs, workers, scheduler):
    if not jobs:
        return
    if scheduler is not None:
        try:
            from distributed import Client, as_completed as dask_completed
        except ImportError:
            raise ConfigError("--scheduler", "needs dask.distributed "
                              "(pip install 'dask[distributed]')") from None
        with Client(scheduler) as client:
            futures = [client.submit(run_one, *job, pure=False) for job in jobs]
            for fut in dask_completed(futures):
                yield fut.result()
        return
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        for job in jobs:
            yield run_one(*job)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_one, *job) for job in jobs]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        except BaseException:
            for f in futures:
                f.cancel()
            raise
