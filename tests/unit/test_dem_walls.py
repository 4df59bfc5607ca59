"""User-level walls, their compiled arrays and prescribed motion."""

import math

import numpy as np
import pytest

from demcal.dem import _geometry as geo
from demcal.dem import walls
from demcal.errors import InputError


def _world_closest(wa, k, p):
    g = wa.wall_group[k]
    o, q = wa.group_origin[g], wa.group_quat[g]
    loc = geo.to_local(o, q, *p)
    cx, cy, cz, nx, ny, nz, dist, f = geo.closest_point(wa.wall_kind[k], wa.wall_geom[k], *loc)
    return (
        np.array(geo.to_world(o, q, cx, cy, cz)),
        np.array(geo.rotate_to_world(q, nx, ny, nz)),
        dist,
    )


def test_compile_kinds_groups_materials():
    tri_v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    tri_f = np.array([[0, 1, 2], [1, 3, 2]])
    ws = [
        walls.Plane((0, 0, 0), (0, 0, 1), material="steel"),
        walls.RectPlate((0, 0, 1), (0, 0, 1), (1, 0, 0), (0.1, 0.2), material="steel"),
        walls.Disc((0, 0, 2), (0, 1, 0), 0.3, material="rubber"),
        walls.Cylinder((0, 0, 0), (0, 0, 1), 0.1, 0.4, material="steel"),
        walls.Cone((0, 0, 0.1), (0, 0, 1), 0.01, 0.04, 0.1, side="inside", material="steel"),
        walls.Mesh(tri_v, tri_f, material="rubber"),
    ]
    wa = walls.compile_walls(ws, {"steel": 1, "rubber": 2})
    assert wa.wall_kind.tolist() == [0, 1, 2, 3, 4, 5, 5]
    assert wa.wall_group.tolist() == [0, 1, 2, 3, 4, 5, 5]
    assert wa.wall_material.tolist() == [1, 1, 2, 1, 1, 2, 2]
    assert wa.wall_geom.shape == (7, 12) and wa.wall_geom.dtype == np.float64
    assert wa.wall_kind.dtype == np.int32 and wa.wall_group.dtype == np.int32
    assert wa.group_origin.shape == (6, 3) and wa.group_quat.shape == (6, 4)
    assert wa.group_wall_start.tolist() == [0, 1, 2, 3, 4, 5, 7]
    np.testing.assert_allclose(wa.wall_geom[4, :4], [0.01, 0.04, 0.05, -1.0])
    np.testing.assert_allclose(wa.wall_geom[3, :3], [0.1, 0.2, -1.0])  # inside by default
    # per-wall list and single int
    assert walls.compile_walls(ws, 3).wall_material.tolist() == [3] * 7
    with pytest.raises(InputError, match="material"):
        walls.compile_walls(ws, {"steel": 1})


def test_tilted_plane_world_distance():
    n = np.array([0.0, -math.sin(0.3), math.cos(0.3)])
    wa = walls.compile_walls([walls.Plane((0.1, 0.2, 0.3), n)], [0])
    p = np.array([0.5, -0.4, 0.9])
    c, nn, dist = _world_closest(wa, 0, p)
    assert dist == pytest.approx((p - [0.1, 0.2, 0.3]) @ n, rel=1e-12)
    np.testing.assert_allclose(nn, n, atol=1e-12)
    np.testing.assert_allclose(c + dist * nn, p, atol=1e-12)


def test_rect_plate_u_axis_orientation():
    plate = walls.RectPlate((0, 0, 0), (0, 0, 1), (0, 1, 0), (0.5, 0.1))
    wa = walls.compile_walls([plate])
    # 0.3 along u = y is inside the plate; 0.3 along x is beyond the 0.1 half width
    assert _world_closest(wa, 0, np.array([0, 0.3, 0.2]))[2] == pytest.approx(0.2)
    assert _world_closest(wa, 0, np.array([0.3, 0.0, 0.0]))[2] == pytest.approx(0.2)


def test_funnel_cone_world_pose():
    """Funnel axis along x: radius 10 mm at x=-50 mm, 40 mm at x=+50 mm."""
    cone = walls.Cone((0, 0, 0), (1, 0, 0), 0.01, 0.04, 0.1, side="inside")
    wa = walls.compile_walls([cone])
    c, n, dist = _world_closest(wa, 0, np.array([0.0, 0.0, 0.02]))  # wall radius 25 mm here
    assert dist == pytest.approx(0.005 * math.cos(math.atan(0.3)), rel=1e-12)
    assert n[2] < 0 and n[0] > 0


@pytest.mark.parametrize(
    "make,field",
    [
        (lambda: walls.Disc((0, 0, 0), (0, 0, 1), 0.0), "radius"),
        (lambda: walls.Disc((0, 0, 0), (0, 0, 0), 1.0), "normal"),
        (lambda: walls.Plane((0, 0), (0, 0, 1)), "point"),
        (lambda: walls.RectPlate((0, 0, 0), (0, 0, 1), (0, 0, 2), (1, 1)), "u_axis"),
        (lambda: walls.RectPlate((0, 0, 0), (0, 0, 1), (1, 0, 0), (1, -1)), "half_extents"),
        (lambda: walls.Cylinder((0, 0, 0), (0, 0, 1), -0.1, 1.0), "radius"),
        (lambda: walls.Cylinder((0, 0, 0), (0, 0, 1), 0.1, 0.0), "length"),
        (lambda: walls.Cone((0, 0, 0), (0, 0, 1), 0.0, 0.0, 1.0), "radius_top"),
        (lambda: walls.Cone((0, 0, 0), (0, 0, 1), 0.1, 0.2, 1.0, side="up"), "side"),
        (lambda: walls.Mesh(np.zeros((3, 3)), [[0, 1, 5]]), "faces"),
        (lambda: walls.Mesh(np.zeros((3, 3)), [[0, 1, 2]]), "faces"),
        (lambda: walls.Motion(start=1.0, stop=0.5), "motion.stop"),
        (lambda: walls.Motion.tilt((0, 1, 0), rate=0.0, max_angle=1.0), "motion.rate"),
        (lambda: walls.Plane((0, 0, 0), (0, 0, 1), motion=(1, 0, 0)), "motion"),
    ],
)
def test_bad_input_names_field(make, field):
    with pytest.raises(InputError) as err:
        make()
    assert err.value.field == field


def test_translation_with_start_stop():
    m = walls.Motion.translation((0.1, 0.0, -0.2), start=0.01, stop=0.03)
    wa = walls.compile_walls([walls.Disc((0, 0, 1), (0, 0, 1), 0.1, motion=m)])
    dt = 1e-4
    for k in range(500):
        wa.advance(k * dt, dt)
    # moved for 0.02 s (200 steps)
    np.testing.assert_allclose(wa.group_origin[0], [0.002, 0.0, 1 - 0.004], atol=1e-12)
    assert np.all(wa.group_vel[0] == 0.0)  # inactive after stop


def test_rotation_about_pivot_and_point_velocity():
    w = 2.0
    m = walls.Motion.rotation((0, 0, 1), w, pivot=(1.0, 0.0, 0.0))
    wa = walls.compile_walls([walls.Plane((0, 0, 0), (1, 0, 0), motion=m)])
    dt = 1e-3
    n_steps = 500  # 1 rad
    for k in range(n_steps):
        wa.advance(k * dt, dt)
    ang = w * dt * n_steps
    np.testing.assert_allclose(
        wa.group_origin[0], [1 - math.cos(ang), -math.sin(ang), 0], atol=1e-12
    )
    n_now = geo.rotate_to_world(wa.group_quat[0], 0.0, 0.0, 1.0)
    np.testing.assert_allclose(n_now, [math.cos(ang), math.sin(ang), 0.0], atol=1e-12)
    v = walls.wall_point_velocity(0, 1.0, 1.0, 0.0, wa.group_vel, wa.group_pivot, wa.group_omega)
    np.testing.assert_allclose(v, [-w, 0.0, 0.0], atol=1e-12)


def test_tilt_ramp_stops_at_max_angle():
    """Slip test: tilt at 0.1 rad/s up to 0.6 rad; the normal ends at exactly 0.6 rad."""
    m = walls.Motion.tilt(axis=(0, 1, 0), rate=0.1, max_angle=0.6, pivot=(0, 0, 0))
    plate = walls.RectPlate((0.05, 0, 0), (0, 0, 1), (1, 0, 0), (0.1, 0.05), motion=m)
    wa = walls.compile_walls([plate])
    dt = 7e-3  # not a divisor of 6 s: the last step is shortened
    t = 0.0
    while t < 8.0:
        wa.advance(t, dt)
        t += dt
    n = geo.rotate_to_world(wa.group_quat[0], 0.0, 0.0, 1.0)
    assert math.acos(n[2]) == pytest.approx(0.6, abs=1e-12)
    assert wa.group_angle[0] == pytest.approx(0.6, abs=1e-12)
    assert np.all(wa.group_omega[0] == 0.0)
    np.testing.assert_allclose(
        wa.group_origin[0], [0.05 * math.cos(0.6), 0, -0.05 * math.sin(0.6)], atol=1e-12
    )


def test_triangles_and_bounds(tmp_path):
    cone = walls.Cone((0, 0, 0.1), (0, 0, 1), 0.01, 0.04, 0.1)
    v, f = cone.to_triangles(32)
    assert v.shape == (64, 3) and f.shape == (64, 3)
    assert v[:, 2].min() == pytest.approx(0.05) and v[:, 2].max() == pytest.approx(0.15)
    lo, hi = cone.bounds()
    np.testing.assert_allclose(lo, [-0.04, -0.04, 0.05], atol=1e-12)
    for w in (
        walls.Plane((0, 0, 0), (0, 0, 1)),
        walls.RectPlate((0, 0, 0), (0, 0, 1), (1, 0, 0), (1, 2)),
        walls.Disc((0, 0, 0), (0, 0, 1), 1),
        walls.Cylinder((0, 0, 0), (0, 0, 1), 1, 2),
    ):
        v, f = w.to_triangles()
        assert v.ndim == 2 and f.max() < len(v)
    # STL round trip through trimesh; mm file scaled to metres
    mesh = walls.to_mesh(cone, 24)
    path = tmp_path / "cone.stl"
    walls.Mesh(mesh.vertices * 1e3, mesh.faces).save_stl(path)
    back = walls.Mesh.from_stl(path, scale=1e-3)
    assert len(back.faces) == 48
    np.testing.assert_allclose(back.vertices.min(0), mesh.vertices.min(0), atol=1e-6)
    wa = walls.compile_walls([walls.Plane((0, 0, 0), (0, 0, 1)), back])
    box = walls.wall_aabb(wa)
    assert box.shape == (49, 2, 3) and np.isinf(box[0]).all()
    assert box[1:, 0, 2].min() == pytest.approx(0.05, abs=1e-6)
    with pytest.raises(InputError, match="path"):
        walls.Mesh.from_stl(tmp_path / "missing.stl")


def test_entries_of_wall_material_pairs():
    entries = [(walls.Plane((0, 0, 0), (0, 0, 1)), 2), (walls.Disc((0, 0, 1), (0, 0, 1), 0.1), 5)]
    cw = walls.compile_walls(entries)
    assert isinstance(cw, walls.WallArrays)
    assert cw.wall_material.tolist() == [2, 5] and cw.wall_kind.tolist() == [0, 2]
    assert cw.n_walls == 2 and cw.n_groups == 2


def test_plane_bounds_are_infinite():
    lo, hi = walls.Plane((0, 0, 0), (0, 0, 1)).bounds()
    assert np.all(np.isneginf(lo)) and np.all(np.isposinf(hi))
