"""Claims that fit the run (issue 12, item 2): the steady wheel speeds of each kind of
segment in closed form (omms.analysis.steady) against the geometry and against closed-loop runs on
new paths; the paper's values only where they apply; "not assessed" on short runs."""
import math
import subprocess
import sys

import numpy as np
import pytest

import omms
from omms import analysis, scenario as sc
from omms.analysis import steady
from omms.model.path import Path, PathSpec, Segment

RIGHT = ("path.segments=[{kind='line',length=0.3},{kind='arc',radius=0.3,angle_deg=-90.0},"
         "{kind='line',length=0.3},{kind='arc',radius=0.4,angle_deg=-180.0},"
         "{kind='line',length=0.2}]")
S_CURVE = ("path.segments=[{kind='line',length=0.2},{kind='arc',radius=0.3,angle_deg=90.0},"
           "{kind='arc',radius=0.3,angle_deg=-90.0},{kind='line',length=0.2}]")
#: New runs: right arcs of two radii, an S-curve (a left arc straight into a right one),
#: half the paper's speed, and another arm posture (E off the platform's Y0 axis).
NEW_RUNS = {
    "right_arcs": [RIGHT],
    "s_curve": [S_CURVE],
    "half_speed": ["path.speed=0.005"],
    "other_posture": ["controller.gains.theta_d_deg=[30.0, 90.0, -30.0]",
                      "initial.theta_deg=[30.0, 90.0, -30.0]"],
}


@pytest.fixture(scope="module")
def runs():
    return {k: omms.simulate(sc.load("paper", v)) for k, v in NEW_RUNS.items()}


@pytest.mark.parametrize("kappa", [0.0, 1 / 0.3, -1 / 0.3, -2.5])
@pytest.mark.parametrize("p_P, delta", [((0.0, 0.435), 0.0), ((0.066, 0.43), 0.0),
                                         ((0.05, 0.3), 0.4)])
def test_body_twist_is_the_derivative_of_the_platforms_pose(kappa, p_P, delta):
    # The platform's pose from the path's geometry (omms.model.path, not omms.analysis.steady): E on the
    # path with its heading on the tangent, C = E - R(Phi_C) p_P, Phi_C = Phi_E - delta.
    seg = (Segment("line", length=1.0) if kappa == 0 else
           Segment("arc", radius=1 / abs(kappa), angle_deg=math.copysign(60.0, kappa)))
    v = 0.013
    path = Path(PathSpec(X0=0.2, Y0=-0.1, heading0_deg=25.0, speed=v, segments=(seg,)))

    def pose_C(t):
        x, y, h, _k = path.at_arclength(v * t)
        phi = h - delta
        c, s = math.cos(phi), math.sin(phi)
        return np.array([x - (c * p_P[0] - s * p_P[1]), y - (s * p_P[0] + c * p_P[1]), phi])

    t, dt = 20.0, 1e-3
    d = (pose_C(t + dt) - pose_C(t - dt)) / (2 * dt)       # in W
    phi = pose_C(t)[2]
    body = (math.cos(phi) * d[0] + math.sin(phi) * d[1],
            -math.sin(phi) * d[0] + math.cos(phi) * d[1], d[2])
    assert steady.body_twist(kappa, v, p_P, delta) == pytest.approx(body, abs=1e-9)


def test_the_papers_arcs_in_closed_form():
    # docs/paper-notes.md: the platform centre runs on a circle of 0.3 + D about the arc's
    # centre, at (1 + D / 0.3) v, yawing at v / 0.3.
    s = sc.load("paper")
    D, v, L, r = s.robot.posture_offset_D, 0.01, 0.18, 0.04
    u, w = (1 + D / 0.3) * v, v / 0.3
    s60 = math.sin(math.radians(60))
    want = (L * w / r, (-s60 * u + L * w) / r, (s60 * u + L * w) / r)
    assert steady.wheel_speeds(1 / 0.3, v, s) == pytest.approx(want, rel=1e-12)
    assert steady.wheel_speeds(0.0, v, s) == pytest.approx((0.0, -s60 * v / r, s60 * v / r),
                                                           abs=1e-15)


@pytest.mark.parametrize("name", NEW_RUNS)
def test_runs_on_new_paths_settle_at_the_closed_form(runs, name):
    r = runs[name]
    assert r.completed, r.status
    kinds = steady.segment_kinds(r.scenario)
    masks = analysis.phase_masks(r)
    for kind in kinds:
        mk = masks[kind.key]
        assert mk.sum() > 500, kind.key           # seconds of steady motion to average
        for i, want in enumerate(kind.expected, start=1):
            got = float(np.mean(r[f"w{i}"][mk]))
            # 5 mrad/s: a tenth of the smallest gap between two kinds' values here, and 2 %
            # of a typical wheel speed.
            assert got == pytest.approx(want, abs=0.005), (kind.key, i, got, want)
    cl = {c["id"]: c for c in analysis.claims(r)}
    wheel = [c for c in cl.values() if c["id"].startswith("w")]
    assert len(wheel) >= 3 * len(kinds)
    assert all(c["holds"] is True for c in wheel), [c for c in wheel if not c["holds"]]
    assert all(c["paper"] is None for c in wheel)     # not the paper's setting


def test_an_s_curve_keeps_its_left_and_right_arcs_apart(runs):
    cl = {c["id"]: c for c in analysis.claims(runs["s_curve"])}
    left, right = cl["w1_left_arc_r0.3"], cl["w1_right_arc_r0.3"]
    assert left["expected"] == pytest.approx(0.15) and right["expected"] == pytest.approx(-0.15)
    assert left["measured"] == pytest.approx(0.15, abs=0.002)
    assert right["measured"] == pytest.approx(-0.15, abs=0.002)
    assert "w3_gt_w2_right_arc_r0.3" not in cl       # the paper's remark is on left arcs


def test_right_arcs_of_two_radii_are_two_kinds(runs):
    keys = [k.key for k in steady.segment_kinds(runs["right_arcs"].scenario)]
    assert keys == ["line", "right_arc_r0.3", "right_arc_r0.4"]


def test_the_papers_values_are_quoted_on_its_setting_only(runs):
    r = omms.simulate(sc.load("paper"))
    cl = {c["id"]: c for c in analysis.claims(r)}
    assert [cl[f"w{i}_left_arc_r0.3"]["paper"] for i in (1, 2, 3)] == [0.154, -0.382, 0.679]
    assert [cl[f"w{i}_left_arc_r0.3"]["expected"] for i in (1, 2, 3)] == \
        pytest.approx([0.15, -0.3801, 0.6801], abs=1e-4)
    assert cl["total_time"]["paper"] == 260.4
    assert cl["total_time"]["expected"] == pytest.approx(231.372, abs=1e-3)
    assert cl["total_time"]["holds"] is True and "260.4" in cl["total_time"]["note"]
    # The paper's path with another posture: its printed arc speeds do not apply.
    other = {c["id"]: c for c in analysis.claims(runs["other_posture"])}
    assert other["w1_left_arc_r0.3"]["paper"] is None
    assert other["w1_left_arc_r0.3"]["expected"] == pytest.approx(0.0951, abs=1e-4)
    assert other["total_time"]["paper"] is None


def test_claims_a_short_run_cannot_assess_are_not_assessed():
    r = omms.simulate(sc.load("paper", ["sim.duration=5"]))
    cl = analysis.claims(r)
    assessed = {c["id"] for c in cl if c["holds"] is not None}
    assert assessed == {"fd1_range", "fd2_range", "fd3_range"}
    for c in cl:
        if c["holds"] is None:
            assert c["measured"] is None and c["note"].startswith("not assessed"), c


def test_the_cli_counts_only_assessed_claims(tmp_path):
    res = subprocess.run([sys.executable, "-m", "omms.cli", "run", "paper", "--duration", "5",
                          "--no-figures", "--quiet", "--out", str(tmp_path / "r")],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    line = res.stderr.strip().splitlines()[-1]
    n = len(analysis.claims(omms.simulate(sc.load("paper", ["sim.duration=5"]))))
    assert line.endswith(f"claims holding (Section 5.1): 3/3 ({n - 3} not assessed)"), line
