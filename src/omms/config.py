"""Typed, frozen, validated configuration records.

Every parameter record in omms is a frozen dataclass whose fields carry
metadata: the SI unit, where the value comes from (table or equation of the
paper) and a check.  :func:`from_dict` builds a record from a plain mapping (a
TOML table), rejecting unknown keys, wrong types and values that fail their
check with a :class:`ConfigError` that names the field and the reason, so that
a bad scenario never becomes a traceback or a silently wrong run.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import typing
from dataclasses import field
from typing import Any, Callable, Mapping

__all__ = ["ConfigError", "param", "from_dict", "to_dict", "positive", "nonnegative",
           "finite", "one_of", "replace_path", "install_hint"]


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range.

    Parameters
    ----------
    path : str
        Dotted name of the offending field, e.g. ``"robot.arm.m1"``.
    reason : str
        Why the value is rejected.
    """

    def __init__(self, path: str, reason: str):
        self.path = path
        self.reason = reason
        super().__init__(f"{path}: {reason}" if path else reason)

    def __reduce__(self):
        # Rebuilt from (path, reason), not from the message: a worker process's error
        # reaches the batch's driver whole (pickle would call ConfigError(message)).
        return (type(self), (self.path, self.reason))


def one_line(exc: BaseException) -> str:
    """An error as one line of text (a table's cell, a message): a ConfigError as its message
    (``FIELD: reason``), another exception as ``Type: message``; line breaks and runs of
    spaces made one space, at most 500 characters."""
    text = str(exc) if isinstance(exc, ConfigError) else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split())[:500]


Check = Callable[[Any], "str | None"]


def positive(v: Any) -> str | None:
    vals = v if isinstance(v, tuple) else (v,)
    return None if all(x > 0 for x in vals) else "must be > 0"


def nonnegative(v: Any) -> str | None:
    vals = v if isinstance(v, tuple) else (v,)
    return None if all(x >= 0 for x in vals) else "must be >= 0"


def plausible(lo: float, hi: float, unit: str = "", zero: bool = False) -> Check:
    """A check for a physical value of a robot of this class (a table-top mobile manipulator
    of a few kg to a few hundred, docs/reliability.md): ``lo < v <= hi`` (``lo <= v`` with
    ``zero``). Finite but absurd values (a 1e308 kg link) are refused rather than run to a
    meaningless "completed"."""
    u = f" {unit}" if unit else ""
    low = "[" if zero else "("

    def check(v: Any) -> str | None:
        vals = v if isinstance(v, tuple) else (v,)
        if not all(lo <= x if zero else lo < x for x in vals):
            return f"must be {'>=' if zero else '>'} {lo:g}{u}"
        if all(x <= hi for x in vals):
            return None
        return (f"must be in {low}{lo:g}, {hi:g}]{u}, the plausible range for a robot of this "
                "class (docs/reliability.md)")
    check.bounds = (lo, hi)  # type: ignore[attr-defined]
    return check


def count(lo: int, hi: int, why: str = "") -> Check:
    """A check for a whole number of things (steps, samples, rollers): ``lo <= v <= hi``.
    The upper bound keeps an absurd count from a run that would never end."""
    def check(v: Any) -> str | None:
        return None if lo <= v <= hi else f"must be between {lo} and {hi}{why}"
    check.range = (lo, hi)  # type: ignore[attr-defined]
    return check


def finite(v: Any) -> str | None:
    vals = v if isinstance(v, tuple) else (v,)
    return None if all(math.isfinite(x) for x in vals) else "must be finite"


def one_of(*choices: str) -> Check:
    def check(v: Any) -> str | None:
        return None if v in choices else f"must be one of {', '.join(choices)} (got {v!r})"
    check.choices = choices  # type: ignore[attr-defined]
    return check


def param(default: Any, unit: str = "", source: str = "", check: Check | None = None,
          *, doc: str = "") -> Any:
    """Declare a dataclass field with its unit, source and check."""
    md = {"unit": unit, "source": source, "check": check, "doc": doc}
    if isinstance(default, (list, dict)):
        raise TypeError("mutable defaults are not allowed; use tuples")
    return field(default=default, metadata=md)


def _type_check(path: str, tp: Any, v: Any) -> Any:
    """Coerce ``v`` to the annotated type ``tp`` or raise ConfigError."""
    origin = typing.get_origin(tp)
    if tp is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(path, f"expected a number, got {type(v).__name__} {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise ConfigError(path, "must be finite")
        return v
    if tp is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(path, f"expected an integer, got {type(v).__name__} {v!r}")
        return v
    if tp is bool:
        if not isinstance(v, bool):
            raise ConfigError(path, f"expected true or false, got {v!r}")
        return v
    if tp is str:
        if not isinstance(v, str):
            raise ConfigError(path, f"expected a string, got {type(v).__name__} {v!r}")
        return v
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) != 2 or args[1] is not Ellipsis:
            if not isinstance(v, (list, tuple)):
                raise ConfigError(path, f"expected a list of {len(args)} numbers, got {v!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            if not isinstance(v, (list, tuple)):
                what = "tables" if dataclasses.is_dataclass(args[0]) else "values"
                raise ConfigError(path, f"expected a list of {what}, got {v!r}")
            return tuple(_type_check(f"{path}[{i}]", args[0], x) for i, x in enumerate(v))
        if len(v) != len(args):
            raise ConfigError(path, f"expected {len(args)} values, got {len(v)}")
        return tuple(_type_check(f"{path}[{i}]", a, x) for i, (a, x) in enumerate(zip(args, v)))
    if dataclasses.is_dataclass(tp):
        if not isinstance(v, Mapping):
            raise ConfigError(path, f"expected a table, got {v!r}")
        return from_dict(tp, v, path)
    raise TypeError(f"unsupported field type {tp!r} at {path}")


@functools.lru_cache(maxsize=None)
def _type_hints(cls: type) -> dict:
    # Resolving the annotations is the slow part of loading a scenario; classes do not change.
    return typing.get_type_hints(cls)


def from_dict(cls: type, data: Mapping[str, Any], path: str = "") -> Any:
    """Build the frozen dataclass ``cls`` from ``data``, validating every field.

    Missing keys take the field's default; unknown keys, wrong types and failed
    checks raise :class:`ConfigError` naming the dotted field path.
    """
    hints = _type_hints(cls)
    names = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in names:
            raise ConfigError(_join(path, key),
                              f"unknown key (allowed: {', '.join(sorted(names))})")
    kwargs = {}
    for name, f in names.items():
        fpath = _join(path, name)
        if name in data:
            value = _type_check(fpath, hints[name], data[name])
        elif f.default is not dataclasses.MISSING:
            value = f.default
        elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            value = f.default_factory()  # type: ignore[misc]
        else:
            raise ConfigError(fpath, "missing required value")
        check = f.metadata.get("check")
        if check is not None:
            msg = check(value)
            if msg:
                raise ConfigError(fpath, msg)
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        # Cross-field checks in __post_init__ name their field relative to cls.
        raise ConfigError(_join(path, exc.path), exc.reason) from None


def to_dict(obj: Any) -> dict:
    """Plain nested dict (tuples as lists) of a config dataclass, for TOML output."""
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = [to_dict(x) if dataclasses.is_dataclass(x) else x for x in v]
        else:
            out[f.name] = v
    return out


def replace_path(obj: Any, dotted: str, value: Any, root: str = "") -> Any:
    """Return a copy of nested dataclass ``obj`` with field ``dotted`` set to ``value``.

    ``value`` is validated exactly as a scenario file's value would be.
    """
    head, _, rest = dotted.partition(".")
    names = {f.name: f for f in dataclasses.fields(obj)}
    here = _join(root, head)
    if head not in names:
        raise ConfigError(here, f"unknown key (allowed: {', '.join(sorted(names))})")
    current = getattr(obj, head)
    if rest:
        if not dataclasses.is_dataclass(current):
            raise ConfigError(here, "is not a table")
        new = replace_path(current, rest, value, here)
    else:
        new = value
    data = to_dict(obj)
    data[head] = to_dict(new) if dataclasses.is_dataclass(new) else new
    return from_dict(type(obj), data, root)


def _join(a: str, b: str) -> str:
    return f"{a}.{b}" if a else b


def install_hint(extra: str) -> str:
    """How to install an optional part of omms, in words that work from a source checkout:
    ``pip install -e '.[EXTRA]'`` in the omms folder, or the packages themselves, as the
    installed package's metadata lists them for ``extra`` (pyproject.toml's extras: their one
    declaration)."""
    import importlib.metadata as md
    try:
        reqs = md.requires("omms") or []
    except md.PackageNotFoundError:
        reqs = []
    pkgs = [r.split(";")[0].strip() for r in reqs
            if f'extra == "{extra}"' in r.replace("'", '"')]
    pkgs = [p for p in pkgs if not p.startswith("omms")]
    alt = (", or pip install " + " ".join(f"'{p}'" for p in pkgs)) if pkgs else ""
    return f"pip install -e '.[{extra}]' in the omms folder{alt}"
