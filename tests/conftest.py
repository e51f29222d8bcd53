"""The test suite's tiers and its session set-up (docs/develop.md, "Tests").

Markers, declared here once and given to the tests here (by module, and ``twin`` by what a
test runs), so that a tier is chosen on the command line:

==========  ==========================================================================
marker      tests
==========  ==========================================================================
slow        several seconds each: processes killed with real signals, the control
            system's processes, multi-process studies, a browser (``-m "not slow"``: the
            quick tier, under 3 minutes on a quiet 2-core machine)
realtime    the control system's processes (master, robot, firmware) over
            pseudo-terminals
browser     a real headless Chromium (needs Debian's chromium and chromium-driver)
twin        the MuJoCo twin (needs the twin extra)
==========  ==========================================================================

``python -m pytest`` runs every tier (what ``.ci/run`` does). Before the first test that
runs the loop, the session compiles (or loads from the cache) every kernel the loop uses,
once: a cold compile takes 20-60 s on a 2-core machine, and no single test pays it, or
times out on it (the report's header line says how long it took).
"""
from __future__ import annotations

import inspect
import time

import pytest

MARKERS = {
    "slow": "several seconds each (processes, signals, a browser); -m 'not slow' leaves them out",
    "realtime": "the control system's processes over pseudo-terminals",
    "browser": "a real headless Chromium",
    "twin": "the MuJoCo twin (the twin extra)",
}

#: The tiers of whole modules, by module name.
MODULE_TIERS = {
    "test_realtime": ("realtime", "slow"),
    "test_independent_client": ("realtime", "slow"),
    "test_batch_faults": ("slow",),
    "test_html_report": ("browser", "slow"),
    "test_html_tune": ("browser", "slow"),
}
#: Single slow tests elsewhere (several processes each).
SLOW_TESTS = {
    "test_tune.py::test_two_processes_share_one_study",
    "test_tune.py::test_resume_after_kill",
    "test_fuzz_scenarios.py::test_load_and_run_never_escapes",
    "test_fuzz_scenarios.py::test_omms_run_is_one_line_or_a_run",
}
#: Modules that never run the simulation loop: a session of only these compiles nothing.
NO_LOOP = {"test_protocol", "test_firmware", "test_independent_client", "test_benchmark_docs",
           "test_scenario_schema", "test_counts", "test_path", "test_config"}


def pytest_configure(config):
    for name, doc in MARKERS.items():
        config.addinivalue_line("markers", f"{name}: {doc}")


def _runs_the_twin(item) -> bool:
    if "twin" in item.name or "mujoco" in item.name:
        return True
    fn = getattr(item, "function", None)
    try:
        src = inspect.getsource(fn) if fn is not None else ""
    except (OSError, TypeError):
        return False
    return "mujoco" in src or "robot\", \"twin" in src


def pytest_collection_modifyitems(config, items):
    for item in items:
        mod = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        for name in MODULE_TIERS.get(mod, ()):
            item.add_marker(getattr(pytest.mark, name))
        key = f"{mod}.py::{item.originalname}"
        if key in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
        if _runs_the_twin(item):
            item.add_marker(pytest.mark.twin)


_WARM = {"s": None}


@pytest.fixture(scope="session", autouse=True)
def _warm_kernels(request):
    """Compile (or load) the loop's kernels once, before the first test that needs them."""
    mods = {item.module.__name__.rsplit(".", 1)[-1] for item in request.session.items}
    if mods and mods <= NO_LOOP:
        return
    t0 = time.perf_counter()
    import omms
    omms.simulate("paper", duration=0.05)
    omms.simulate("realistic", duration=0.05)       # the hardware sensors and the slaves
    _WARM["s"] = time.perf_counter() - t0


def pytest_report_header(config):
    return ("tiers: " + ", ".join(MARKERS) + " (tests/conftest.py); the kernels are "
            "compiled once per session, before the first loop test")


def pytest_terminal_summary(terminalreporter):
    if _WARM["s"] is not None:
        terminalreporter.write_line(f"kernels compiled or loaded for the session in "
                                    f"{_WARM['s']:.1f} s")
