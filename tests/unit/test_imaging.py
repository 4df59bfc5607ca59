"""Angle extraction: flank fitter on synthetic profiles, simulated cones, photographs."""

import numpy as np
import pytest

from demcal.errors import InputError
from demcal.imaging import fit_flank_angle, photo_angle, pile_angle
from demcal.imaging.synthetic import cone_pile, pile_image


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
@pytest.mark.parametrize("method", ["huber", "theilsen", "ransac", "lsq"])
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


def test_flank_fitter_input_errors():
    with pytest.raises(InputError):
        fit_flank_angle([0, 1], [1, 0])
    with pytest.raises(InputError):
        fit_flank_angle(np.arange(10), np.arange(10), toe=0.6, cap=0.5)
    with pytest.raises(InputError, match="valid"):
        fit_flank_angle(np.arange(10.0), -np.arange(10.0), method="magic")


@pytest.mark.parametrize("angle", [20.0, 28.3, 35.0])
def test_pile_angle_of_synthetic_cones(angle):
    pos, rad = cone_pile(angle, seed=int(angle))
    res = pile_angle(pos, rad)
    assert res.angle_deg == pytest.approx(angle, abs=0.5)
    assert res.sd_deg < 0.5
    assert res.silhouette_angle_deg == pytest.approx(angle, abs=0.7)
    assert len(res.flanks) == 8
    d = res.to_dict()
    assert set(d) >= {"angle_of_repose_deg", "angle_sd_deg", "silhouette_angle_deg"}


def test_pile_angle_on_a_tilted_offset_plate():
    angle = 30.0
    pos, rad = cone_pile(angle, centre=(0.02, -0.01), seed=5)
    tilt = np.radians(10.0)
    rot = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    shift = np.array([0.1, 0.2, 0.05])
    world = pos @ rot.T + shift
    res = pile_angle(world, rad, plate_point=shift, plate_normal=rot[:, 2])
    assert res.angle_deg == pytest.approx(angle, abs=0.5)


def test_pile_angle_sees_an_asymmetric_pile():
    # a pile steeper on one side: the slices spread, the SD says so
    pos, rad = cone_pile(30.0, seed=2)
    stretch = np.where(pos[:, 0] > 0, 1.6, 1.0)
    pos[:, 0] *= stretch
    res = pile_angle(pos, rad, axis=(0.0, 0.0))
    assert res.sd_deg > 2.0


def test_pile_angle_accepts_a_state_like_object():
    pos, rad = cone_pile(25.0, seed=1)

    class S:
        sphere_pos = pos
        sphere_radius = rad

    assert pile_angle(S()).angle_deg == pytest.approx(25.0, abs=0.5)


def test_draw_pile(tmp_path):
    from demcal.imaging import draw_pile

    res = pile_angle(*cone_pile(28.0))
    out = draw_pile(res, str(tmp_path / "p.png"))
    assert open(out, "rb").read(4) == b"\x89PNG"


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
