"""The leveling test against theory (demcal.virtual.level), on a bed of single spheres
small enough for the default tier (two passes over one poured bed, ~1 min at 1 thread).

The bed: spheres of 3.5 mm (5 % SD) at the quick preset's G = 2e6 Pa, a box of
120 x 21 x 24 mm with frictionless sides, a vertical steel blade 12 mm deep moving
30 mm at 0.1 and 0.05 m/s; the same seed pours the same bed for both (the blade's
motion starts after the pour), so the two passes differ by the speed alone.
The figures these tests' bounds come from (each run with run_level on exactly these
settings, seed 0 unless said) are in docs/virtual_lab.md, "The leveling test".
"""

import math
from dataclasses import replace

import pytest

from demcal.grain import GrainModel
from demcal.virtual._common import resolve_system
from demcal.virtual.level import LevelApparatus, run_level
from demcal.virtual.shear import ShearApparatus

BASE = LevelApparatus(box_length=0.12, box_width=0.021, bed_depth=0.024, blade_depth=0.012,
                      blade_height=0.04, travel=0.03, start=0.008)


def _system(diameter=3.5e-3):
    return resolve_system(None, 2e6).with_grain(GrainModel.sphere(diameter, 0.05 * diameter))


#: the direct shear test of the same spheres (tests/physics/test_shear.py's box), one
#: normal stress: a lid of 150 Pa and the sample's own weight, about the stresses on a
#: 12 mm blade's wedge (gamma d = 95 Pa, times the passive coefficient)
SHEAR = {"apparatus": ShearApparatus(box_length=0.035, box_width=0.0175, lower_depth=0.012,
                                     upper_depth=0.012, travel=0.006),
         "normal_stresses": [150.0]}


@pytest.fixture(scope="module")
def passes():
    sys_ = _system()
    kw = {0.1: {"phi_source": "shear", "shear": SHEAR}, 0.05: {}}
    return {v: run_level(system=sys_, apparatus=replace(BASE, speed=v), threads=1, seed=0,
                         **kw[v]) for v in (0.1, 0.05)}


def test_bed_packs_between_random_loose_and_random_close_packing(passes):
    r = passes[0.1]
    # monodisperse spheres pack between random loose (0.555, Onoda & Liniger, PRL 64,
    # 2727, 1990) and random close packing (0.64, Scott & Kilgour 1969); measured 0.599
    assert 0.555 <= r.packing_fraction <= 0.645
    assert r.bulk_density == pytest.approx(r.packing_fraction * 1350.0)
    # the strike-off leaves the surface at the nominal depth within a grain radius
    assert abs(r.surface_mm - 24.0) < 1.75


def test_draft_against_the_passive_wedge(passes):
    for r in passes.values():
        assert r.heap_wedge_lo_n < r.heap_wedge_draft_n < r.heap_wedge_hi_n
        ratio = r.draft_mean_n / r.heap_wedge_draft_n
        # lower bound, theory: the heap at rest gives the grains' critical-state angle,
        # and a dense bed's peak friction angle is never below it (Bolton, Geotechnique
        # 36, 65, 1986), so the draft cannot be below the wedge at that angle. Upper
        # bound, measured: the DEM draft sits 1.9-2.5 x that wedge on this bed (seeds 0
        # and 1, both speeds; the wheat default case: 1.9-3.3, docs/virtual_lab.md); 3.5
        # leaves room for the seed-to-seed spread (13 %)
        assert 1.0 <= ratio <= 3.5, ratio
        # the friction angle that reproduces the draft lies between the heap's angle and
        # the largest a dense sand shows at low stress (about 50 deg, Bolton 1986)
        assert r.heap_phi_deg <= r.phi_equivalent_deg <= 50.0
    assert passes[0.05].phi_source == "heap" and passes[0.05].phi_deg == passes[0.05].heap_phi_deg


def test_draft_lies_below_the_wedge_at_the_shear_tests_peak_angle(passes):
    r = passes[0.1]
    assert r.phi_source == "shear" and r.shear["points"][0]["normal_stress_pa"] == 150.0
    # the planar wedge is a collapse mechanism: at the material's peak strength its force
    # bounds the passive force from above (the upper-bound theorem of limit analysis, for
    # a non-associated material too: Drescher & Detournay, Geotechnique 43, 443, 1993),
    # and the heap's angle bounds it from below (test above). Measured on this bed: peak
    # 51.4 deg (critical 41.0) at 253 Pa on the plane, the wedge there 1.15 N against a
    # draft of 0.199 N (0.17 x), the heap's wedge 0.103 N; the equivalent angle 32.9 deg.
    # One normal stress gives no standard error: the band is its line alone
    assert r.phi_deg > r.heap_phi_deg + 10.0
    assert math.isnan(r.phi_sd_deg) and math.isnan(r.wedge_lo_n)
    assert r.heap_wedge_draft_n <= r.draft_mean_n <= r.wedge_draft_n, r
    assert r.heap_phi_deg <= r.phi_equivalent_deg <= r.phi_deg


def test_heap_height_follows_the_mass_balance(passes):
    r = passes[0.1]
    # leveling_notes.md: a 2-D heap of the pushed grains, h = sqrt(2 d x tan theta),
    # theta its slope; measured within 4.5 % on this bed (seeds 0 and 1); 15 % allowed
    h = math.sqrt(2.0 * r.depth_mm * 30.0 * math.tan(math.radians(r.heap_phi_deg)))
    assert r.heap_height_mm == pytest.approx(h, rel=0.15)
    # behind the blade the surface lies near the blade's edge (12 mm below 24 mm), far
    # below the surface before the pass; its SD is about a grain radius (measured 2.1 mm)
    assert r.surface_behind_mm < r.surface_mm - 0.5 * r.depth_mm
    assert 0.3 < r.surface_sd_mm < 3.5


def test_draft_barely_depends_on_speed_below_0_3_m_s(passes):
    fast, slow = passes[0.1].draft_mean_n, passes[0.05].draft_mean_n
    # the wedge's inertia term adds 6.7 % from 0.05 to 0.1 m/s at this depth (less with
    # the heap's surcharge); measured: 0.199 N vs 0.206 N. 20 %: above the seed-to-seed
    # difference of the draft (0.199 vs 0.226 N, seeds 0 and 1), below a viscous
    # (rate-proportional) drag, which would double it
    assert fast / slow == pytest.approx(1.0, abs=0.2)
    assert passes[0.1].trace["travel_mm"][-1] > 29.0  # the whole travel was recorded


@pytest.mark.slow
def test_deeper_blade_draft_approaches_the_wedge_and_grows_with_depth():
    """Two depths in one 200 x 21 x 36 mm box, the travel in proportion (the same x / d,
    so that heap and wedge scale together): 12 and 24 mm (3.4 and 6.9 sphere
    diameters). 110 s at 1 thread on the 2-core machine at low load."""
    sys_ = _system()
    box = replace(BASE, box_length=0.2, bed_depth=0.036, blade_height=0.06)
    r1 = run_level(system=sys_, apparatus=replace(box, blade_depth=0.012, travel=0.03),
                   threads=1)
    r2 = run_level(system=sys_, apparatus=replace(box, blade_depth=0.024, travel=0.06),
                   threads=1)
    shallow = r1.draft_mean_n / r1.heap_wedge_draft_n
    deep = r2.draft_mean_n / r2.heap_wedge_draft_n
    # the deeper blade draws closer to the wedge: measured 1.36 x (0.618 N against
    # 0.455 N) at 6.6 diameters, 2.09 x at 3.2 (benchmarks/level_theory.py, its
    # docstring's second command); 1 from theory (the heap's angle is a lower bound of
    # the bed's, test above), 1.6 = 1.36 + the seed-to-seed 15 %
    assert 1.0 <= deep <= 1.6, deep
    assert deep < shallow, (deep, shallow)
    ratio = r2.draft_mean_n / r1.draft_mean_n
    d2 = (r2.depth_mm / r1.depth_mm) ** 2
    # w d^2: measured 3.06 for d2 = 4.33 (an exponent of 1.53, the shallow blade drawing
    # twice its wedge); [0.55, 1.2] x d2 leaves the seed's spread around that and fails a
    # draft linear in d (ratio 2.08) or cubic (9.0)
    assert 0.55 * d2 <= ratio <= 1.2 * d2, (ratio, d2)
