"""Angle extraction: the flank fitter, simulated piles that look like the engine's (flat
7-sphere grains, a bumpy surface, a skirt of single grains, a rounded or flat apex, an
asymmetric heap), real simulated piles, and photographs."""

from pathlib import Path

import numpy as np
import pytest

from demcal.errors import InputError
from demcal.imaging import fit_flank_angle, photo_angle, pile_angle
from demcal.imaging.synthetic import (
    cone_pile,
    cone_surface,
    grain_pile,
    pile_image,
    side_view_image,
)

PILES = Path(__file__).resolve().parents[1] / "data" / "piles"


def _profile(angle, n=400, noise=0.2, outliers=0, seed=0):
    """A pile flank of known angle with a rounded cap, a toe skirt, noise and outliers [mm]."""
    rng = np.random.default_rng(seed)
    r = np.linspace(0, 60, n)
    h = 40 * np.tan(np.radians(angle))
    t = np.tan(np.radians(angle))
    z = h - t * r - np.where(r < 6, t / 12 * (6 - r) ** 2, 0.0)  # rounded cap, tangent at 6
    z = np.where(r > 40, 1.0 * np.exp(-(r - 40) / 5), z)  # toe skirt
    z = z + rng.normal(0, noise, n)
    if outliers:
        i = rng.choice(np.flatnonzero((z > 0.3 * h) & (z < 0.7 * h)), outliers, replace=False)
        z[i] += rng.uniform(3, 8, outliers)  # loose grains lying on the flank
    return r, z


@pytest.mark.parametrize("angle", [15.0, 28.3, 40.0])
@pytest.mark.parametrize("method", ["lsq", "huber", "theilsen", "ransac"])
def test_flank_fitter_recovers_known_angle(angle, method):
    r, z = _profile(angle)
    f = fit_flank_angle(r, z, method=method, z_base=0.0)
    assert f.angle_deg == pytest.approx(angle, abs=0.3)
    assert f.r_fit.min() > 5 and f.r_fit.max() < 41  # cap and toe left out


@pytest.mark.parametrize("method", ["huber", "theilsen", "ransac"])
def test_robust_methods_resist_outliers_where_least_squares_does_not(method):
    r, z = _profile(28.3, outliers=40, seed=3)
    robust = fit_flank_angle(r, z, method=method, z_base=0.0).angle_deg
    lsq = fit_flank_angle(r, z, method="lsq", z_base=0.0).angle_deg
    assert abs(robust - 28.3) < 0.8
    assert abs(robust - 28.3) < abs(lsq - 28.3)


def test_fitting_the_whole_profile_is_wrong():
    # the cap and toe bias the angle: a fitter without the toe/cap cut must fail
    r, z = _profile(28.3, noise=0.0)
    whole = fit_flank_angle(r, z, toe=0.0, cap=0.0, method="lsq", z_base=0.0)
    assert abs(whole.angle_deg - 28.3) > 2.0


def test_the_flank_ends_at_the_first_point_below_the_toe():
    """Beyond the toe, two grains lying on each other (z = 6 mm, above a 5 mm toe cut)
    far out on the skirt are not part of the flank: the fit stops at the first point
    under the cut. Selecting the points by height alone takes them in and reads 4 deg
    low."""
    r = np.linspace(0.0, 90.0, 901)
    z = np.maximum(20.0 - np.tan(np.radians(25.0)) * r, 2.8)  # a 25 deg flank, then skirt
    z[(r > 70) & (r < 75)] = 6.0
    f = fit_flank_angle(r, z, toe=0.0, z_base=0.0, z_floor=5.0)
    assert f.angle_deg == pytest.approx(25.0, abs=0.01)
    assert f.r_fit.max() < 32.2 <= f.r_toe < 32.3  # 20 mm - 25 deg reaches 5 mm at 32.17
    by_height = (z >= 5.0) & (z <= 16.0)
    s = np.polyfit(r[by_height], z[by_height], 1)[0]
    assert np.degrees(np.arctan(-s)) < 21.0


def test_flank_fitter_input_errors():
    with pytest.raises(InputError):
        fit_flank_angle([0, 1], [1, 0])
    with pytest.raises(InputError):
        fit_flank_angle(np.arange(10), np.arange(10), toe=0.6, cap=0.5)
    with pytest.raises(InputError, match="valid"):
        fit_flank_angle(np.arange(10.0), -np.arange(10.0), method="magic")


SKIRT = dict(skirt_radius=(0.055, 0.09))
GRAIN_PILES = {
    "cone 18 deg": (18.0, dict(surface=cone_surface(18.0, 0.05), **SKIRT)),
    "cone 28 deg": (28.0, dict(surface=cone_surface(28.0, 0.05), **SKIRT)),
    "cone 35 deg": (35.0, dict(surface=cone_surface(35.0, 0.05), **SKIRT)),
    "one-sided skirt of 150": (28.0, dict(surface=cone_surface(28.0, 0.05),
                                          skirt_sector_deg=90.0, skirt=150,
                                          skirt_tilted=0.3, **SKIRT)),
    "rounded apex": (25.0, dict(surface=cone_surface(25.0, 0.05, round_radius=0.015),
                                **SKIRT)),
    "flat top": (30.0, dict(surface=cone_surface(30.0, 0.05, top_height=0.02), **SKIRT)),
}


@pytest.mark.parametrize("case", list(GRAIN_PILES))
def test_pile_angle_of_piles_of_grains(case):
    """Cones of the study's flat 7-sphere grain lying on the slope (bumpy: tops up to 0.35
    grain thicknesses under the surface, tilted by 12 deg SD), 90-150 single grains on
    the plate around (20-30 % of them leaning on a neighbour), a rounded or a flat apex:
    three piles each read the cone's angle within 0.5 deg on average and 0.8 deg each.
    (The outline of a rough pile sits nearer the grain tops low on the flank, where more
    grains line the view: it reads 0.15-0.35 deg under the cone through the tops; with
    smooth grains, 28.00.)"""
    truth, kw = GRAIN_PILES[case]
    got = [pile_angle(*grain_pile(seed=s, **kw)) for s in range(3)]
    ang = np.array([g.angle_deg for g in got])
    assert abs(ang.mean() - truth) < 0.5, ang
    assert np.abs(ang - truth).max() < 0.8, ang
    for g in got:
        assert len(g.flanks) == 16
        assert g.sd_deg < 2.5
        assert g.area_angle_deg == pytest.approx(truth, abs=1.5)


def test_an_asymmetric_heap_is_read_about_its_own_apex():
    """A heap of 24 deg on its left half and 32 deg on its right, with 150 single grains
    on one side only: the apex is found at the top (within 1 mm; the centroid of all
    grains, the axis of the former method, is 3.9 mm off), the camera looking along +y
    reads each flank within 1 deg, and the grains change the pile's angle by less than
    0.5 deg from the same measure of the exact surface (a dense layer of 0.2 mm spheres
    on it)."""
    surf = cone_surface(24.0, 0.05, right_angle_deg=32.0)
    pos, rad = grain_pile(surf, skirt=150, skirt_sector_deg=90.0, **SKIRT, seed=1)
    res = pile_angle(pos, rad)
    assert np.hypot(*res.apex) < 1e-3
    assert np.hypot(*pos[:, :2].mean(0)) > 3e-3
    left, right = res.views[0].flanks
    assert left.angle_deg == pytest.approx(24.0, abs=1.0)
    assert right.angle_deg == pytest.approx(32.0, abs=1.0)
    g = np.arange(-0.05, 0.05, 2e-4)
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    z = surf(x, y)
    keep = z > 0
    exact = pile_angle(np.column_stack([x[keep], y[keep], z[keep] - 2e-4]), 2e-4,
                       grain_thickness=res.grain_thickness)
    assert res.angle_deg == pytest.approx(exact.angle_deg, abs=0.5)


def test_pile_angle_on_a_tilted_offset_plate():
    pos, rad = grain_pile(cone_surface(30.0, 0.05), centre=(0.02, -0.01), seed=5, **SKIRT)
    flat = pile_angle(pos, rad)
    tilt = np.radians(10.0)
    rot = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    shift = np.array([0.1, 0.2, 0.05])
    res = pile_angle(pos @ rot.T + shift, rad, plate_point=shift, plate_normal=rot[:, 2])
    assert res.angle_deg == pytest.approx(flat.angle_deg, abs=1e-6)
    assert res.angle_deg == pytest.approx(30.0, abs=0.5)


def test_a_perfect_cone_of_spheres():
    pos, rad = cone_pile(28.3, seed=2)
    assert pile_angle(pos, rad).angle_deg == pytest.approx(28.3, abs=0.5)


def test_pile_angle_accepts_a_state_like_object():
    pos, rad = cone_pile(25.0, seed=1)

    class S:
        sphere_pos = pos
        sphere_radius = rad

    assert pile_angle(S()).angle_deg == pytest.approx(25.0, abs=0.5)


def test_pile_angle_input_errors():
    pos, rad = cone_pile(25.0, seed=1)
    for kw in (dict(n_views=0), dict(skirt=0.0), dict(cap=0.95), dict(method="eye")):
        with pytest.raises(InputError):
            pile_angle(pos, rad, **kw)
    with pytest.raises(InputError, match="no higher than its skirt"):
        pile_angle(pos * np.array([1, 1, 0.05]), rad)  # a monolayer


def test_draw_pile(tmp_path):
    from demcal.imaging import draw_pile

    res = pile_angle(*grain_pile(cone_surface(28.0, 0.05), seed=0, **SKIRT))
    out = draw_pile(res, str(tmp_path / "p.png"))
    assert open(out, "rb").read(4) == b"\x89PNG"


def _real(seed):
    d = np.load(PILES / f"steel_seed{seed}.npz")
    return d["sphere_pos"].astype(float), d["sphere_radius"].astype(float)


def test_real_piles_agree_with_the_equal_area_cone():
    """Eight piles of the engine (default funnel test on steel, seeds 0-7): the flank
    angle and the equal-area cone (no outline, no line on a flank) agree within 0.5 deg
    on average and 3 deg each (measured: mean difference -0.01 deg; one flat-topped
    pile, seed 2, +2.55 deg: its broad top makes the area profile gentler than its
    flanks)."""
    res = [pile_angle(*_real(s)) for s in range(8)]
    diff = np.array([r.angle_deg - r.area_angle_deg for r in res])
    assert abs(diff.mean()) < 0.5, diff
    assert np.abs(diff).max() < 3.0, diff


def test_the_photograph_of_a_real_pile_reads_its_outline():
    """A side view of a real simulated pile (grains dark on a light background, the plate
    a grey band, single grains on it at both sides), read by the photograph pipeline
    with the grain size in pixels: the same angle as the pile's own view along +y
    within 0.5 deg. The skirt joins the pile through the plate; the toe cut leaves it
    out."""
    pos, rad = _real(1)
    pile = pile_angle(pos, rad)
    px_mm = 8.0
    img = side_view_image(pos, rad, 0.0, px_per_mm=px_mm, seed=1)
    photo = photo_angle(img, grain_px=1e3 * pile.grain_thickness * px_mm)
    assert photo.angle_deg == pytest.approx(pile.silhouette_angle_deg, abs=0.5)
    for f in photo.flanks:
        assert f.r_fit.max() < 0.5 * img.shape[1]  # not out to the lone grains


@pytest.mark.parametrize("angle,seed", [(20.0, 1), (28.3, 2), (40.0, 3)])
def test_photo_angle_with_noise_and_clutter(angle, seed):
    img = pile_image(angle, noise=0.05, clutter=8, seed=seed)
    res = photo_angle(img)
    assert res.angle_deg == pytest.approx(angle, abs=0.5)
    for f in res.flanks:
        assert f.angle_deg == pytest.approx(angle, abs=0.7)


def test_photo_angle_light_pile_and_unequal_flanks(tmp_path):
    from skimage import io

    img = pile_image(32.0, right_angle_deg=24.0, dark_pile=False, seed=4)
    path = tmp_path / "pile.png"
    io.imsave(path, (img * 255).astype(np.uint8), check_contrast=False)
    res = photo_angle(str(path))
    assert res.polarity == "light"
    left, right = (f.angle_deg for f in res.flanks)
    assert left == pytest.approx(32.0, abs=0.7)
    assert right == pytest.approx(24.0, abs=0.7)


def test_photo_cli_json_and_annotation(tmp_path, capsys):
    import json

    from skimage import io

    from demcal.cli.photo import main

    path = tmp_path / "pile.png"
    io.imsave(path, (pile_image(28.3, seed=7) * 255).astype(np.uint8), check_contrast=False)
    out = tmp_path / "ann.png"
    assert main(["angle", str(path), "--json", "--out", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["angle_deg"] == pytest.approx(28.3, abs=0.5)
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_photo_of_nothing_is_an_input_error():
    with pytest.raises(InputError):
        photo_angle(np.full((50, 50), 0.5))
    with pytest.raises(InputError, match="grain_px"):
        photo_angle(pile_image(28.0), grain_px=0.0)
