"""Bench-test reductions against the formulas evaluated by hand."""

import math
import warnings

import numpy as np
import pytest
from scipy import stats

from demcal.errors import InputError
from demcal.lab import grain_figures, restitution, rolling_friction, static_friction


def test_static_friction_tan_of_slip_angle():
    ang = [27.5, 28.0, 28.2, 27.9]
    mu = [math.tan(math.radians(a)) for a in ang]
    r = static_friction(ang)
    assert np.isclose(r.mean, np.mean(mu)) and np.isclose(r.sd, np.std(mu, ddof=1))
    half = stats.t.ppf(0.975, 3) * np.std(mu, ddof=1) / 2
    assert np.allclose(r.ci95, (np.mean(mu) - half, np.mean(mu) + half))
    # the study's three slip angles against its published coefficients
    for a, pub in [(27.9, 0.53), (26.3, 0.494), (31.9, 0.622)]:
        assert abs(static_friction([a]).mean - pub) < 0.0006


def test_restitution_sqrt_rebound_over_drop():
    r = restitution(200.0, [54.08, 54.0])
    assert np.isclose(r.values[0], 0.52, atol=1e-6)
    with pytest.raises(InputError, match="swapped"):
        restitution(54.0, [200.0])


def test_rolling_friction_energy_balance():
    th, S, L = 5.0, 20.0, 30.0
    t = math.radians(th)
    mu = S * math.sin(t) / (S * math.cos(t) + L)
    # energy check: m g sin(t) S = mu m g cos(t) S + mu m g L
    assert np.isclose(math.sin(t) * S, mu * math.cos(t) * S + mu * L)
    assert np.isclose(rolling_friction(th, S, [L]).mean, mu)
    with pytest.raises(InputError):
        rolling_friction(95, S, [L])


def test_grain_density_and_bulk_density_warning():
    v = math.pi / 6 * 7.02 * 3.50 * 3.12  # mm3
    rho = 39.8e-3 / 1000 / (v * 1e-9)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        g = grain_figures(39.8, 7.02, 3.50, 3.12, particle_density=870)
    assert np.isclose(g.true_density.mean, rho)
    assert any("bulk density" in str(x.message) for x in w)
    g2 = grain_figures(39.8, 7.02, 3.5, 3.12, particle_density=1350, warn=False)
    assert not any("particle density" in s for s in g2.warnings)


def test_measured_volume_replaces_ellipsoid():
    g = grain_figures(39.8, 7.02, 3.5, 3.12, volume_mm3=29.5, warn=False)
    assert np.isclose(g.true_density.mean, 39.8e-6 / 29.5e-9)
    assert not g.warnings
