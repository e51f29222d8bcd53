"""The search space: the scenario keys searched, each a range or a choice, and its scenarios.

``--vary KEY=SPEC`` as ``omms batch`` reads it (omms.batch.vary), restricted to what can
be searched: ``uniform(a, b)`` and ``loguniform(a, b)`` with a < b (and a > 0 for
``loguniform``), ``choice(...)`` of two values or more. :func:`parse_space` reads the
items, :func:`check_space` refuses a range whose ends give an invalid scenario, and
:func:`scenario_of` is the scenario of a trial's values.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

from .. import batch
from ..config import ConfigError
from ..scenario import Scenario, apply_overrides

__all__ = ["SEARCHABLE", "Param", "parse_space", "check_space", "scenario_of"]

#: The kinds of SPEC a search takes.
SEARCHABLE = ("uniform", "loguniform", "choice")


@dataclass(frozen=True)
class Param:
    """One searched key: the ``--vary`` spec (``uniform``, ``loguniform`` or ``choice``)."""

    spec: batch.VarySpec

    @property
    def name(self) -> str:
        return self.spec.column

    def distribution(self):
        """optuna's distribution of this parameter."""
        from optuna.distributions import CategoricalDistribution, FloatDistribution
        if self.spec.kind == "choice":
            return CategoricalDistribution(self.spec.args)
        a, b = (float(x) for x in self.spec.args)
        return FloatDistribution(a, b, log=self.spec.kind == "loguniform")

    def override(self, base: Scenario, value) -> str:
        """The ``--set`` item giving this key ``value`` (omms.batch.vary.override)."""
        return batch.override(base, self.spec, value)


def _param(item: str) -> Param:
    key, sep, spec = item.partition("=")
    if key.strip() == "seed":
        raise ConfigError("--vary seed", "is not searched: the tuning seeds are seed + 0 .. "
                          "seed + K-1 (--seeds K), the held-out ones follow (--holdout H)")
    s = spec.strip()
    if sep and s and "(" not in s:
        raise ConfigError(f"--vary {key.strip()}", f"{s!r} is a fixed value: nothing to "
                          "search (give uniform(a,b), loguniform(a,b) or choice(...); "
                          "set fixed values in the scenario)")
    p = batch.parse_vary(item, constant_range=False)
    where = f"--vary {p.column}"
    if p.kind not in SEARCHABLE:
        what = ("a list of fixed values" if p.fixed
                else "a distribution to draw from, not a range")
        raise ConfigError(where, f"{p.kind}(...) is {what}: nothing to search (give "
                          "uniform(a,b), loguniform(a,b) or choice(...))")
    if p.kind == "choice" and len(set(p.args)) < 2:
        raise ConfigError(where, "choice(...) needs two different values or more")
    return Param(p)


def parse_space(items: Iterable[str]) -> tuple[Param, ...]:
    """The search space of ``--vary`` items; ConfigError for anything that is not a range.

    ``uniform(a, b)`` and ``loguniform(a, b)`` need a < b (and a > 0 for ``loguniform``);
    ``choice(...)`` at least two values. A fixed value, ``grid``/``values``, a drawn
    ``normal``/``lognormal`` and ``seed`` are refused: there is nothing to search.
    """
    params = tuple(_param(item) for item in items)
    if not params:
        raise ConfigError("--vary", "give at least one KEY=SPEC to search, e.g. "
                          "--vary 'controller.gains.Q=loguniform(10,100)'")
    names = [p.name for p in params]
    for n in names:
        if names.count(n) > 1:
            raise ConfigError(f"--vary {n}", "given twice")
    return params


def scenario_of(base: Scenario, params: Iterable[Param], values: dict) -> Scenario:
    """``base`` with each parameter set to its value in ``values`` (by name)."""
    return apply_overrides(base, [p.override(base, values[p.name]) for p in params])


def check_space(base: Scenario, params: Iterable[Param], duration: float | None) -> None:
    """Every key exists and both ends of each range (every choice) give a valid scenario,
    and ``duration`` (s) is one ``omms run`` takes (ConfigError)."""
    from ..sim.simulation import run_steps
    for p in params:
        for v in p.spec.args:            # a range's ends, or every choice
            item = p.override(base, v)    # an unknown key or index: batch's own error
            try:
                apply_overrides(base, [item])
            except ConfigError as exc:
                raise ConfigError(f"--vary {p.name}", f"{v!r} is refused: {exc}") from None
    run_steps(base, duration)
