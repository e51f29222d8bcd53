"""The package's shape, read from its imports (docs/develop.md, "Layout").

Every import between omms's modules is read from the source with ``ast`` (those inside
functions too: a lazy import is still a dependency). The checks: no circle among the
packages nor among the modules; the kernels import only ``math``, ``numpy`` (and
``typing``, ``enum`` for their declarations) and each other;
the version module at the ground; no module reaching back up into the package root
``omms/__init__.py``; importing omms registers nothing and loads no optional dependency;
every module under 600 lines, or saying at its top why it is longer.
"""
from __future__ import annotations

import ast
import os
import subprocess
import sys

import pytest

import omms

ROOT = os.path.dirname(omms.__file__)
LIMIT = 600      # lines


def _modules():
    for d, _, files in os.walk(ROOT):
        for f in sorted(files):
            if f.endswith(".py"):
                path = os.path.join(d, f)
                rel = os.path.relpath(path, os.path.dirname(ROOT))[:-3].replace(os.sep, ".")
                yield (rel[:-len(".__init__")] if rel.endswith(".__init__") else rel), path


def _is_module(dotted: str) -> bool:
    p = os.path.join(os.path.dirname(ROOT), *dotted.split("."))
    return os.path.exists(p + ".py") or os.path.isdir(p)


def _imports(name: str, path: str) -> list[tuple[str, str]]:
    """(module imported, the top-level name) for every import in ``path``."""
    package = name if path.endswith("__init__.py") else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(open(path).read(), path)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.append((sub if _is_module(sub) else target, a.name))
        elif isinstance(node, ast.Import):
            out += [(a.name, a.name) for a in node.names]
    return out


GRAPH = {name: [t for t, _ in _imports(name, path)] for name, path in _modules()}
PATHS = dict(_modules())


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "omms"


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if not state.get(v):
                found = visit(v)
                if found:
                    return found
        stack.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if not state.get(u):
            found = visit(u)
            if found:
                return found
    return None


def test_the_walk_finds_the_imports_it_should():
    """The reader itself: known edges are there (a reader that saw nothing would pass all)."""
    assert "omms.kernels.tick" in GRAPH["omms.kernels.loop"]
    assert "omms.sim.simulation" in GRAPH["omms"]
    assert any(t.startswith("omms.scenario") for t in GRAPH["omms.cli.run"])
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_no_circle_among_the_packages():
    packages: dict[str, set[str]] = {}
    for module, targets in GRAPH.items():
        for t in targets:
            if t.startswith("omms") and _package(t) != _package(module):
                packages.setdefault(_package(module), set()).add(_package(t))
    packages.pop("omms", None)          # the root re-exports the API, and nothing imports it
    packages.pop("__main__", None)
    assert _cycle(packages) is None, f"packages import each other in a circle: {_cycle(packages)}"


def test_no_circle_among_the_modules():
    graph = {m: {t for t in ts if t.startswith("omms") and t != m} for m, ts in GRAPH.items()}
    # A package's __init__ that re-exports its own modules is not a circle with them.
    for m in graph:
        graph[m] = {t for t in graph[m] if not (m.startswith(t + ".") and t in GRAPH
                                                and PATHS[t].endswith("__init__.py"))}
    assert _cycle(graph) is None, f"modules import each other in a circle: {_cycle(graph)}"


def test_kernels_import_only_math_numpy_and_each_other():
    """(and the declarations' ``typing`` and ``enum``): what numba compiles, nothing more."""
    for module, targets in GRAPH.items():
        if module.startswith("omms.kernels"):
            bad = [t for t in targets if t.split(".")[0] not in ("math", "numpy", "__future__",
                                                                   "typing", "enum")
                   and not t.startswith("omms.kernels")]
            assert not bad, f"{module} imports {bad}"


def test_the_version_is_at_the_ground():
    assert not [t for t in GRAPH["omms._version"] if t.startswith("omms")]


def test_nothing_imports_the_package_root():
    """``omms/__init__.py`` is the users' door; a module inside importing it would run (and
    depend on) the whole API on its way, an import up."""
    for module, path in PATHS.items():
        if module in ("omms", "omms.__main__"):
            continue
        up = [name for target, name in _imports(module, path) if target == "omms"]
        assert not up, f"{module} imports {up} from the package root"


def test_importing_omms_registers_nothing_and_loads_no_extra():
    code = ("import sys, omms\n"
            "heavy = [m for m in ('gymnasium', 'mujoco', 'plotly', 'optuna', 'dask', 'serial',"
            " 'pandas', 'pyarrow', 'matplotlib', 'jinja2') if m in sys.modules]\n"
            "print(','.join(heavy))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert out.stdout.strip() == "", f"import omms loaded {out.stdout.strip()}"


@pytest.mark.parametrize("module", sorted(PATHS))
def test_modules_are_short_or_say_why(module):
    path = PATHS[module]
    with open(path) as fh:
        text = fh.read()
    lines = text.count("\n")
    if lines <= LIMIT:
        return
    doc = ast.get_docstring(ast.parse(text)) or ""
    assert f"longer than {LIMIT} lines" in doc.lower(), (
        f"{module} has {lines} lines: split it, or say at its top why it is "
        f"'longer than {LIMIT} lines'")


#: Called by the loop with positional arguments (the law and plant slots' interface).
SLOT_METHODS = {("omms.sim.laws", "control"), ("omms.envs", "control"),
                ("omms.twin.plant", "hold"), ("omms.twin.plant", "advance")}


def test_public_functions_take_at_most_four_positional_parameters():
    """Beyond four, a parameter is keyword-only: a call names what it sets. (The kernels are
    exempt: numba compiles positional calls; so are the slots the loop calls.)"""
    many = []
    for module, path in PATHS.items():
        if module.startswith("omms.kernels"):
            continue
        for node in ast.walk(ast.parse(open(path).read(), path)):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            if node.name.startswith("_") and node.name != "__init__":
                continue
            if (module, node.name) in SLOT_METHODS:
                continue
            names = [a.arg for a in node.args.posonlyargs + node.args.args]
            if names and names[0] in ("self", "cls"):
                names = names[1:]
            if len(names) > 4:
                many.append(f"{module}.{node.name} ({len(names)})")
    assert not many, "more than four positional parameters: " + ", ".join(many)
