"""Bench-test reductions against the formulas evaluated by hand."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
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


# --------------------------------------------------------------------------- any readings
NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.integers(min_value=-10**30, max_value=10**30),
                   st.sampled_from([0.0, -0.0, 90.0, 89.999999999999, 1e308, 5e-324]))
READINGS = st.one_of(NUMBER, st.lists(NUMBER, max_size=5), st.none(), st.text(max_size=4),
                     st.lists(st.text(max_size=3), max_size=3))
FIELDS = {
    static_friction: {"angles_deg"},
    restitution: {"h_drop", "h_rebound"},
    rolling_friction: {"theta_deg", "S", "L"},
    grain_figures: {"thousand_grain_mass_g", "length_mm", "width_mm", "thickness_mm",
                    "volume_mm3", "particle_density", "bulk_density"},
}


def _reduce(fn, *args, **kw):
    """The reduction's result (every number finite), or its InputError (field named)."""
    try:
        r = fn(*args, **kw).to_dict()
    except InputError as e:
        assert e.field in FIELDS[fn] and e.reason, str(e)
        return e
    summary = r["true_density_kg_m3"] if fn is grain_figures else r
    for v in (summary["mean"], summary["sd"], *(summary["ci95"] or ())):
        assert v is None or math.isfinite(v), r
    if fn is grain_figures:
        assert math.isfinite(r["volume_m3"]) and r["volume_m3"] > 0
        assert r["porosity"] is None or 0.0 <= r["porosity"] <= 1.0
    return r


@given(a=READINGS, b=READINGS, c=READINGS)
def test_property_any_readings_reduce_to_finite_figures_or_are_refused_by_name(a, b, c):
    for fn, args in ((static_friction, (a,)), (restitution, (a, b)),
                     (rolling_friction, (a, b, c))):
        e = _reduce(fn, *args)
        if isinstance(e, InputError) and "reading" in e.reason:
            assert "(" in e.reason or "[" in e.reason or "exceeds" in e.reason, str(e)


@given(m=READINGS, sizes=st.tuples(NUMBER, NUMBER, NUMBER),
       densities=st.tuples(st.one_of(st.none(), NUMBER), st.one_of(st.none(), NUMBER)),
       volume=st.one_of(st.none(), NUMBER))
def test_property_any_grain_figures_are_finite_or_refused_by_name(m, sizes, densities, volume):
    _reduce(grain_figures, m, *sizes, particle_density=densities[0],
            bulk_density=densities[1], volume_mm3=volume, warn=False)


@pytest.mark.parametrize("call, field, text", [
    (lambda: static_friction([30, math.nan]), "angles_deg",
     "every reading must be a finite number in (0, 90) deg; reading 2 is nan"),
    (lambda: static_friction([math.inf]), "angles_deg", "reading 1 is inf"),
    (lambda: restitution([100, 200], [10, 20, 30]), "h_drop",
     "give one value, or one per rebound height (3); got 2"),
    (lambda: restitution(100, [-1]), "h_rebound", "finite number in [0, inf); reading 1 is -1"),
    (lambda: rolling_friction(15, [20, 20], [1, 2, 3]), "S", "one per roll distance (3)"),
    (lambda: grain_figures(39.8, 7.0, 3.5, 3.1, bulk_density=2000, warn=False),
     "bulk_density", "a bed cannot be denser than its kernels"),
    (lambda: grain_figures(39.8, 7.0, 3.5, math.nan, warn=False), "thickness_mm",
     "finite number in (0, inf) mm"),
])
def test_bad_readings_name_the_field_the_range_and_the_reading(call, field, text):
    with pytest.raises(InputError) as e:
        call()
    assert e.value.field == field and text in e.value.reason, str(e.value)


def test_huge_but_valid_readings_stay_finite():
    # L / S overflows: mu_r = sin / (cos + L/S) -> 0 exactly, not inf/inf = NaN
    assert rolling_friction(15, 1e-300, 1e300).mean == 0.0
