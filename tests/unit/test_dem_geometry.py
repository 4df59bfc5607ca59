"""Closest-point laws of demcal.dem._geometry against brute-force surface sampling."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from demcal.dem import _geometry as geo


def _row(*v):
    r = np.zeros(12)
    r[: len(v)] = v
    return r


def _samples_rect(hx, hy, n=401):
    x, y = np.meshgrid(np.linspace(-hx, hx, n), np.linspace(-hy, hy, n))
    return np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])


def _samples_disc(r, n=401):
    rr, ph = np.meshgrid(np.linspace(0, r, n), np.linspace(0, 2 * np.pi, 2 * n))
    return np.column_stack([(rr * np.cos(ph)).ravel(), (rr * np.sin(ph)).ravel(), 0 * rr.ravel()])


def _samples_frustum(r0, r1, h, n=401):
    t, ph = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 2 * np.pi, 2 * n))
    rr = r0 + t * (r1 - r0)
    return np.column_stack(
        [(rr * np.cos(ph)).ravel(), (rr * np.sin(ph)).ravel(), (-h + 2 * h * t).ravel()]
    )


def _samples_triangle(a, b, c, n=300):
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    keep = (u + v) <= 1
    u, v = u[keep], v[keep]
    return a + np.outer(u, b - a) + np.outer(v, c - a)


CASES = [
    ("rect", geo.KIND_RECT, _row(0.3, 0.1, 0.0), _samples_rect(0.3, 0.1)),
    ("disc", geo.KIND_DISC, _row(0.2, 0.0), _samples_disc(0.2)),
    ("cylinder", geo.KIND_CYLINDER, _row(0.15, 0.2, 0.0), _samples_frustum(0.15, 0.15, 0.2)),
    ("cone", geo.KIND_CONE, _row(0.05, 0.2, 0.15, 0.0), _samples_frustum(0.05, 0.2, 0.15)),
    (
        "triangle",
        geo.KIND_TRIANGLE,
        _row(0, 0, 0, 0.3, 0.05, 0, 0.1, 0.25, 0.05, 0.0),
        _samples_triangle(np.zeros(3), np.array([0.3, 0.05, 0]), np.array([0.1, 0.25, 0.05])),
    ),
]


@pytest.mark.parametrize("name,kind,row,samples", CASES, ids=[c[0] for c in CASES])
def test_two_sided_distance_matches_brute_force(name, kind, row, samples):
    """Theory: dist = min over the surface |p - s|; sampled surface, tolerance 2e-3 m-scale."""
    tree = cKDTree(samples)
    rng = np.random.default_rng(3)
    for p in rng.uniform(-0.4, 0.4, (60, 3)):
        cx, cy, cz, nx, ny, nz, dist, feature = geo.closest_point(kind, row, *p)
        brute = tree.query(p)[0]
        assert dist == pytest.approx(brute, abs=2e-3), (name, p)
        # c lies on the surface (its own distance to the samples is tiny)
        c = np.array([cx, cy, cz])
        assert tree.query(c)[0] < 2.5e-3
        n = np.array([nx, ny, nz])
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
        # unsigned: p = c + dist * n
        np.testing.assert_allclose(c + dist * n, p, atol=1e-12)
        assert feature in (0, 1, 2)


def test_plane_is_one_sided_and_signed():
    r = _row()
    assert geo.closest_point_plane(r, 0.3, -0.2, 0.05) == (0.3, -0.2, 0.0, 0.0, 0.0, 1.0, 0.05, 0)
    out = geo.closest_point(geo.KIND_PLANE, r, 0.0, 0.0, -0.01)
    assert out[6] == -0.01 and out[5] == 1.0  # pushed back to +z


def test_rect_features():
    r = _row(1.0, 0.5, 0.0)
    assert geo.closest_point_rect(r, 0.2, 0.1, 0.3)[7] == 0
    edge = geo.closest_point_rect(r, 1.5, 0.1, 0.0)
    assert edge[7] == 1 and edge[6] == pytest.approx(0.5)
    vert = geo.closest_point_rect(r, 1.3, 0.9, 0.0)
    assert vert[7] == 2 and vert[6] == pytest.approx(0.5)
    below = geo.closest_point_rect(r, 0.2, 0.1, -0.3)
    assert below[5] == -1.0 and below[6] == pytest.approx(0.3)


def test_one_sided_rect_and_disc_are_signed():
    rect = _row(1.0, 1.0, 1.0)
    out = geo.closest_point_rect(rect, 0.0, 0.0, -0.02)
    assert out[6] == pytest.approx(-0.02) and out[5] == 1.0
    disc = _row(1.0, -1.0)
    out = geo.closest_point_disc(disc, 0.0, 0.0, 0.02)
    assert out[6] == pytest.approx(-0.02) and out[5] == -1.0


def test_cone_inner_side_of_funnel():
    """Funnel: r 10 mm at z=-50 mm, 40 mm at z=+50 mm. Inner side: normal toward the axis."""
    row = _row(0.01, 0.04, 0.05, -1.0)
    # a point on the axis plane at z=0 (wall radius 25 mm), 5 mm inside the wall
    cx, cy, cz, nx, ny, nz, dist, f = geo.closest_point_cone(row, 0.020, 0.0, 0.0)
    slope = math.atan2(0.03, 0.1)  # half-angle of the cone
    assert dist == pytest.approx(0.005 * math.cos(slope), rel=1e-12)
    assert nx < 0 and nz > 0 and f == 0  # inner normal points to the axis and up
    # the same point mirrored outside the wall gives a negative (signed) distance
    out = geo.closest_point_cone(row, 0.030, 0.0, 0.0)
    assert out[6] == pytest.approx(-0.005 * math.cos(slope), rel=1e-12)
    assert out[3] < 0  # still pushes toward the axis
    # outer side
    outer = _row(0.01, 0.04, 0.05, 1.0)
    assert geo.closest_point_cone(outer, 0.030, 0.0, 0.0)[6] == pytest.approx(
        0.005 * math.cos(slope)
    )
    # beyond the outlet: the rim is the closest feature
    rim = geo.closest_point_cone(row, 0.0, 0.0, -0.07)
    assert rim[7] == 1 and rim[6] == pytest.approx(math.hypot(0.01, 0.02))


def test_cylinder_inside_flag():
    row = _row(0.1, 0.2, -1.0)
    out = geo.closest_point_cylinder(row, 0.0, 0.07, 0.05)
    assert out[6] == pytest.approx(0.03) and out[4] == pytest.approx(-1.0)
    out = geo.closest_point_cylinder(row, 0.0, 0.11, 0.05)
    assert out[6] == pytest.approx(-0.01) and out[4] == pytest.approx(-1.0)
    out = geo.closest_point_cylinder(_row(0.1, 0.2, 1.0), 0.0, 0.13, 0.05)
    assert out[6] == pytest.approx(0.03) and out[4] == pytest.approx(1.0)


def test_triangle_regions():
    row = _row(0, 0, 0, 1, 0, 0, 0, 1, 0, 0.0)
    assert geo.closest_point_triangle(row, 0.2, 0.2, 0.5)[6:] == pytest.approx((0.5, 0))
    assert geo.closest_point_triangle(row, 0.2, 0.2, 0.5)[7] == 0
    assert geo.closest_point_triangle(row, -0.5, -0.5, 0.0)[7] == 2
    assert geo.closest_point_triangle(row, 1.5, -0.1, 0.0)[7] == 2
    assert geo.closest_point_triangle(row, -0.1, 1.5, 0.0)[7] == 2
    assert geo.closest_point_triangle(row, 0.5, -0.3, 0.0)[7] == 1
    assert geo.closest_point_triangle(row, -0.3, 0.5, 0.0)[7] == 1
    hyp = geo.closest_point_triangle(row, 0.8, 0.8, 0.0)
    assert hyp[7] == 1 and hyp[6] == pytest.approx(math.sqrt(2) * 0.3)
    # on the face from below: two-sided normal points down
    below = geo.closest_point_triangle(row, 0.2, 0.2, -0.1)
    assert below[5] == -1.0 and below[6] == pytest.approx(0.1)
    # front-only triangle: a centre behind it has a negative distance
    front = _row(0, 0, 0, 1, 0, 0, 0, 1, 0, 1.0)
    assert geo.closest_point_triangle(front, 0.2, 0.2, -0.1)[6] == pytest.approx(-0.1)


def test_pose_round_trip():
    rng = np.random.default_rng(0)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    o = rng.normal(size=3)
    p = rng.normal(size=3)
    loc = geo.to_local(o, q, *p)
    back = geo.to_world(o, q, *loc)
    np.testing.assert_allclose(back, p, atol=1e-12)
    # rotate_to_world preserves length; quaternion (cos 45, 0, 0, sin 45) turns x into y
    qz = np.array([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    np.testing.assert_allclose(geo.rotate_to_world(qz, 1.0, 0.0, 0.0), (0, 1, 0), atol=1e-12)
    np.testing.assert_allclose(geo.quat_rotate_inv(qz, 0.0, 1.0, 0.0), (1, 0, 0), atol=1e-12)


def test_unknown_kind_is_no_contact():
    assert geo.closest_point(99, _row(), 0.0, 0.0, 0.0)[6] == math.inf
