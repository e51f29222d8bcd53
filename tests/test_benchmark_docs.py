"""The measured tables of docs/control-system.md are benchmarks/realtime.py's, to the character.

The document quotes the benchmark's output between ``<!-- benchmarks/realtime.py:PART -->``
and ``<!-- end -->``; ``python benchmarks/realtime.py --docs docs/control-system.md`` writes
them from ``benchmarks/realtime.json``. A block edited by hand, or a JSON re-measured without
rewriting the document, fails here: the figures cannot go stale silently.
"""
import importlib.util
import json
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location("bench_realtime",
                                                  ROOT / "benchmarks" / "realtime.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_documents_blocks_are_the_benchmarks_output():
    bench = _bench()
    results = json.loads((ROOT / "benchmarks" / "realtime.json").read_text())
    doc = (ROOT / "docs" / "control-system.md").read_text()
    found = {m.group(2): m.group(3) for m in bench.MARK.finditer(doc)}
    assert set(found) == set(bench.TABLES), sorted(found)
    want = bench.blocks(results)
    for name, text in found.items():
        assert name in want, f"benchmarks/realtime.json has no part {name!r}"
        assert text == want[name], f"docs/control-system.md's {name!r} block is not the JSON's"


def test_the_lockstep_figure_it_quotes_is_an_equality():
    results = json.loads((ROOT / "benchmarks" / "realtime.json").read_text())
    eq = results["lockstep"]["run"]["equal"]
    assert eq["worst"] == 0.0 and eq["identical_columns"] == eq["columns"]
