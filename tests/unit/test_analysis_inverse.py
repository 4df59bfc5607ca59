"""Inverse solve of a surface whose level sets are known in closed form."""

import numpy as np

from demcal.analysis import ResponseSurface, inverse_solve
from demcal.doe import box_behnken


def _sphere_surface():
    # y = 10 - A^2 - B^2 - C^2 (+ tiny centre noise): level set y = 9.5 is the sphere of
    # radius sqrt(0.5) about the origin, inside the box
    D = box_behnken(3, center_points=3)
    y = 10 - (D**2).sum(axis=1)
    y[-3:] += [0.01, -0.01, 0.0]
    return ResponseSurface("quadratic").fit(D, y, list("ABC"))


def test_ridge_points_lie_on_the_level_set_inside_the_box():
    rs = _sphere_surface()
    res = inverse_solve(rs, 9.5, random_state=0)
    assert len(res.ridge_) > 100
    np.testing.assert_allclose(rs.predict(res.ridge_), 9.5, atol=1e-9)
    assert np.all(np.abs(res.ridge_) <= 1 + 1e-12)
    assert not res.extrapolated_
    assert len(res.random_) == 1000


def test_nearest_to_reference_is_radial_projection():
    rs = _sphere_surface()
    c0 = rs.coef_[0]
    r = np.sqrt(c0 - 9.5)  # exact radius of the fitted level set
    ref = np.array([0.9, 0.0, 0.0])
    res = inverse_solve(rs, 9.5, reference=ref, random_state=1)
    np.testing.assert_allclose(res.nearest_, [r, 0, 0], atol=1e-5)
    # the mean of points spread over a sphere is near its centre, far off the level set
    assert res.mean_random_response_ > 9.8


def test_unreachable_target_is_flagged_as_extrapolation():
    rs = _sphere_surface()
    res = inverse_solve(rs, 6.0, random_state=0)  # needs |x| = 2: outside the box
    assert res.extrapolated_ and len(res.ridge_) == 0
    assert np.isclose(np.linalg.norm(res.nearest_), np.sqrt(rs.coef_[0] - 6.0), atol=1e-4)
