"""The sliding-mode laws against their reaching laws, Eqs. 30-31 (ISMC) and 42 (DSMC).

The counterparts of tests/test_kinematic_controller.py's Eq. 29 test. With the plant
equal to the controller's model and the disturbance known (the `paper` scenario), the
paper proves in continuous time that

    dS_v/dt = -Q_v S_v - P_v sat(S_v / delta)          (Eqs. 30-31, with Eq. 44)
    dS/dt   = -Q S - P sat(S / delta)                  (Eq. 42, with Eq. 45)

The oracle is those right-hand sides, evaluated on the logged surfaces, against the
surfaces' central differences along a run. The sampled loop holds each command for a
period and estimates ddtheta_d by a difference, so the laws hold up to O(T): the test
runs at T = 0.2 ms and 0.1 ms, bounds the residual at 0.1 ms, and checks that it halves
with T (continuous time in the limit).

Eq. 42 needs the true end-effector acceleration in Eq. 38; omms uses the path's
(``controller.qdd_ref = "reference"``, docs/paper-notes.md), which leaves the term
``G(Phi_C) (ddq_E - ddq_R)`` in dS/dt. The test computes that term independently, from
the run's true end-effector pose (second differences) and the path, and adds it; it
also shows how large the term is while the arm converges.
"""
import numpy as np
import pytest

import omms
from omms import scenario as sc

DURATION = 1.0     # s: the transient, where the surfaces move most
SKIP = 5           # samples: the laws' first ticks have no previous sample


def _run(T):
    s = sc.load("paper", [f"sim.dt_control={T}", "sim.substeps=1"])
    r = omms.simulate(s, duration=DURATION)
    assert r.completed
    return s, r


@pytest.fixture(scope="module")
def runs():
    return {T: _run(T) for T in (2e-4, 1e-4)}


def _sat(x):
    return np.clip(x, -1.0, 1.0)                           # Eq. 46


def _rate(x, T):
    """Central differences of the rows of ``x`` at the interior samples."""
    return (x[2:] - x[:-2]) / (2.0 * T)


def ismc_residual(s, r):
    g = s.controller.gains
    Sv = np.stack([r[f"Sv{i}"] for i in (1, 2, 3)], axis=1)
    rhs = -np.array(g.Qv) * Sv[1:-1] - np.array(g.Pv) * _sat(Sv[1:-1] / g.delta)   # Eq. 31
    return np.abs(_rate(Sv, s.sim.dt_control) - rhs)[SKIP:], np.abs(rhs)[SKIP:]


def dsmc_terms(s, r):
    """``dS/dt``, Eq. 42's right-hand side and the term ``G (ddq_E - ddq_R)``."""
    g = s.controller.gains
    T = s.sim.dt_control
    S = np.stack([r[f"S{i}"] for i in (4, 5, 6)], axis=1)
    rhs = -np.array(g.Q) * S[1:-1] - np.array(g.P) * _sat(S[1:-1] / g.delta)       # Eq. 42
    qE = np.stack([r["X_E"], r["Y_E"], r["Phi_E"]], axis=1)
    aE = (qE[2:] - 2.0 * qE[1:-1] + qE[:-2]) / T ** 2
    d = aE - s.path_model.reference(r.t)[1:-1, 6:9]
    phi = r["Phi_C"][1:-1]
    extra = np.stack([np.cos(phi) * d[:, 0] + np.sin(phi) * d[:, 1],
                      -np.sin(phi) * d[:, 0] + np.cos(phi) * d[:, 1], d[:, 2]], axis=1)
    return _rate(S, T)[SKIP:], rhs[SKIP:], extra[SKIP:]


def test_ismc_surface_follows_its_reaching_law(runs):
    s, r = runs[1e-4]
    res, rhs = ismc_residual(s, r)
    # Measured 0.31 %, 0.38 %, 0.25 % of the largest right-hand side at 0.1 ms.
    assert np.all(res.max(axis=0) <= 0.01 * rhs.max(axis=0))


def test_ismc_residual_is_first_order_in_the_period(runs):
    coarse = ismc_residual(*runs[2e-4])[0].max(axis=0)
    fine = ismc_residual(*runs[1e-4])[0].max(axis=0)
    assert np.all((1.7 < coarse / fine) & (coarse / fine < 2.3))


def test_dsmc_surface_follows_eq42_plus_the_reference_acceleration_term(runs):
    s, r = runs[1e-4]
    dS, rhs, extra = dsmc_terms(s, r)
    res = np.abs(dS - rhs - extra)
    # Measured 0.11 %, 0.12 %, 0.11 % of the largest dS/dt at 0.1 ms.
    assert np.all(res.max(axis=0) <= 0.01 * np.abs(dS).max(axis=0))


def test_dsmc_residual_is_first_order_in_the_period(runs):
    def worst(s, r):
        dS, rhs, extra = dsmc_terms(s, r)
        return np.abs(dS - rhs - extra).max(axis=0)
    ratio = worst(*runs[2e-4]) / worst(*runs[1e-4])
    assert np.all((1.7 < ratio) & (ratio < 2.3))


def test_the_reference_acceleration_term_drives_S_while_the_arm_converges(runs):
    """Eq. 42 alone does not describe the transient: dS/dt is mostly G (ddq_E - ddq_R)."""
    s, r = runs[1e-4]
    dS, rhs, extra = dsmc_terms(s, r)
    assert np.all(np.abs(extra).max(axis=0) > 0.5 * np.abs(dS).max(axis=0))
    assert np.all(np.abs(dS - rhs).max(axis=0) > 0.5 * np.abs(dS).max(axis=0))
