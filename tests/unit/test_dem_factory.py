"""Particle factory: schedule, regions, orientations, and no overlaps ever."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from demcal.dem import walls
from demcal.dem.factory import (
    BoxRegion,
    CylinderRegion,
    DiscRegion,
    Factory,
    random_quaternions,
)
from demcal.errors import InputError


def _grain():
    c = np.zeros((7, 3))
    c[:, 0] = np.linspace(-2.12e-3, 2.12e-3, 7)
    r = np.array([0.9, 1.15, 1.35, 1.4, 1.35, 1.15, 0.9]) * 1e-3
    return c, r


def _world_spheres(bodies, templates):
    pos, rad = [], []
    for tid, p, q, _ in bodies:
        c, r = templates[tid]
        w, x, y, z = q
        rot = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
        pos.append(p + c @ rot.T)
        rad.append(r)
    return np.concatenate(pos), np.concatenate(rad)


def _assert_no_overlap(pos, rad, groups=None):
    d = np.sqrt(((pos[:, None] - pos[None]) ** 2).sum(-1))
    lim = rad[:, None] + rad[None]
    bad = d < lim - 1e-12
    if groups is not None:
        bad &= groups[:, None] != groups[None]
    np.fill_diagonal(bad, False)
    assert not bad.any()


def test_schedule():
    f = Factory(BoxRegion((0, 0, 0), (1, 1, 1)), rate=1000, total=600, templates=[0], start=0.1)
    assert f.due(0.0) == 0
    assert f.due(0.1) == 0
    assert f.due(0.15) == 50
    assert f.due(10.0) == 600


def test_quaternions_uniform_on_so3():
    """Uniform rotations: the rotated z axis is uniform on the sphere (mean 0, <z^2> = 1/3)."""
    q = random_quaternions(np.random.default_rng(0), 200_000)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    w, x, y, z = q.T
    zz = 1 - 2 * (x * x + y * y)  # z component of R e_z
    assert abs(zz.mean()) < 0.01 and abs((zz**2).mean() - 1 / 3) < 0.01
    assert abs(np.abs(w).mean() - 4 / (3 * math.pi)) < 0.005  # uniform on S^3


def test_fills_funnel_top_without_overlaps():
    tmpl = [_grain()]
    region = CylinderRegion((0, 0, 0.145), (0, 0, 1), radius=0.035, length=0.008)
    funnel = walls.Cone((0, 0, 0.1), (0, 0, 1), 0.01, 0.04, 0.1, side="inside")
    wa = walls.compile_walls([funnel], [0])
    f = Factory(region, rate=1000, total=600, templates=[0], velocity=(0, 0, -1), seed=1)
    got = f.propose(40, None, np.zeros((0, 3)), np.zeros(0), wa, tmpl)
    assert len(got) == 40
    pos, rad = _world_spheres(got, tmpl)
    groups = np.repeat(np.arange(len(got)), 7)
    _assert_no_overlap(pos, rad, groups)
    # clear of the cone wall
    from demcal.dem import _geometry as geo

    for p, r in zip(pos, rad, strict=True):
        loc = geo.to_local(wa.group_origin[0], wa.group_quat[0], *p)
        assert geo.closest_point(4, wa.wall_geom[0], *loc)[6] >= r
    assert all(np.array_equal(b[3], [0, 0, -1]) for b in got)
    # a second batch avoids the first
    more = f.propose(40, None, pos, rad, wa, tmpl)
    pos2, rad2 = _world_spheres(more, tmpl)
    allp = np.vstack([pos, pos2])
    allr = np.concatenate([rad, rad2])
    _assert_no_overlap(allp, allr, np.repeat(np.arange(len(got) + len(more)), 7))


def test_full_region_falls_behind_not_overlaps():
    """A box that holds only a few spheres: fewer bodies, never an overlap."""
    tmpl = [(np.zeros((1, 3)), np.array([0.01]))]
    f = Factory(
        BoxRegion((0, 0, 0), (0.06, 0.06, 0.02)), 1e4, 100, templates=[0], seed=3, max_tries=30
    )
    got = f.propose(100, None, None, None, None, tmpl)
    assert 1 <= len(got) < 20
    pos, rad = _world_spheres(got, tmpl)
    _assert_no_overlap(pos, rad)
    assert f.n_rejected > 0


def test_existing_spheres_and_floor_avoided():
    tmpl = [(np.zeros((1, 3)), np.array([0.002]))]
    rng = np.random.default_rng(0)
    existing = rng.uniform([0, 0, 0.002], [0.05, 0.05, 0.02], (300, 3))
    er = np.full(300, 0.002)
    floor = walls.compile_walls([walls.Plane((0, 0, 0.003), (0, 0, 1))], [0])
    f = Factory(BoxRegion((0, 0, 0), (0.05, 0.05, 0.02)), 1e4, 50, templates=[0], seed=5)
    got = f.propose(50, np.random.default_rng(9), existing, er, floor, tmpl)
    pos, rad = _world_spheres(got, tmpl)
    d = np.sqrt(((pos[:, None] - existing[None]) ** 2).sum(-1))
    assert np.all(d >= 0.004 - 1e-12)
    assert np.all(pos[:, 2] >= 0.003 + 0.002 - 1e-12)


def test_sampler_draws_template_ids_of_a_size_distribution():
    """A sampler returns template ids: one template per size class, drawn with the class
    weights. Seeded proposals repeat; a real simulation inserts both sizes; a sampler
    that returns anything but an id (once documented: a body-frame spec) is refused."""
    sizes = [(np.zeros((1, 3)), np.array([r])) for r in (1e-3, 2e-3)]

    def sampler(rng):
        return int(rng.choice(2, p=[0.7, 0.3]))

    region = DiscRegion((0, 0, 1.0), (0, 0, 1), 0.05)
    f = Factory(region, 100, 10, sampler=sampler, random_orientation=False, seed=2)
    got = f.propose(10, templates=sizes)
    assert len(got) == 10 and {tid for tid, *_ in got} == {0, 1}
    for tid, p, q, _ in got:
        assert p[2] == pytest.approx(1.0)
        assert math.hypot(p[0], p[1]) <= 0.05 - sizes[tid][1][0] + 1e-12
        np.testing.assert_array_equal(q, [1, 0, 0, 0])
    again = Factory(region, 100, 10, sampler=sampler, random_orientation=False, seed=2)
    np.testing.assert_array_equal(got[3][1], again.propose(10, templates=sizes)[3][1])

    from demcal.dem import Material, ModelBuilder, Simulation

    b = ModelBuilder(gravity=(0, 0, 0))
    b.add_material(Material("wheat", 1e7, 0.29, 1350))
    ids = [b.add_sphere_template(r, "wheat") for r in (1e-3, 2e-3)]
    b.add_factory(Factory(BoxRegion((-0.02, -0.02, 0), (0.02, 0.02, 0.02)), 1000, 20,
                          sampler=lambda rng: ids[int(rng.integers(2))], seed=1))
    sim = Simulation(b.finalize(), threads=1)
    sim.run(0.035)  # inserted at t = 0, 0.01, 0.02, 0.03 (20 due by 0.02)
    assert sim.state.n_bodies == 20
    assert set(np.unique(sim.state.sphere_radius)) == {1e-3, 2e-3}

    spec = Factory(region, 100, 10, sampler=lambda rng: sizes[0])
    with pytest.raises(InputError, match="template id"):
        spec.propose(1, templates=sizes)


def test_insert_glue_with_a_fake_sim():
    tmpl_c, tmpl_r = _grain()
    added = []

    class Sim:
        t = 0.05
        model = SimpleNamespace(template_centres=[tmpl_c], template_radii=[tmpl_r], walls=None)
        state = SimpleNamespace(sphere_pos=np.zeros((0, 3)), sphere_radius=np.zeros(0))

        def add_bodies(self, ids, pos, quats, vel, omega):
            added.append((ids, pos, quats, vel, omega))

    f = Factory(BoxRegion((-0.05, -0.05, 0.1), (0.05, 0.05, 0.12)), 1000, 600, templates=[0])
    sim = Sim()
    assert f.insert(sim) == 50
    ids, pos, quats, vel, omega = added[0]
    assert ids.shape == (50,) and pos.shape == (50, 3) and quats.shape == (50, 4)
    assert f.insert(sim) == 0  # nothing more due at the same time
    sim.t = 0.06
    assert f.insert(sim) == 10 and f.n_inserted == 60


@pytest.mark.parametrize(
    "kwargs,field",
    [
        (dict(rate=0), "rate"),
        (dict(total=-1), "total"),
        (dict(total=2.5), "total"),
        (dict(templates=None), "templates"),
        (dict(templates=[]), "templates"),
        (dict(velocity=(0, 0)), "velocity"),
    ],
)
def test_bad_input(kwargs, field):
    args = dict(region=BoxRegion((0, 0, 0), (1, 1, 1)), rate=10, total=5, templates=[0])
    args.update(kwargs)
    with pytest.raises(InputError) as err:
        Factory(**args)
    assert err.value.field == field
    with pytest.raises(InputError, match="region.radius"):
        CylinderRegion((0, 0, 0), (0, 0, 1), 0.0, 1.0)
    with pytest.raises(InputError, match="region.hi"):
        BoxRegion((0, 0, 0), (1, 0, 1))
