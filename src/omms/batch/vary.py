"""The vary-spec language: ``--vary KEY=SPEC``, what it draws, and the scenario it makes.

Run ``i`` (0-based) of a batch gets ``seed = base seed + i`` and, for each
``--vary KEY=SPEC``, a value drawn from a generator seeded by
``(base seed, i, position of the KEY in the list)``. The draws do not depend
on how many runs the batch has, nor on the order in which runs finish. SPEC is one of:

=========================  ===================================================
``uniform(a, b)``          uniform in [a, b)
``loguniform(a, b)``       log-uniform in [a, b), 0 < a <= b (a gain that spans decades)
``normal(mu, sigma)``      normal
``lognormal(mu, sigma)``   log-normal (of the underlying normal)
``choice(a, b, ...)``      one of the values, equally likely
``grid(a, b, n)``          n evenly spaced values from a to b
``values(a, b, ...)``      the listed values
=========================  ===================================================

The values of ``choice`` and ``values`` are numbers (``2``, ``1.5e-3``), booleans
(``true``/``false``, or ``True``/``False``) or strings, either quoted (``'random'``,
``"random"``; needed for a string with a comma, a space or a quote) or bare
(``choice(random, binary)``: a bare word -- a letter or ``_`` then letters, digits,
``_``, ``.``, ``-`` -- that is not a number or a boolean is taken as a string).

``grid`` and ``values`` are not random: all of them together form a Cartesian
product, enumerated in order, and run ``i`` takes entry ``i mod size``.
KEY is a dotted scenario key (``controller.gains.Q``), optionally with an index
for one component of a vector (``controller.gains.K[2]``); a scalar drawn for a
vector key sets all its components. ``seed`` cannot be varied (run ``i`` has seed
``base seed + i``; set the base with ``--set seed=N``).

:func:`parse_vary` reads one item, :func:`parse_specs` a list of them (a key given twice
refused), :func:`override` turns a value for a spec into the ``--set`` item that applies
it, and :func:`expand` makes a batch's runs. Every refusal is a
:class:`~omms.config.ConfigError` naming the ``--vary`` item.
"""
from __future__ import annotations

import ast
import dataclasses
import itertools
import re
from dataclasses import dataclass
from typing import Iterable, NamedTuple

import numpy as np
import tomli_w

from ..config import ConfigError
from ..scenario import Scenario, apply_overrides

__all__ = ["RANDOM", "FIXED", "VarySpec", "Variant", "parse_vary", "parse_specs", "override",
           "expand"]

#: The random kinds and how many arguments each takes (None: one or more).
RANDOM = {"uniform": 2, "loguniform": 2, "normal": 2, "lognormal": 2, "choice": None}
#: The kinds that list fixed values (enumerated as a Cartesian product).
FIXED = {"grid": 3, "values": None}
_KINDS = {**RANDOM, **FIXED}
_SPEC = re.compile(r"^\s*([a-z]+)\s*\((.*)\)\s*$")
_BARE = re.compile(r"^[A-Za-z_][\w.\-]*$")
_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")


@dataclass(frozen=True)
class VarySpec:
    """One ``--vary KEY=SPEC``: the key, optional component index, kind and arguments."""

    key: str
    index: int | None
    kind: str
    args: tuple

    @property
    def column(self) -> str:
        """The name of its column in ``runs.csv`` (``KEY`` or ``KEY[i]``)."""
        return self.key if self.index is None else f"{self.key}[{self.index}]"

    @property
    def fixed(self) -> bool:
        """Whether it lists fixed values (``grid``, ``values``) rather than drawing."""
        return self.kind in FIXED

    def __str__(self) -> str:
        """``KEY=SPEC`` again (what :func:`parse_vary` reads)."""
        return f"{self.column}={self.kind}({', '.join(repr(a) for a in self.args)})"

    def fixed_values(self) -> list:
        if self.kind == "grid":
            a, b, n = self.args
            return list(np.linspace(a, b, int(n)))
        return list(self.args)

    def draw(self, rng: np.random.Generator):
        if self.kind == "uniform":
            return float(rng.uniform(*self.args))
        if self.kind == "loguniform":
            a, b = self.args
            return float(np.exp(rng.uniform(np.log(a), np.log(b))))
        if self.kind == "normal":
            return float(rng.normal(*self.args))
        if self.kind == "lognormal":
            return float(rng.lognormal(*self.args))
        return self.args[int(rng.integers(len(self.args)))]


class Variant(NamedTuple):
    """One run of a batch (:func:`expand`): its id, its scenario, and the values drawn."""

    run: int
    scenario: Scenario
    drawn: dict


def _split_args(text: str) -> list[str]:
    """The comma-separated items of a SPEC's parentheses (commas inside quotes kept)."""
    items, cur, quote = [], [], None
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
            cur.append(ch)
        elif ch == ",":
            items.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    items.append("".join(cur))
    if len(items) > 1 and not items[-1].strip():
        items.pop()                       # a trailing comma, as Python allows
    return [s.strip() for s in items]


def _arg_value(item: str):
    """One SPEC argument: a Python/TOML literal, ``true``/``false``, or a bare word."""
    if item in ("true", "false"):
        return item == "true"
    try:
        return ast.literal_eval(item)
    except (ValueError, SyntaxError):
        if _BARE.match(item):
            return item
        raise


def parse_vary(item: str, *, constant_range: bool = True) -> VarySpec:
    """Parse ``"KEY=SPEC"`` (module docstring); raises ConfigError naming the item.

    ``constant_range=False`` refuses a range that is one value (``uniform(a, a)``, which a
    batch takes as a constant): ``a < b`` is needed (a search, omms.tune).
    """
    key, sep, spec = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError("--vary", f"expected KEY=SPEC, got {item!r}")
    index = None
    m = _INDEXED.match(key)
    if m:
        key, index = m.group(1), int(m.group(2))
    if key == "seed":
        raise ConfigError("--vary seed", "cannot be varied: run i has seed = base seed + i "
                          "(set the base with --set seed=N)")
    m = _SPEC.match(spec)
    if not m or m.group(1) not in _KINDS:
        raise ConfigError(f"--vary {key}", "SPEC must be uniform(a,b), loguniform(a,b), "
                          "normal(mu,sigma), lognormal(mu,sigma), choice(...), grid(a,b,n) "
                          "or values(...)")
    kind = m.group(1)
    try:
        items = _split_args(m.group(2)) if m.group(2).strip() else []
        if any(not s for s in items):
            raise ValueError("empty item")
        args = tuple(_arg_value(s) for s in items)
    except (ValueError, SyntaxError):
        raise ConfigError(f"--vary {key}", f"cannot read the arguments of {spec.strip()!r} "
                          "(numbers, true/false, 'quoted' or bare-word strings)") from None
    _check_args(f"--vary {key}", kind, args, spec=spec.strip(), constant_range=constant_range)
    return VarySpec(key, index, kind, args)


def _check_args(where: str, kind: str, args: tuple, *, spec: str, constant_range: bool) -> None:
    need = _KINDS[kind]
    if need is not None and len(args) != need:
        raise ConfigError(where, f"{kind} takes {need} arguments, got {len(args)}")
    if not args:
        raise ConfigError(where, f"{kind} needs at least one value")
    numeric = kind in ("uniform", "loguniform", "normal", "lognormal", "grid")
    if numeric and not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args):
        raise ConfigError(where, f"{kind} takes numbers, got {spec!r}")
    if kind in ("normal", "lognormal") and args[1] < 0:
        raise ConfigError(where, f"{kind}(mu, sigma) needs sigma >= 0")
    if kind in ("uniform", "loguniform"):
        a, b = args
        if b < a:
            raise ConfigError(where, f"{kind}(a, b) needs a {'<=' if constant_range else '<'} b")
        if kind == "loguniform" and not a > 0:
            raise ConfigError(where, "loguniform(a, b) needs a > 0")
        if not constant_range and not a < b:
            raise ConfigError(where, f"{kind}(a, b) needs a < b (got {a:g}, {b:g})")
    if kind == "grid" and (int(args[2]) != args[2] or args[2] < 1):
        raise ConfigError(where, "grid(a, b, n) needs a whole n >= 1")
    if not numeric and not all(isinstance(a, (int, float, str, bool)) for a in args):
        raise ConfigError(where, f"{kind} takes numbers, strings or booleans")


def parse_specs(vary: Iterable[str | VarySpec]) -> list[VarySpec]:
    """The specs of ``--vary`` items (strings parsed, specs kept); a column given twice is
    refused (ConfigError)."""
    specs = [parse_vary(v) if isinstance(v, str) else v for v in vary]
    seen = set()
    for s in specs:
        if s.column in seen:
            raise ConfigError(f"--vary {s.column}", "given twice")
        seen.add(s.column)
    return specs


def override(base: Scenario, spec: VarySpec, value) -> str:
    """The ``--set`` item (``KEY=TOML``) that gives ``spec``'s key ``value`` in ``base``.

    A scalar for a vector key sets all its components, ``KEY[i]`` one of them. Refused
    (ConfigError): a key that does not exist, a table, an index of a scalar or out of range.
    """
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


def expand(base: Scenario, n_runs: int, vary: Iterable[str | VarySpec] = ()) -> list[Variant]:
    """The batch's runs, ``Variant(run, scenario, drawn)`` for ``run = 0 .. n_runs-1``
    (module docstring); every scenario validated (ConfigError)."""
    specs = parse_specs(vary)
    fixed = [s for s in specs if s.fixed]
    product = list(itertools.product(*[s.fixed_values() for s in fixed])) or [()]
    runs = []
    for i in range(n_runs):
        drawn = {}
        overrides = []
        combo = dict(zip((s.column for s in fixed), product[i % len(product)]))
        for j, s in enumerate(specs):
            if s.fixed:
                value = combo[s.column]
            else:
                value = s.draw(np.random.default_rng([base.seed, i, j]))
            value = value.item() if isinstance(value, np.generic) else value
            drawn[s.column] = value
            overrides.append(override(base, s, value))
        run = apply_overrides(base, overrides) if overrides else base
        # The seed is a validated integer's sum: no need to validate the whole scenario again.
        runs.append(Variant(i, dataclasses.replace(run, seed=base.seed + i), drawn))
    return runs
