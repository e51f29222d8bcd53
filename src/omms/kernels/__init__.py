"""The hot path of omms: kernels and the records they pass each other.

A *kernel* is a pure function marked with :func:`kernel`. :mod:`omms.engine`
runs the kernels either as plain Python (the readable ``reference`` engine) or
compiled with numba (``compiled``), from this one source. Kernels import only
``math``, ``numpy`` and each other; specs, scenario loading and the packing of a
scenario into records (:mod:`omms.sim.pack`) stand above this package and are never
imported here, so editing a default never recompiles a kernel.

Records (:mod:`omms.kernels.records`) are ``typing.NamedTuple`` classes: numba
passes them by value with attribute access, so a kernel reads ``p.m`` and
``gains.K``, not ``p[3]``.

=================  ==========================================================
module             content
=================  ==========================================================
records            every record a kernel takes or returns; the time-series
                   columns are their field names
linalg3            3x3 algebra on tuples
platform           Eqs. 1-14: wheel kinematics, Eq. 12 dynamics, friction
arm                Eqs. 16-18 and the appendix
coupling           what Eqs. 12 and 18 leave out (the arm on a moving base)
endeffector        Eqs. 15, 19, 33-35: poses, velocities, errors
plant              the true plant: friction samples, Eq. 14, right-hand side, RK4
adc                potentiometers through an ADC, incremental encoders
estimation         rate estimators and odometry
touch              the touch sensor of Fig. 6 and Eq. 47
sensing            the sensor layer: what the controller measures
slaves             Section 4.4's slave servo loops
actuators          limits and the one-sample delay
laws/              KC (Eq. 21), ISMC, DSMC, the observer, the baselines
tick               one control tick: measure, law, slaves, actuators, log
loop               the sampled-data loop and the analytic plant between ticks
stats              one-pass statistics of a time-series column (omms.analysis)
=================  ==========================================================
"""
from __future__ import annotations

__all__ = ["kernel", "MODULES", "is_kernel", "inlined"]

#: Kernel modules in dependency order (each after the ones it calls).
MODULES = ("records", "linalg3", "platform", "arm", "coupling", "endeffector", "plant", "adc",
           "estimation", "touch", "sensing", "actuators", "slaves", "laws.sliding",
           "laws.kinematic", "laws.ismc", "laws.dsmc", "laws.observer", "laws.paper",
           "laws.baselines", "laws.dispatch", "tick", "loop", "stats")


def kernel(fn=None, *, inline: bool = False):
    """Mark ``fn`` as a kernel: :mod:`omms.engine` compiles it.

    ``inline=True`` asks numba to inline it into its callers (``inline="always"``):
    worth it for small functions called many times per step with many numbers,
    such as the plant's right-hand side, evaluated 16 times per control step.
    The function itself is returned unchanged, so the reference engine runs it as
    written.
    """
    def mark(f):
        f.__omms_kernel__ = {"inline": inline}
        return f
    return mark if fn is None else mark(fn)


def is_kernel(obj) -> bool:
    """Whether ``obj`` is a function marked by :func:`kernel`."""
    return hasattr(obj, "__omms_kernel__")


def inlined(obj) -> bool:
    """Whether the kernel ``obj`` is to be inlined into its callers."""
    return bool(getattr(obj, "__omms_kernel__", {}).get("inline"))
