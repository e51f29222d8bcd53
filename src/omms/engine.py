"""Simulation engines: the readable reference and its compiled twin, from one source.

``reference``
    The kernels of :mod:`omms.kernels`, run as plain Python.
``compiled``
    The same functions compiled with numba (``cache=True``). No second copy of
    the physics exists: :func:`compile_modules` copies each kernel module's
    globals, wraps every function marked with :func:`omms.kernels.kernel` in
    ``numba.njit`` and points the copies' references to other kernels (by name
    or through a module, as in ``plant.rk4``) at their compiled versions.
    ``tests/test_engine.py`` checks that both engines give the same time series
    on every built-in scenario.

Select one with the scenario's ``engine`` key (``--set engine=reference``).

One loop, any plant, any law
----------------------------
:func:`omms.kernels.loop.run_chunk` has two slots, ``plant`` and ``law``. With
the analytic plant and a built-in law both are unused and the whole loop runs
compiled. :func:`loop` with a plant object (the MuJoCo twin) or a law object (a
user's Python class) in a slot returns the same loop with the slot's object
standing in for :func:`omms.kernels.loop.advance` (``plant.advance(k, x, cmd, st,
run)``) or for the built-in law (``law.control(t, y, ref, kin, st, ctl)``): the
functions on the way from the loop to that call run as Python, every other kernel
as the engine has it (compiled, with ``compiled``).

Numba's on-disk cache does not notice when a *called* function changes in
another file, so omms keeps the compiled kernels in a cache folder named by a
hash of all kernel sources, this module's and the numba version: any edit to any
kernel starts a fresh cache, and an edit anywhere else none. The folder is
``$OMMS_CACHE_DIR`` or ``~/.cache/omms/numba``.
"""
from __future__ import annotations

import hashlib
import importlib
import os
import types

from . import kernels
from .config import ConfigError

__all__ = ["ENGINES", "get", "loop", "master_tick", "python_path", "compile_modules", "cache_dir",
           "kernel_modules"]

ENGINES = ("reference", "compiled")

_cache: dict[str, types.SimpleNamespace] = {}
_loops: dict = {}


def kernel_modules() -> list[types.ModuleType]:
    """The kernel modules of :data:`omms.kernels.MODULES`, imported, in dependency order."""
    return [importlib.import_module(f"omms.kernels.{m}") for m in kernels.MODULES]


def _tree(mods: dict) -> types.SimpleNamespace:
    """Kernel modules as attributes: ``K.plant``, ``K.laws.paper`` (``mods``: dotted name -> module)."""
    root = types.SimpleNamespace()
    for name, mod in mods.items():
        node = root
        *parents, leaf = name.split(".")
        for p in parents:
            if not hasattr(node, p):
                setattr(node, p, types.SimpleNamespace())
            node = getattr(node, p)
        setattr(node, leaf, mod)
    return root


def get(name: str) -> types.SimpleNamespace:
    """The kernels of engine ``name``, by module: ``get("compiled").plant.rk4``."""
    if name not in _cache:
        if name not in ENGINES:
            raise ConfigError("engine", f"must be one of {', '.join(ENGINES)} (got {name!r})")
        mods = kernel_modules()
        if name == "compiled":
            mods = compile_modules(mods)
        _cache[name] = _tree(dict(zip(kernels.MODULES, mods)))
    return _cache[name]


def cache_dir(modules, numba_version: str, tag: str = "") -> str:
    """Cache folder for the compiled kernels of ``modules`` (see the module docstring)."""
    h = hashlib.sha256(numba_version.encode())
    with open(__file__, "rb") as fh:  # how they are compiled
        h.update(fh.read())
    with open(kernels.__file__, "rb") as fh:  # what marks a kernel
        h.update(fh.read())
    for mod in modules:
        with open(mod.__file__, "rb") as fh:
            h.update(fh.read())
    root = os.environ.get("OMMS_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "omms", "numba")
    return os.path.join(root, tag + h.hexdigest()[:16])


def _clone(fn: types.FunctionType, ns: dict) -> types.FunctionType:
    """``fn`` with the globals ``ns`` (same code, name, defaults and docstring)."""
    c = types.FunctionType(fn.__code__, ns, fn.__name__, fn.__defaults__, fn.__closure__)
    c.__qualname__ = fn.__qualname__
    c.__module__ = fn.__module__
    c.__doc__ = fn.__doc__
    return c


def compile_modules(modules, tag: str = "") -> list[types.ModuleType]:
    """Compiled twins of ``modules``: every kernel defined there wrapped in ``numba.njit``.

    Kernels marked ``inline=True`` are inlined into their callers. References between
    the modules, by name or through a module attribute, are re-pointed at the twins.
    ``tag`` prefixes the cache folder (tests use their own).
    """
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency
        raise ConfigError("engine", "'compiled' needs numba (pip install numba)") from None
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = cache_dir(modules, numba.__version__, tag)
    twins = {}        # original module -> compiled twin module
    compiled = {}     # id(original function) -> compiled dispatcher
    namespaces = []
    try:
        for mod in modules:
            ns = dict(mod.__dict__)
            for key, val in list(ns.items()):
                if (isinstance(val, types.FunctionType) and val.__module__ == mod.__name__
                        and kernels.is_kernel(val)):
                    opts = {"inline": "always"} if kernels.inlined(val) else {}
                    disp = numba.njit(cache=True, **opts)(_clone(val, ns))
                    compiled[id(val)] = disp
                    ns[key] = disp
            twins[mod] = types.ModuleType(f"{mod.__name__}_compiled")
            namespaces.append((mod, ns))
    finally:
        numba.config.CACHE_DIR = saved
    # numba resolves globals when a function is first called, after this.
    for mod, ns in namespaces:
        for key, val in list(ns.items()):
            if id(val) in compiled:
                ns[key] = compiled[id(val)]
            elif isinstance(val, types.ModuleType) and val in twins:
                ns[key] = twins[val]
        twins[mod].__dict__.update(ns)
    return [twins[m] for m in modules]


# --------------------------------------------------------------------------- slots


def _control_slot(law, t, y, ref, kin, st, ctl):
    """The ``law`` slot: a law object's ``control`` in place of the built-in law."""
    return law.control(t, y, ref, kin, st, ctl)


def _advance_slot(plant, k, x, cmd, st, run):
    """The ``plant`` slot: a plant object's ``advance`` in place of the analytic plant."""
    return plant.advance(k, x, cmd, st, run)


_SLOTS = {"control": _control_slot, "advance": _advance_slot}


def loop(name: str, plant: bool = False, law: bool = False):
    """The ``run_chunk`` of engine ``name`` with the slots that are to take objects.

    ``plant=True``: a plant object advances the plant; ``law=True``: a law object
    computes the command. Neither: the engine's own ``run_chunk``.
    """
    K = get(name)
    if not plant and not law:
        return K.loop.run_chunk
    return _path(name, plant, law)["run_chunk"]


def master_tick(name: str, law: bool = False):
    """The master's control tick (omms.kernels.tick.master_tick) of engine ``name``, with a
    law object in its ``law`` slot if ``law`` (then run as Python on the way to the law,
    as :func:`loop` runs the simulation's tick): the control system's master and
    :func:`omms.simulate` compute the same tick."""
    if not law:
        return get(name).tick.master_tick
    return _path(name, False, True)["master_tick"]


def _path(name: str, plant: bool, law: bool) -> dict:
    key = (name, plant, law)
    if key not in _loops:
        slots = {s for s, on in (("advance", plant), ("control", law)) if on}
        _loops[key] = _python_path(get(name), slots)
    return _loops[key]


#: The kernel modules the slots' path can run through: the loop, the tick, the law's entry.
_PATH_MODULES = ("loop", "tick", "laws.dispatch")


def _path_functions() -> dict:
    """The kernels of :data:`_PATH_MODULES` by name: ``name -> (module name, function)``."""
    funcs = {}
    for mname in _PATH_MODULES:
        mod = importlib.import_module(f"omms.kernels.{mname}")
        for key, val in mod.__dict__.items():
            if (isinstance(val, types.FunctionType) and val.__module__ == mod.__name__
                    and kernels.is_kernel(val)):
                if key in funcs:
                    raise RuntimeError(f"kernel {key!r} is defined in both {funcs[key][0]} and "
                                       f"{mname}: the loop's slots need unique names")
                funcs[key] = (mname, val)
    return funcs


def python_path(slots) -> set:
    """The kernels that run as Python when ``slots`` ("advance", "control") hold objects:
    every function of :data:`_PATH_MODULES` that calls a slot or a function on the path."""
    funcs = _path_functions()
    path = set(slots)
    grew = True
    while grew:
        grew = False
        for key, (_m, fn) in funcs.items():
            if key not in path and path & set(fn.__code__.co_names):
                path.add(key)
                grew = True
    return path - set(slots)


def _python_path(K, slots: set) -> dict:
    """The path's kernels (``run_chunk``, ``master_tick``, ...) by name, run as Python on the
    way to the ``slots``, the engine's kernels elsewhere."""
    funcs = _path_functions()
    clones = {}
    for key in python_path(slots):
        mname, fn = funcs[key]
        engine_mod = K
        for part in mname.split("."):
            engine_mod = getattr(engine_mod, part)
        clones[key] = _clone(fn, dict(engine_mod.__dict__))
    for c in clones.values():
        for key in list(clones) + list(slots):
            if key in c.__globals__:
                c.__globals__[key] = clones.get(key) or _SLOTS[key]
    return clones
