"""docs/scenario.md is the schema the code has: written from the fields' metadata.

The reference lists every key of a scenario with its type, default, unit, check and source
(omms.scenario.schema, from the ``param(...)`` declarations). A field added, a default or a
unit changed without rewriting the document fails here; and the walk itself is checked
against the scenario it describes: every leaf it lists is a key a scenario file may set,
and its default is the value a scenario without it gets.
"""
import pathlib

import omms
import omms.config
from omms import scenario as sc
from omms.config import to_dict
from omms.scenario import schema

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_docs_scenario_md_is_the_schema_the_code_has():
    doc = (ROOT / "docs" / "scenario.md").read_text()
    assert doc == schema.markdown(), ("docs/scenario.md is stale: python -m "
                                      "omms.scenario.schema --write docs/scenario.md")


def _get(tree: dict, table: str, key: str):
    node = tree
    for part in filter(None, table.split(".")):
        if part.endswith("[]"):
            node = node[part[:-2]][0]
        else:
            node = node[part]
    return node[key]


def test_every_leaf_is_a_key_with_its_default():
    # The defaults of a scenario that sets nothing (the dataclasses' own), against the
    # walk's: the document cannot state a default the loader does not give. (Lists of
    # tables, [[path.segments]], are checked on the default scenario's first segment.)
    default = to_dict(sc.Scenario())
    leaves = schema.leaves()
    assert len(leaves) > 150
    seen = set()
    for leaf in leaves:
        got = _get(default, leaf.table, leaf.key)
        if leaf.table.endswith("segments[]"):
            continue                     # the first segment's own kind decides its keys
        want = list(leaf.default) if isinstance(leaf.default, tuple) else leaf.default
        assert got == want, (leaf.table, leaf.key, got, leaf.default)
        seen.add((leaf.table, leaf.key))
    assert len(seen) == len({(lf.table, lf.key) for lf in leaves
                             if not lf.table.endswith("segments[]")})


def test_every_documented_key_is_taken_by_the_loader_at_its_documented_default():
    # Each scalar key set, through --set's path, to the default the document states, on a
    # scenario (realistic) where many differ from it: the key exists where the document
    # puts it, and its value reaches the scenario.
    base = to_dict(omms.load("realistic"))
    changed = 0
    for leaf in schema.leaves():
        if leaf.table.endswith("[]") or leaf.type.startswith("[") or leaf.default is None:
            continue
        key = f"{leaf.table}.{leaf.key}" if leaf.table else leaf.key
        value = leaf.default
        text = ("true" if value else "false") if isinstance(value, bool) else (
            f"'{value}'" if isinstance(value, str) else repr(value))
        try:
            s = omms.load("realistic", [f"{key}={text}"])
        except omms.config.ConfigError as exc:
            # A cross-field rule of realistic's other values (a hardware-only option, say):
            # the key itself was found (the error names another reason than "unknown key").
            assert "unknown key" not in str(exc), (key, exc)
            continue
        assert _get(to_dict(s), leaf.table, leaf.key) == value, key
        changed += _get(base, leaf.table, leaf.key) != value
    assert changed >= 10          # (20 of them, today)
