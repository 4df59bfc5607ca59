"""Union mass properties of overlapping spheres against independent integrations."""

import math

import numpy as np
import pytest

from demcal.dem.bodies import principal_frame, union_mass_properties, union_volume
from demcal.errors import InputError

RHO = 1350.0


def _grain():
    c = np.zeros((7, 3))
    c[:, 0] = np.linspace(-2.12e-3, 2.12e-3, 7)
    r = np.array([0.9, 1.15, 1.35, 1.4, 1.35, 1.15, 0.9]) * 1e-3
    return c, r


def _monte_carlo(c, r, n, seed):
    """Independent estimate: uniform samples in the bounding box, membership test."""
    rng = np.random.default_rng(seed)
    lo = (c - r[:, None]).min(0)
    hi = (c + r[:, None]).max(0)
    x = rng.uniform(lo, hi, (n, 3))
    inside = np.zeros(n, bool)
    for k in range(len(r)):
        inside |= ((x - c[k]) ** 2).sum(1) <= r[k] ** 2
    vol = inside.mean() * np.prod(hi - lo)
    xi = x[inside]
    com = xi.mean(0)
    d = xi - com
    s = RHO * vol * (d.T @ d) / len(xi)
    return RHO * vol, com, np.trace(s) * np.eye(3) - s


def test_single_sphere_is_exact():
    m, com, inertia = union_mass_properties([[1.0, 2.0, 3.0]], [0.5], RHO)
    m_th = RHO * 4 / 3 * math.pi * 0.125
    assert m == pytest.approx(m_th, rel=1e-14)
    np.testing.assert_allclose(com, [1, 2, 3])
    np.testing.assert_allclose(inertia, 0.4 * m_th * 0.25 * np.eye(3), rtol=1e-14)


def test_two_sphere_lens_volume_analytic():
    """V = V1 + V2 - lens, lens = pi (R+r-d)^2 (d^2 + 2dr - 3r^2 + 2dR + 6rR - 3R^2) / (12 d)."""
    big, small, d = 1.0, 0.7, 1.1
    lens = (
        math.pi
        * (big + small - d) ** 2
        * (d * d + 2 * d * small - 3 * small**2 + 2 * d * big + 6 * small * big - 3 * big**2)
        / (12 * d)
    )
    v_th = 4 / 3 * math.pi * (big**3 + small**3) - lens
    v = union_volume([[0, 0, 0], [d, 0, 0]], [big, small])
    assert v == pytest.approx(v_th, rel=2e-5)


def _cap(radius, h):
    """Volume of a spherical cap of height h and its centroid distance from the centre."""
    return math.pi * h * h * (3 * radius - h) / 3, 3 * (2 * radius - h) ** 2 / (
        4 * (3 * radius - h)
    )


def test_two_sphere_centre_of_mass_analytic():
    """Lens = cap of sphere 1 beyond the intersection plane + cap of sphere 2 before it."""
    big, small, d = 1.0, 0.7, 1.1
    x_p = (d * d + big**2 - small**2) / (2 * d)  # intersection plane, from centre 1
    v1_cap, x1 = _cap(big, big - x_p)  # centroid at +x1 from centre 1
    v2_cap, x2 = _cap(small, x_p - (d - small))  # centroid at d - x2
    v1 = 4 / 3 * math.pi * big**3
    v2 = 4 / 3 * math.pi * small**3
    vol = v1 + v2 - v1_cap - v2_cap
    x_th = (v2 * d - v1_cap * x1 - v2_cap * (d - x2)) / vol
    m, com, _ = union_mass_properties([[0, 0, 0], [d, 0, 0]], [big, small], 1.0)
    assert m == pytest.approx(vol, rel=2e-5)
    assert com[0] == pytest.approx(x_th, rel=2e-5)
    assert abs(com[1]) < 1e-9 and abs(com[2]) < 1e-9


def test_contained_sphere_adds_nothing():
    m1, c1, i1 = union_mass_properties([[0, 0, 0]], [1.0], RHO)
    m2, c2, i2 = union_mass_properties([[0, 0, 0], [0.2, 0.1, 0.0]], [1.0, 0.5], RHO)
    assert m2 == pytest.approx(m1, rel=1e-6)
    np.testing.assert_allclose(i2, i1, rtol=1e-5, atol=1e-6 * i1[0, 0])
    # order does not matter: small sphere first
    m3, _, i3 = union_mass_properties([[0.2, 0.1, 0.0], [0, 0, 0]], [0.5, 1.0], RHO)
    assert m3 == pytest.approx(m1, rel=1e-5)
    np.testing.assert_allclose(i3, i1, rtol=1e-4, atol=1e-5 * i1[0, 0])


def test_seven_sphere_grain_against_monte_carlo():
    """Theory: union integral; independent check 3e6-sample Monte Carlo (SE ~0.05 %), tol 0.3 %."""
    c, r = _grain()
    rng = np.random.default_rng(7)
    # a generic orientation and offset so nothing is axis-aligned
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    c = c @ q.T + np.array([1e-3, -2e-3, 0.5e-3])
    m, com, inertia = union_mass_properties(c, r, RHO)
    m_mc, com_mc, i_mc = _monte_carlo(c, r, 3_000_000, seed=1)
    assert m == pytest.approx(m_mc, rel=3e-3)
    np.testing.assert_allclose(com, com_mc, atol=2e-6)
    scale = np.abs(inertia).max()
    np.testing.assert_allclose(inertia, i_mc, atol=3e-3 * scale)
    # the union is clearly less than the sum of the sphere masses
    assert m < 0.8 * RHO * 4 / 3 * math.pi * (r**3).sum()


def test_converged():
    """Resolution 160 agrees with 320 to 1e-4 (target 0.1 %). Its speed is a benchmark's
    business, not a test's: a wall-clock bound fails on a busy machine."""
    c, r = _grain()
    m, _, inertia = union_mass_properties(c, r, RHO)
    m2, _, i2 = union_mass_properties(c, r, RHO, n_theta=320)
    assert m == pytest.approx(m2, rel=1e-4)
    np.testing.assert_allclose(inertia, i2, rtol=1e-4, atol=1e-4 * np.abs(i2).max())


def test_principal_frame():
    c, r = _grain()
    rng = np.random.default_rng(2)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    _, _, inertia = union_mass_properties(c @ q.T, r, RHO)
    moments, axes = principal_frame(inertia)
    assert np.all(np.diff(moments) >= 0)
    assert np.linalg.det(axes) == pytest.approx(1.0)
    np.testing.assert_allclose(axes @ np.diag(moments) @ axes.T, inertia, atol=1e-9 * moments[-1])
    # the long axis (smallest moment) is the grain's x axis rotated by q
    assert abs(abs(axes[:, 0] @ q[:, 0]) - 1) < 1e-6


def test_bad_input():
    with pytest.raises(InputError, match="radii"):
        union_mass_properties([[0, 0, 0]], [-1.0], RHO)
    with pytest.raises(InputError, match="density"):
        union_mass_properties([[0, 0, 0]], [1.0], 0.0)
    with pytest.raises(InputError, match="centres"):
        union_mass_properties([[0, 0]], [1.0], RHO)
    with pytest.raises(InputError, match="inertia"):
        principal_frame(np.array([[1.0, 2.0, 0], [0, 1, 0], [0, 0, 1]]))
