"""The direct shear test against theory (demcal.virtual.shear), on a small box of
single spheres (3.5 mm, 5 % SD, G = 2e6 Pa): 35 x 17.5 mm, 12 mm below and above the
plane, the ring moving 6 mm at 0.02 m/s; three tests, ~40 s at 1 thread.

What theory and the literature say of sphere assemblies: the friction angle rises with
the inter-particle friction and saturates (Goncu & Luding, Acta Geotechnica 8, 629,
2013; Huang, Hanley, O'Sullivan & Kwok, Int. J. Numer. Anal. Meth. Geomech. 38, 1276,
2014); dense frictional spheres (mu = 0.5, no rolling resistance) peak at about 30-40
deg and flow at a critical-state angle of about 22-28 deg (Thornton, Geotechnique 50,
43, 2000; Huang et al. 2014); frictionless spheres keep a small but non-zero critical
friction, tan phi = 0.10 (5.8 deg) in homogeneous simple shear, and no dilatancy
(Peyneau & Roux, Phys. Rev. E 78, 011307, 2008). A dense sample's peak lies above its
critical state, the difference going with its dilatancy (Bolton, Geotechnique 36, 65,
1986). The measured figures the bounds below come from are in docs/virtual_lab.md,
"The direct shear test".
"""

import math

import pytest

from demcal.grain import GrainModel
from demcal.virtual._common import resolve_system
from demcal.virtual.shear import ShearApparatus, coulomb_fit, run_shear_point

BOX = ShearApparatus(box_length=0.035, box_width=0.0175, lower_depth=0.012, upper_depth=0.012,
                     travel=0.006)


def _system(mu):
    return resolve_system(None, 2e6).with_grain(GrainModel.sphere(3.5e-3, 1.75e-4)).with_pairs(
        {"wheat-wheat.static_friction": mu, "wheat-wheat.rolling_friction": 0.0})


@pytest.fixture(scope="module")
def tests():
    rough = _system(0.5)
    smooth = _system(0.0)
    return {"rough": [run_shear_point(s, system=rough, apparatus=BOX, threads=1)
                      for s in (100.0, 400.0)],
            "smooth": run_shear_point(250.0, system=smooth, apparatus=BOX, threads=1)}


def test_frictional_spheres_peak_and_critical_angles(tests):
    pts = tests["rough"]
    peak = coulomb_fit([p.sigma_peak_pa for p in pts], [p.tau_peak_pa for p in pts])
    crit = coulomb_fit([p.sigma_critical_pa for p in pts], [p.tau_critical_pa for p in pts])
    # literature: peak 30-40 deg, critical state 22-28 deg; measured 34.7 and 35.6 deg at
    # the two loads, critical 25.7 and 27.0 deg (the critical band widened by 2 deg for
    # this 10-sphere box, whose frictionless value sits above simple shear's, below)
    assert 30.0 <= peak.phi_deg <= 40.0, peak
    assert 22.0 <= crit.phi_deg <= 30.0, crit
    for p in pts:
        # a dense sample peaks above its critical state and dilates while it does
        assert p.phi_peak_deg > p.phi_critical_deg + 3.0, p
        assert p.dilation_mm > 0.0
        # the lower box holds what the ring pushes: a sample in equilibrium
        assert p.shear_lower_ratio == pytest.approx(1.0, abs=0.05)
    # Coulomb: the shear strength grows in proportion to the normal stress (a 2.6 x
    # larger stress on the plane; a friction angle that held at the two loads within
    # the seed's few degrees)
    assert abs(pts[1].phi_peak_deg - pts[0].phi_peak_deg) < 4.0
    assert pts[1].tau_peak_pa > 2.0 * pts[0].tau_peak_pa


def test_frictionless_spheres_keep_a_small_friction_angle(tests):
    p = tests["smooth"]
    rough_crit = min(q.phi_critical_deg for q in tests["rough"])
    # simple shear: 5.8 deg; measured in this box 12.9 deg (12.2-14.0 over 100-400 Pa;
    # 10.9 deg at a quarter of the speed: part of the excess is the rate, the rest the
    # box's edges): far below the frictional spheres', above zero
    assert 5.0 <= p.phi_critical_deg <= 16.0, p
    assert p.phi_critical_deg < rough_crit - 8.0
    assert p.phi_peak_deg < min(q.phi_peak_deg for q in tests["rough"]) - 10.0
    assert math.isfinite(p.packing_fraction) and 0.5 < p.packing_fraction < 0.66
