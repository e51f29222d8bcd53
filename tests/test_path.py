"""Independent-oracle tests of omms.model.path (Fig. 9 reference path, Table 2 start).

Oracles: hand geometry of the paper path, continuity across junctions,
finite differences of the reference, and the sign convention of arcs.
"""
import math

import numpy as np
import pytest

from omms.model.path import PAPER_SEGMENTS, Path, PathSpec, Segment


@pytest.fixture
def paper_path():
    return Path(PathSpec(X0=0.4, Y0=0.4, heading0_deg=0.0, speed=0.01, segments=PAPER_SEGMENTS))


def test_paper_segments_are_fig9():
    """Oracle: Fig. 9 / Section 5.1 text: l1 = 0.3, arc (0.3, 90), l2 = 0.3, arc (0.3, 180), l3 = 0.3."""
    kinds = [s.kind for s in PAPER_SEGMENTS]
    assert kinds == ["line", "arc", "line", "arc", "line"]
    assert [s.length for s in PAPER_SEGMENTS if s.kind == "line"] == [0.3, 0.3, 0.3]
    assert [(s.radius, s.angle_deg) for s in PAPER_SEGMENTS if s.kind == "arc"] == \
        [(0.3, 90.0), (0.3, 180.0)]


def test_paper_length_and_duration(paper_path):
    """Oracle: hand sum 3 * 0.3 + 0.3 * (pi/2 + pi) = 0.9 + 0.45 pi m; duration = length / 0.01 s."""
    length = 0.9 + 0.45 * math.pi
    assert paper_path.length == pytest.approx(length, rel=1e-14)
    assert paper_path.duration == pytest.approx(length / 0.01, rel=1e-14)
    assert paper_path.duration == pytest.approx(231.37, abs=0.01)
    # the paper's figures run to 260.4 s, which is NOT this path's traversal time
    assert abs(paper_path.duration - 260.4) > 20
    np.testing.assert_allclose(paper_path.junctions,
                               np.cumsum([0, 0.3, 0.15 * math.pi, 0.3, 0.3 * math.pi, 0.3]),
                               rtol=1e-14)


def test_paper_end_point_by_hand(paper_path):
    """Oracle: hand geometry (0.4,0.4) -> (0.7,0.4) -> quarter circle about (0.7,0.7) -> (1.0,0.7)
    -> (1.0,1.0) -> half circle about (0.7,1.0) -> (0.4,1.0) -> down 0.3 -> (0.4,0.7), heading 270 deg."""
    x, y, h = paper_path.end
    assert (x, y) == pytest.approx((0.4, 0.7), abs=1e-12)
    assert math.degrees(h) == pytest.approx(270.0, abs=1e-10)
    ref = paper_path.reference([paper_path.duration + 10.0])[0]
    assert ref[0:2] == pytest.approx([0.4, 0.7], abs=1e-12)
    assert math.degrees(ref[2]) == pytest.approx(270.0, abs=1e-10)
    # intermediate corners by hand, evaluated at the junction times
    corners = [(0.4, 0.4, 0), (0.7, 0.4, 0), (1.0, 0.7, 90), (1.0, 1.0, 90), (0.4, 1.0, 270),
               (0.4, 0.7, 270)]
    X, Y, H, _ = paper_path.at_arclength(paper_path.junctions)
    for (xc, yc, hc), xg, yg, hg in zip(corners, X, Y, H):
        assert (xg, yg) == pytest.approx((xc, yc), abs=1e-12)
        assert math.degrees(hg) == pytest.approx(hc, abs=1e-10)


def test_mid_arc_points_by_hand(paper_path):
    """Oracle: circle geometry; the middle of arc 1 is centre (0.7,0.7) + 0.3 (sin45, -cos45),
    the middle of arc 2 is the top of the circle about (0.7, 1.0)."""
    s0 = paper_path.junctions
    X, Y, H, K = paper_path.at_arclength([s0[1] + 0.075 * math.pi, s0[3] + 0.15 * math.pi])
    c = math.sqrt(0.5)
    assert (X[0], Y[0]) == pytest.approx((0.7 + 0.3 * c, 0.7 - 0.3 * c), abs=1e-12)
    assert math.degrees(H[0]) == pytest.approx(45.0, abs=1e-10)
    assert (X[1], Y[1]) == pytest.approx((0.7, 1.3), abs=1e-12)
    assert math.degrees(H[1]) == pytest.approx(180.0, abs=1e-10)
    assert K == pytest.approx([1 / 0.3, 1 / 0.3])


def test_continuity_at_junctions(paper_path):
    """Oracle: position and heading continuous just before/after every junction (Lipschitz bound)."""
    eps = 1e-9
    for s in paper_path.junctions[1:-1]:
        X, Y, H, _ = paper_path.at_arclength([s - eps, s + eps])
        assert abs(X[1] - X[0]) < 3 * eps and abs(Y[1] - Y[0]) < 3 * eps
        assert abs(H[1] - H[0]) < 3 * eps / 0.3
    # same through reference(t) in time
    v = 0.01
    for s in paper_path.junctions[1:-1]:
        t = s / v
        r = paper_path.reference([t - 1e-7, t + 1e-7])
        assert np.abs(r[1, 0:3] - r[0, 0:3]).max() < 1e-8
        assert np.hypot(*r[0, 3:5]) == pytest.approx(v) and np.hypot(*r[1, 3:5]) == pytest.approx(v)


def test_speed_while_moving_and_zero_after_end(paper_path):
    """Oracle: constant-speed definition of R; |V_R| = v_R on the path, V_R = 0 after its end."""
    t = np.linspace(0.0, paper_path.duration - 1e-6, 2001)
    r = paper_path.reference(t)
    np.testing.assert_allclose(np.hypot(r[:, 3], r[:, 4]), 0.01, rtol=1e-12)
    after = paper_path.reference(np.array([paper_path.duration + 1e-6, 300.0, 1000.0]))
    np.testing.assert_array_equal(after[:, 3:9], 0.0)
    # the velocity direction is the heading
    np.testing.assert_allclose(np.arctan2(r[:, 4], r[:, 3]), np.angle(np.exp(1j * r[:, 2])),
                               atol=1e-12)


def test_velocity_and_acceleration_match_finite_differences(paper_path):
    """Oracle: central finite differences of q_R (-> V_R) and of V_R (-> ddq_R) inside segments."""
    v = 0.01
    s0 = paper_path.junctions
    h = 1e-3  # s
    rng = np.random.default_rng(31)
    for i in range(len(s0) - 1):
        for frac in rng.uniform(0.05, 0.95, size=4):
            t = (s0[i] + frac * (s0[i + 1] - s0[i])) / v
            r = paper_path.reference([t - h, t, t + h])
            dq = (r[2, 0:3] - r[0, 0:3]) / (2 * h)
            np.testing.assert_allclose(r[1, 3:6], dq, rtol=0, atol=1e-10)
            acc = (r[2, 3:6] - r[0, 3:6]) / (2 * h)
            np.testing.assert_allclose(r[1, 6:9], acc, rtol=0, atol=1e-10)


def test_centripetal_acceleration_on_arcs(paper_path):
    """Oracle: circular motion, |a| = v^2 / R pointing to the left of the heading on a left turn."""
    v = 0.01
    s0 = paper_path.junctions
    t = (s0[1] + 0.3) / v  # inside arc 1
    r = paper_path.reference([t])[0]
    a = r[6:8]
    assert np.hypot(*a) == pytest.approx(v * v / 0.3, rel=1e-12)
    left = np.array([-math.sin(r[2]), math.cos(r[2])])
    assert a @ left == pytest.approx(v * v / 0.3, rel=1e-12)
    assert r[5] == pytest.approx(v / 0.3, rel=1e-12)


def test_right_turning_arc_is_clockwise():
    """Oracle: a negative angle turns clockwise: heading decreases, centre lies to the right."""
    p = Path(PathSpec(X0=0.0, Y0=0.0, heading0_deg=90.0, speed=0.02,
                      segments=(Segment("arc", radius=0.5, angle_deg=-90.0),)))
    x, y, h = p.end
    # start at origin heading north, quarter turn right about (0.5, 0) -> (0.5, 0.5), heading east
    assert (x, y) == pytest.approx((0.5, 0.5), abs=1e-12)
    assert h == pytest.approx(0.0, abs=1e-12)
    r = p.reference(np.linspace(0.1, p.duration - 0.1, 50))
    assert np.all(r[:, 5] < 0)
    assert np.all(np.diff(r[:, 2]) < 0)
    np.testing.assert_allclose(np.hypot(r[:, 0] - 0.5, r[:, 1]), 0.5, rtol=1e-12)
    assert p.length == pytest.approx(0.25 * math.pi, rel=1e-14)


def test_reference_before_start_is_start_pose(paper_path):
    """Oracle: definition; before t = 0 nothing moves (s clipped to 0, V = 0)."""
    r = paper_path.reference([-5.0])[0]
    assert r[0:3] == pytest.approx([0.4, 0.4, 0.0])
    np.testing.assert_array_equal(r[3:9], 0.0)


def test_segment_validation():
    """Oracle: Segment docstring; zero-length lines, zero radius and zero angle are rejected."""
    from omms.config import ConfigError
    with pytest.raises(ConfigError):
        Segment("line", length=0.0)
    with pytest.raises(ConfigError):
        Segment("arc", radius=0.0, angle_deg=10.0)
    with pytest.raises(ConfigError):
        Segment("arc", radius=0.3, angle_deg=0.0)
