"""The scenario schema, written from the fields themselves: ``docs/scenario.md``.

Every key of a scenario is a field of a frozen dataclass (omms.scenario.Scenario and the
records it holds) declared with :func:`omms.config.param`: its type, default, SI unit,
source (the paper's table or equation, or what it means) and check. :func:`leaves` walks
that tree; :func:`markdown` renders it, one table per TOML table, so that the reference
cannot say other defaults or units than the code has (tests/test_scenario_schema.py holds
the document against it)::

    python -m omms.scenario.schema --write docs/scenario.md
"""
from __future__ import annotations

import dataclasses
import sys
import typing
from typing import Any, NamedTuple

from ..config import finite, nonnegative, positive
from . import Scenario

__all__ = ["Leaf", "leaves", "markdown", "main"]


class Leaf(NamedTuple):
    """One key of the schema."""
    table: str        # the TOML table, "" for the top level ("path.segments[]" for a list)
    key: str
    type: str         # "float", "int", "bool", "str", "[float, float, float]", ...
    default: Any
    unit: str
    source: str
    allowed: str      # what the check admits, in words ("" for any value of the type)


def _type_name(tp) -> str:
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"[{_type_name(args[0])}, ...]"
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    return getattr(tp, "__name__", str(tp))


def _allowed(check) -> str:
    if check is None:
        return ""
    if hasattr(check, "allowed"):
        return check.allowed
    if check is positive:
        return "> 0"
    if check is nonnegative:
        return ">= 0"
    if check is finite:
        return "finite"
    if hasattr(check, "choices"):
        return ", ".join(f"`{c}`" for c in check.choices)
    if hasattr(check, "bounds"):
        lo, hi = check.bounds
        return f"{lo:g} < v <= {hi:g}"
    if hasattr(check, "range"):
        lo, hi = check.range
        return f"{lo:g} to {hi:g}"
    doc = (check.__doc__ or "").strip().splitlines()
    return doc[0].rstrip(".") if doc else "checked"


def leaves(cls: type = Scenario, table: str = "") -> list[Leaf]:
    """Every key of ``cls`` and of the tables it holds, depth first, in field order."""
    hints = typing.get_type_hints(cls)
    out, tables = [], []
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        path = f"{table}.{f.name}" if table else f.name
        if dataclasses.is_dataclass(tp):
            tables.append((tp, path))
            continue
        args = typing.get_args(tp)
        if (typing.get_origin(tp) is tuple and len(args) == 2 and args[1] is Ellipsis
                and dataclasses.is_dataclass(args[0])):
            tables.append((args[0], path + "[]"))
            continue
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)
        md = f.metadata
        out.append(Leaf(table, f.name, _type_name(tp), default, md.get("unit", ""),
                        md.get("source", "") or md.get("doc", ""), _allowed(md.get("check"))))
    for tp, path in tables:
        out += leaves(tp, path)
    return out


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def markdown() -> str:
    """docs/scenario.md: the schema, one table per TOML table, from the fields."""
    lines = ["# Scenario files: every key", "",
             "<!-- Written by `python -m omms.scenario.schema --write docs/scenario.md` from the "
             "fields of omms.scenario.Scenario; tests/test_scenario_schema.py fails when it "
             "no longer matches. -->", "",
             "A scenario is a TOML file (or a built-in name: `omms scenarios`). Every table and "
             "key is optional: what is left out takes the default below, which is the paper's "
             "Section 5.1 value where the paper gives one. `base = \"NAME\"` (a built-in or a "
             "file) starts from another scenario; `--set KEY=VALUE` (the CLI) or "
             "`omms.load(name, overrides)` change keys after loading. A key or value the schema "
             "does not allow is refused in one line naming it (`omms: error: robot.arm.m1: must "
             "be > 0`). Units are SI (angles in rad) unless the key's name says `_deg` or "
             "`_mm`.", "",
             "| key | type | default | unit | allowed | source, meaning |",
             "|---|---|---|---|---|---|", "| `base` | str | - | | a built-in name or a TOML "
             "file | start from this scenario |"]
    current = None
    for leaf in leaves():
        if leaf.table != current:
            current = leaf.table
            if current:
                lines += ["", f"## [{current}]" if not current.endswith("[]")
                          else f"## [[{current[:-2]}]]", "",
                          "| key | type | default | unit | allowed | source, meaning |",
                          "|---|---|---|---|---|---|"]
        default = "(required)" if leaf.default is None else f"`{_toml(leaf.default)}`"
        lines.append(f"| `{leaf.key}` | {_cell(leaf.type)} | {default} | {_cell(leaf.unit)} | "
                     f"{_cell(leaf.allowed)} | {_cell(leaf.source)} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = markdown()
    if argv[:1] == ["--write"] and len(argv) == 2:
        with open(argv[1], "w") as fh:
            fh.write(text)
        return 0
    if argv:
        print("usage: python -m omms.scenario.schema [--write FILE]", file=sys.stderr)
        return 2
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
