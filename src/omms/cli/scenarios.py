"""``omms scenarios`` and ``omms show``: the built-in scenarios, and one scenario fully resolved."""
from __future__ import annotations

from .common import scenario_arguments


def add_parser(sub) -> None:
    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=command)
    s = sub.add_parser("show", help="print a scenario, fully resolved, as TOML")
    scenario_arguments(s, None, "override a scenario value (repeatable)")
    s.set_defaults(func=show)


def command(args) -> int:
    from .. import scenario as sc
    names = sc.builtin_names()
    width = max(len(n) for n in names)
    for name in names:
        print(f"{name:<{width}}  {sc.load(name).description}")
    return 0


def show(args) -> int:
    from .. import scenario as sc
    print(sc.dumps(sc.load(args.name, args.set or [])), end="")
    return 0
