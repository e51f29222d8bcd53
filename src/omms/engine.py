"""Simulation engines: the readable reference and its compiled twin, from one source.

``reference``
    :func:`omms.loop.run_chunk` and everything it calls, run as plain Python.
``compiled``
    The same functions compiled with numba (``cache=True``).  No second copy of
    the physics exists: :func:`_compile` copies each kernel module's globals,
    wraps every function defined there in ``numba.njit`` and points the
    copies' references to other kernels (by name or through a module, as in
    ``plant.rk4_step``) at their compiled versions.  ``tests/test_engine.py``
    checks that both engines give the same time series on every built-in
    scenario.

Select one with the scenario's ``engine`` key (``--set engine=reference``).

A kernel module may name in ``INLINE`` (a tuple of function names) functions that
numba should inline into their callers (``inline="always"``): the plant's
right-hand side and what it calls, evaluated 16 times per control step, whose
calls pass some 50 numbers each.

Numba's on-disk cache does not notice when a *called* function changes in
another file, so omms keeps the compiled kernels in a cache folder named by a
hash of all kernel sources, this module's and the numba version: any edit to any
kernel starts a fresh cache.  The folder is ``$OMMS_CACHE_DIR`` or
``~/.cache/omms/numba``.
"""
from __future__ import annotations

import hashlib
import os
import types

from .config import ConfigError

__all__ = ["ENGINES", "get", "KERNEL_MODULES", "compile_modules", "cache_dir"]

ENGINES = ("reference", "compiled")

#: Modules whose functions form the hot path, in dependency order.
KERNEL_MODULES = ("linalg3", "platform", "arm", "coupling", "endeffector", "plant",
                  "joint_sensors", "touch_sensor", "velocity_estimation", "sensors",
                  "hierarchy", "actuators", "controllers", "loop")

_cache: dict[str, types.ModuleType] = {}


def get(name: str) -> types.ModuleType:
    """The engine ``name`` as a module-like object with ``run_chunk``."""
    if name not in _cache:
        if name == "reference":
            from . import loop
            _cache[name] = loop
        elif name == "compiled":
            _cache[name] = _compile()
        else:
            raise ConfigError("engine", f"must be one of {', '.join(ENGINES)} (got {name!r})")
    return _cache[name]


def cache_dir(modules, numba_version: str, tag: str = "") -> str:
    """Cache folder for the compiled kernels of ``modules`` (see the module docstring)."""
    h = hashlib.sha256(numba_version.encode())
    with open(__file__, "rb") as fh:  # how they are compiled
        h.update(fh.read())
    for mod in modules:
        with open(mod.__file__, "rb") as fh:
            h.update(fh.read())
    root = os.environ.get("OMMS_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "omms", "numba")
    return os.path.join(root, tag + h.hexdigest()[:16])


def compile_modules(modules, tag: str = "") -> list[types.ModuleType]:
    """Compiled twins of ``modules``: every function defined there wrapped in ``numba.njit``.

    Functions a module names in ``INLINE`` are inlined into their callers (module docstring).

    References between the modules, by name or through a module attribute, are re-pointed
    at the twins. The modules must be listed after the ones they call. ``tag`` prefixes
    the cache folder (tests use their own).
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
            inline = getattr(mod, "INLINE", ())
            for key, val in list(ns.items()):
                if isinstance(val, types.FunctionType) and val.__module__ == mod.__name__:
                    clone = types.FunctionType(val.__code__, ns, val.__name__, val.__defaults__,
                                               val.__closure__)
                    clone.__qualname__ = val.__qualname__
                    clone.__module__ = val.__module__
                    clone.__doc__ = val.__doc__
                    opts = {"inline": "always"} if key in inline else {}
                    disp = numba.njit(cache=True, **opts)(clone)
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


def _compile() -> types.ModuleType:
    import importlib
    originals = [importlib.import_module(f"omms.{m}") for m in KERNEL_MODULES]
    return compile_modules(originals)[-1]
