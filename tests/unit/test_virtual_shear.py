"""The direct shear test's pure parts: the Mohr-Coulomb fit and its standard errors,
the peak and critical-state readings of a stress-ratio trace, the apparatus's checks,
the ``[shear]`` section and the leveling test's ``phi_source``, and the box's model (its
walls, their friction). (The simulations: tests/physics/test_shear.py.)"""

import math

import numpy as np
import pytest

from demcal.campaign.schema.level import LevelSpec
from demcal.campaign.schema.shear import ShearSpec
from demcal.errors import InputError
from demcal.virtual.level import check_phi_source
from demcal.virtual.shear import (
    ShearApparatus,
    apparatus_from_dict,
    apparatus_to_dict,
    build_shear_model,
    check_normal_stresses,
    coulomb_fit,
    peak_and_critical,
)


def test_coulomb_fit_recovers_a_line_and_its_standard_error():
    sigma = np.array([150.0, 300.0, 450.0])
    exact = coulomb_fit(sigma, sigma * math.tan(math.radians(35.0)))
    assert exact.phi_deg == pytest.approx(35.0, abs=1e-9)
    assert exact.phi_se_deg == pytest.approx(0.0, abs=1e-9)
    assert exact.phi_free_deg == pytest.approx(35.0, abs=1e-9)
    assert exact.c_pa == pytest.approx(0.0, abs=1e-9)
    # noisy points: the through-origin slope and its SE by hand (s^2 = RSS / (n - 1),
    # SE(k) = s / sqrt(sum sigma^2)), as an angle by the delta method
    tau = np.array([110.0, 205.0, 330.0])
    k = float(sigma @ tau / (sigma @ sigma))
    s = math.sqrt(float(np.sum((tau - k * sigma) ** 2)) / 2)
    se = s / math.sqrt(float(sigma @ sigma))
    f = coulomb_fit(sigma, tau)
    assert f.phi_deg == pytest.approx(math.degrees(math.atan(k)))
    assert f.phi_se_deg == pytest.approx(math.degrees(se / (1 + k * k)))
    # with the intercept free: numpy's own least squares and its covariance
    p, cov = np.polyfit(sigma, tau, 1, cov="unscaled")
    rss = float(np.sum((tau - np.polyval(p, sigma)) ** 2))
    assert f.phi_free_deg == pytest.approx(math.degrees(math.atan(p[0])))
    assert f.c_pa == pytest.approx(p[1])
    assert f.c_se_pa == pytest.approx(math.sqrt(cov[1, 1] * rss / 1))
    # one point: an angle, no error
    one = coulomb_fit([200.0], [140.0])
    assert one.phi_deg == pytest.approx(math.degrees(math.atan(0.7)))
    assert math.isnan(one.phi_se_deg) and math.isnan(one.phi_free_deg)


def test_peak_and_critical_state_of_a_made_up_trace():
    # a dense sample's ratio: a rise to a peak of 0.8 at 2 mm, a fall to 0.5, noise
    u = np.linspace(0.0, 9e-3, 91)
    ratio = np.where(u < 2e-3, 0.8 * u / 2e-3, 0.5 + 0.3 * np.exp(-(u - 2e-3) / 1e-3))
    rng = np.random.default_rng(0)
    noisy = ratio + rng.normal(0.0, 0.02, u.size)
    peak, k, crit, sd = peak_and_critical(u, noisy, 9e-3)
    assert u[k] == pytest.approx(2e-3, abs=0.4e-3)
    assert peak == pytest.approx(0.8, abs=0.05)  # smoothing lowers a sharp peak a little
    assert crit == pytest.approx(0.5, abs=0.02)
    assert sd == pytest.approx(0.02, rel=0.35)
    assert peak_and_critical(u[:2], noisy[:2], 9e-3)[1] == -1  # too short: nothing


def test_apparatus_and_section_name_bad_input():
    app = ShearApparatus().checked()
    assert apparatus_from_dict(apparatus_to_dict(app)) == app
    for d, field in [({"box_length_mm": 2.0}, "shear.box_length_mm"),
                     ({"travel_mm": 40.0}, "shear.travel_mm"),  # past half the box
                     ({"speed": 0.0}, "shear.speed"),
                     ({"gap_mm": 1.0}, "shear.gap_mm"),
                     ({"lid_material": 3}, "shear.lid_material")]:
        with pytest.raises(InputError, match=f"^{field}"):
            apparatus_from_dict(d)
    spec = ShearSpec.from_dict({"box_length_mm": 70.0, "normal_stresses_pa": [120, 360],
                                "seed": 2})
    assert spec.normal_stresses == (120.0, 360.0) and spec.seed == 2
    assert ShearSpec.from_dict(spec.to_dict()) == spec
    for d, field in [({"normal_stresses_pa": [100, 100]}, "shear.normal_stresses_pa"),
                     ({"normal_stresses_pa": [100, -5]}, r"shear.normal_stresses_pa\[1\]"),
                     ({"normal_stresses_pa": []}, "shear.normal_stresses_pa"),
                     ({"seed": -1}, "shear.seed")]:
        with pytest.raises(InputError, match=f"^{field}"):
            ShearSpec.from_dict(d)
    assert check_normal_stresses(250) == (250.0,)


def test_level_phi_source_is_read_and_checked():
    assert check_phi_source("heap") == ("heap", pytest.approx(math.nan, nan_ok=True),
                                        pytest.approx(math.nan, nan_ok=True))
    assert check_phi_source(38.0, 1.5)[1:] == (38.0, 1.5)
    assert check_phi_source(38.0)[2] == 0.0
    with pytest.raises(InputError, match="^phi_source"):
        check_phi_source("repose")
    with pytest.raises(InputError, match="^phi_source"):
        check_phi_source(80.0)
    with pytest.raises(InputError, match="^phi_se"):
        check_phi_source("shear", 1.0)  # the test measures its own
    spec = LevelSpec.from_dict({"phi_source": 40.5, "phi_se_deg": 1.2})
    assert (spec.phi_source, spec.phi_se) == (40.5, 1.2)
    assert LevelSpec.from_dict(spec.to_dict()) == spec
    assert LevelSpec.from_dict({"phi_source": "shear"}).phi_source == "shear"
    assert LevelSpec.from_dict({"phi_source": "shear_critical"}).phi_source == \
        "shear_critical"
    with pytest.raises(InputError, match="^level.phi_source"):
        LevelSpec.from_dict({"phi_source": "angle"})


@pytest.mark.parametrize("source, angle", [("shear", 47.6), ("shear_critical", 41.4),
                                           ("heap", 26.8), (35.0, 35.0)])
def test_each_phi_source_gives_the_band_its_own_angle(source, angle, monkeypatch):
    """The band's angle follows phi_source: the shear test's peak or its critical state
    (a stand-in result here: what is checked is which of its angles reaches the band),
    the heap's slope, or the given angle; the shear test runs only for its sources."""
    from demcal.virtual import level as L
    from demcal.virtual import shear as S

    calls = []

    class _Shear:
        phi_peak_deg, phi_peak_se_deg = 47.6, 0.2
        phi_critical_deg, phi_critical_se_deg = 41.4, 0.9

        def to_dict(self):
            return {"phi_peak_deg": 47.6, "phi_critical_deg": 41.4, "points": []}

    monkeypatch.setattr(S, "run_shear", lambda **kw: calls.append(kw) or _Shear())
    kind, given, se = check_phi_source(source, 1.0 if kind_given(source) else None)
    phi, phi_se, summary = L._band_angle(kind, (given, se), (26.8, 3.2), {}, {"seed": 0})
    assert phi == angle
    assert phi_se == {"shear": 0.2, "shear_critical": 0.9, "heap": 3.2}.get(source, 1.0)
    assert bool(calls) == (source in L.SHEAR_SOURCES)
    assert (summary.get("phi_critical_deg") == 41.4) == (source in L.SHEAR_SOURCES)


def kind_given(source) -> bool:
    return not isinstance(source, str)


def test_shipped_study_has_a_shear_section_and_the_level_band_uses_it():
    from demcal.campaign.level_uq import level_study
    from demcal.campaign.schema.study import load_study

    s = load_study(None)
    assert s.shear is not None and "shear" in s.to_dict()
    assert s.level.phi_source == "shear"
    # level-uq's runs leave the band at the heap's angle: the draft is their response,
    # and three shear tests would add about 6 min to each
    study, _ = level_study(s)
    opts = study.virtual_test.options
    assert "phi_source" not in opts and "shear" not in opts


def test_the_box_walls_and_their_friction():
    from demcal.grain import GrainModel
    from demcal.virtual._common import resolve_system

    sys_ = resolve_system(None, 2e6).with_grain(GrainModel.sphere(3.5e-3))
    app = ShearApparatus(box_length=0.035, box_width=0.0175, lower_depth=0.012,
                         upper_depth=0.012, travel=0.006).checked()
    model, _, n, groups = build_shear_model(sys_, app)
    wa = model.walls
    mu = model.tables["mu_s"]
    p = model.material_index["wheat"]

    def mat(g):
        return wa.wall_material[wa.group_wall_start[g]]

    # the floor and the lid as rough as the grains themselves, every other wall smooth
    pp = sys_.pairs["wheat-wheat"]["static_friction"]
    assert mu[p, mat(groups["lid"])] == pytest.approx(pp)
    assert mu[p, mat(groups["lower"][0])] == pytest.approx(pp)
    for g in groups["lower"][1:] + groups["ring"]:
        assert mu[p, mat(g)] == 0.0
    # the ring moves along +x at the speed for travel / speed; the lower box stands
    for g in groups["ring"]:
        m = wa.group_motion[g]
        assert m[0] == pytest.approx(app.speed) and m[7] - m[6] == pytest.approx(
            app.travel / app.speed)
    for g in groups["lower"]:
        assert not np.any(wa.group_motion[g, :6])
    # the ring's walls start at the plane, the lower box's end there
    z_lo = [wa.group_origin[g, 2] + model.walls.wall_geom[wa.group_wall_start[g], 1]
            for g in groups["lower"][1:3]]
    np.testing.assert_allclose(z_lo, app.lower_depth)
    assert n > 0.62 * app.box_length * app.box_width * app.fill / (
        math.pi / 6 * 3.5e-3 ** 3)


@pytest.mark.parametrize("argv, field", [
    (["--box-length-mm", "2"], "--box-length-mm"),
    (["--travel-mm", "40"], "--travel-mm"),  # past half the 60 mm box
    (["--normal-stress-pa", "100", "-1"], "--normal-stress-pa[1]"),
    (["--box-width-mm", "15"], "shear.box_width_mm"),  # below three grain lengths
    (["--plate", "glass"], "--plate"),
])
def test_cli_shear_refuses_bad_input_naming_it(argv, field, capsys):
    from demcal.cli.main import main

    rc = main(["virtual", "shear", *argv, "--json"])
    assert rc == 2
    assert f"{field}:" in capsys.readouterr().err


def test_a_campaign_of_the_shear_test_is_checked_when_read():
    from demcal.campaign.schema.virtual_test import VirtualTestSpec
    from demcal.campaign.tasks import get_test

    assert get_test("shear").fn.__name__ == "_shear"
    vt = VirtualTestSpec.from_dict({"name": "shear", "apparatus": {"box_length_mm": 70.0},
                                    "options": {"normal_stresses": [150, 300]}})
    assert vt.apparatus["box_length_mm"] == 70.0 and vt.apparatus["upper_depth_mm"] == 20.0
    with pytest.raises(InputError, match="virtual_test.options.normal_stresses"):
        VirtualTestSpec.from_dict({"name": "shear", "options": {"normal_stresses": [0]}})
    with pytest.raises(InputError, match="virtual_test.apparatus.travel_mm"):
        VirtualTestSpec.from_dict({"name": "shear", "apparatus": {"travel_mm": 50.0}})


def test_a_length_flag_gives_the_study_tables_apparatus_to_the_bit():
    """``--travel-mm 9`` and ``[shear] travel_mm = 9`` are one apparatus: 9 mm x 1e-3 and
    9 mm / 1e3 differ in the last bit, and a simulation started a bit apart diverges."""
    from demcal.campaign.schema.shear import ShearSpec
    from demcal.cli.virtual import _parser, _shear_apparatus
    from demcal.virtual.shear import apparatus_from_dict

    a = _parser().parse_args(["shear", "--travel-mm", "9", "--box-length-mm", "90"])
    app = _shear_apparatus(a, ShearSpec())
    assert app == apparatus_from_dict({"travel_mm": 9, "box_length_mm": 90})
    assert app.travel == 9 / 1e3 and app.travel != 9 * 1e-3
