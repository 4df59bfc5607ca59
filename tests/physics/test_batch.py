"""The batched backend (``demcal.dem.batch``) against the CPU engine, replica by replica.

The batch runs the CPU engine's own contact helpers, laws, history carry and integrator
over flat arrays of many replicas, with full neighbour lists (each pair visited from
both sides) and per-sphere sums: the same physics with the additions in another order.
So a replica must follow its own CPU run to rounding (1e-12 relative where nothing is
chaotic: one contact, a clump on a plate), and a dense bed must stay within the growth
of a last-bit difference (``tests/regression/engine_cases.py``: about 1e3 per 0.02 s).
Each replica has its own pair values, walls and stop time; those are what a batch must
not mix up. The backend here is ``"cpu"``: the phases compiled for the CPU, run
serially; the GPU compiles the same phases (``_cuda.py``; built to PTX in
``test_batch_cuda.py`` where NVVM is installed).
"""

import numpy as np
import pytest

from demcal.dem import Material, ModelBuilder, Simulation, walls
from demcal.dem.batch import Gateway, run_batched
from demcal.dem.batch import pack as P
from demcal.dem.reference import GRAIN_CENTRES, GRAIN_RADII

DT = 2e-6


def _model(e=0.5, mu=0.5, mu_r=0.05, e_w=0.4, mu_w=0.4, mu_r_w=0.08, tilt=0.0, bodies=(),
           mesh=False, cylinder=False, plate_motion=None, rolling="standard",
           gravity=(0, 0, -9.81)):
    b = ModelBuilder(gravity=gravity, rolling_model=rolling,
                     domain=((-0.1, -0.1, -0.05), (0.1, 0.1, 0.2)))
    b.add_material(Material("wheat", 1e7, 0.29, 1350))
    b.add_material(Material("steel", 7.9e10, 0.3, 7865))
    b.set_pair("wheat", "wheat", restitution=e, static_friction=mu, rolling_friction=mu_r)
    b.set_pair("wheat", "steel", restitution=e_w, static_friction=mu_w, rolling_friction=mu_r_w)
    grain = b.add_template(GRAIN_CENTRES, GRAIN_RADII, "wheat")
    ball = b.add_sphere_template(1.2e-3, "wheat")
    n = (np.sin(tilt), 0.0, np.cos(tilt))
    b.add_wall(walls.RectPlate((0, 0, 0), n, (np.cos(tilt), 0, -np.sin(tilt)), (0.03, 0.03),
                               side="front", motion=plate_motion), material="steel")
    if cylinder:
        b.add_wall(walls.Cylinder((0, 0, 0.02), (0, 0, 1), 0.018, 0.04), material="steel")
    if mesh:
        v = np.array([[0.004, -0.01, 0.0], [0.012, -0.01, 0.0], [0.012, -0.01, 0.004],
                      [0.004, 0.01, 0.0], [0.012, 0.01, 0.0], [0.012, 0.01, 0.004]])
        b.add_wall(walls.Mesh(v, np.array([[0, 1, 2], [3, 5, 4], [0, 2, 5], [0, 5, 3]])),
                   material="steel")
    for kind, pos, quat, vel, omega in bodies:
        b.add_body(grain if kind == "grain" else ball, pos, quat=quat, velocity=vel, omega=omega)
    return b.finalize()


def _sim(model):
    return Simulation(model, dt=DT, threads=1)


def _pair(a, b, what):
    x, y = getattr(a.state, what), getattr(b.state, what)
    scale = max(float(np.abs(y).max()), 1e-300)
    return float(np.abs(x - y).max()) / scale


def _both(models, t_ends, gateway=None, record=None):
    """Each model on the CPU engine, and all of them as one batch (``record``: their
    diagnostics every this many steps)."""
    def sim(m):
        s = _sim(m)
        if record:
            s.record_diagnostics(record)
        return s

    ref = [sim(m) for m in models]
    for s, t in zip(ref, t_ends, strict=True):
        s.run(t)
    bat = [sim(m) for m in models]
    out = run_batched([lambda s=s, t=t: s.run(t) for s, t in zip(bat, t_ends, strict=True)],
                      gateway=gateway)
    for o in out:
        if isinstance(o, BaseException):
            raise o
    return ref, bat


def _bed_bodies(n_grains=24, n_balls=8, seed=3):
    rng = np.random.default_rng(seed)
    out = []
    k = 0
    for i in range(4):
        for j in range(4):
            for m in range(2):
                p = (-0.011 + 7.3e-3 * i, -0.0075 + 5e-3 * j, 8e-3 + 3.2e-3 * m)
                v = tuple(rng.normal(0, 0.05, 3) + (0, 0, -0.6))
                w = tuple(rng.normal(0, 20, 3))
                if k < n_balls:
                    out.append(("ball", p, (1, 0, 0, 0), v, w))
                elif k < n_balls + n_grains:
                    q = tuple(rng.normal(0, 0.05, 4) + (1, 0, 0, 0))
                    out.append(("grain", p, q, v, w))
                k += 1
    return out


IMPACT = [("ball", (0, 0, 0.01), (1, 0, 0, 0), (0.4, 0.05, 0), (0, 0, 0)),
          ("ball", (0.0045, 0.0007, 0.0104), (1, 0, 0, 0), (-0.3, 0, -0.02), (0, 30, 0))]


def test_one_contact_agrees_with_the_cpu_engine_to_rounding():
    """Two spheres in an oblique impact with spin (normal, tangential and rolling parts
    of the law, the contact opening again), in two replicas with their own pair values:
    each replica's states equal its CPU run to 1e-12 relative."""
    models = [_model(e=0.5, mu=0.5, bodies=IMPACT), _model(e=0.2, mu=0.3, mu_r=0.1,
                                                           bodies=IMPACT)]
    ref, bat = _both(models, [0.02, 0.02])
    for r, b in zip(ref, bat, strict=True):
        assert b.step_count == r.step_count
        for what in ("body_pos", "body_vel", "body_angmom", "body_principal_to_world"):
            assert _pair(b, r, what) < 1e-12, what
    # the two replicas' pair values reached their own contact: different rebounds
    assert np.abs(bat[0].state.body_vel - bat[1].state.body_vel).max() > 1e-3


def test_a_grain_on_a_tilted_plate_agrees_with_the_cpu_engine():
    """A 7-sphere grain dropped on a plate tilted by 0.3 rad (several sphere-wall
    contacts at once, sliding and rolling resistance against a wall), two replicas with
    different wall friction: 1e-12 relative, and the wall impulse too."""
    grain = [("grain", (0, 0, 0.004), (1, 0, 0, 0), (0, 0, 0), (0, 0, 0))]
    models = [_model(tilt=0.3, mu_w=0.2, bodies=grain), _model(tilt=0.3, mu_w=0.6, bodies=grain)]
    ref, bat = _both(models, [0.06, 0.06])
    for r, b in zip(ref, bat, strict=True):
        for what in ("body_pos", "body_vel", "body_angmom"):
            assert _pair(b, r, what) < 1e-12, what
        imp_r, imp_b = r.wall_impulse, b.wall_impulse
        assert np.abs(imp_b - imp_r).max() < 1e-12 * np.abs(imp_r).max()
        assert np.abs(imp_r).max() > 0
    # tan(0.3) = 0.31: the grain slides at mu 0.2 and stops at mu 0.6 (down the slope: +x)
    assert bat[0].state.body_pos[0, 0] > bat[1].state.body_pos[0, 0] + 1e-4


@pytest.fixture(scope="module")
def bed_runs():
    """A small bed (24 grains, 8 balls) falling on a tilting plate in a cylinder with a
    mesh wedge, two replicas with different pair values and stop times."""
    motion = walls.Motion.tilt(axis=(0, 1, 0), rate=0.5, max_angle=0.02, pivot=(0, 0, 0),
                               start=0.004)
    kw = dict(bodies=_bed_bodies(), mesh=True, cylinder=True, plate_motion=motion)
    models = [_model(**kw), _model(e=0.3, mu=0.7, mu_r=0.02, e_w=0.6, **kw)]
    gw = Gateway("cpu")
    ref, bat = _both(models, [0.03, 0.022], gateway=gw, record=500)
    return ref, bat, gw


def test_a_bed_follows_the_cpu_engine_within_rounding_growth(bed_runs):
    ref, bat, gw = bed_runs
    for r, b in zip(ref, bat, strict=True):
        assert b.step_count == r.step_count
        assert b.t == pytest.approx(r.t, abs=1e-15)
        assert np.abs(b.state.body_pos - r.state.body_pos).max() < 1e-10
        assert np.abs(b.state.body_vel - r.state.body_vel).max() < 1e-7
        # the contacts every 500 steps: the same, and there were some of each kind
        counts = [[(h["coordination"], h["wall_contacts"]) for h in s.history] for s in (r, b)]
        assert counts[0] == counts[1]
        assert max(c for c, _ in counts[0]) > 0.2 and max(w for _, w in counts[0]) > 3
        assert np.abs(b.wall_impulse - r.wall_impulse).max() < 1e-9 * np.abs(r.wall_impulse).max()
    # one replica stopped earlier and was masked while the other went on
    assert bat[1].step_count < bat[0].step_count
    assert gw.max_width == 2


def test_the_plate_moved_in_each_replica(bed_runs):
    ref, bat, _ = bed_runs
    for r, b in zip(ref, bat, strict=True):
        assert np.array_equal(b.state.walls.group_quat, r.state.walls.group_quat) or np.allclose(
            b.state.walls.group_quat, r.state.walls.group_quat, rtol=0, atol=1e-15)
    assert not np.allclose(bat[0].state.walls.group_quat[0], (1, 0, 0, 0))


def test_growing_the_slot_regions_changes_nothing(monkeypatch):
    """Regions of one slot per sphere overflow at the first build: the replicas stop,
    their regions grow, they go on from that step; the result equals the run that never
    overflowed bit for bit (the slots are sorted by partner and slots without contact
    add nothing)."""
    models = [_model(bodies=_bed_bodies(8, 4)), _model(mu=0.2, bodies=_bed_bodies(8, 4))]
    ok = [_sim(m) for m in models]
    run_batched([lambda s=s: s.run(0.015) for s in ok])
    monkeypatch.setattr(P, "SLOTS_PER_SPHERE", 0)
    monkeypatch.setattr(P, "WALL_SLOTS_PER_SPHERE", 0)
    monkeypatch.setattr(P, "MIN_SLOTS", 1)
    monkeypatch.setattr(P, "MIN_WALL_SLOTS", 1)
    tight = [_sim(m) for m in models]
    gw = Gateway("cpu")
    run_batched([lambda s=s: s.run(0.015) for s in tight], gateway=gw)
    assert gw.launches >= 3  # at least one regrowth per list kind
    assert all(s._batch_cap > 1 and s._batch_wcap > 1 for s in tight)
    for a, b in zip(ok, tight, strict=True):
        assert np.array_equal(a.state.body_pos, b.state.body_pos)
        assert np.array_equal(a.state.body_angmom, b.state.body_angmom)


def test_bodies_inserted_between_chunks_keep_everyone_s_history():
    """A ball added every 2 ms (a Python operation between chunks: the state grows and
    the lists are remapped, as with the funnel's factory) in two replicas: each follows
    its CPU run, contacts that were open before an insertion keep their spring."""
    def model():
        return _model(bodies=_bed_bodies(6, 2))

    def attach(sim):
        rng = np.random.default_rng(5)

        def drop(s):
            s.add_bodies([1], [(rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), 0.012)])
        sim.attach(drop, every=0.002)
        return sim

    ref = [attach(_sim(model())) for _ in range(2)]
    for s in ref:
        s.run(0.01)
    bat = [attach(_sim(model())) for _ in range(2)]
    run_batched([lambda s=s: s.run(0.01) for s in bat])
    for r, b in zip(ref, bat, strict=True):
        assert b.state.n_bodies == r.state.n_bodies == 13
        assert np.abs(b.state.body_pos - r.state.body_pos).max() < 1e-10
        assert b.diagnostics()["coordination"] == r.diagnostics()["coordination"]


def test_a_failing_replica_fails_alone():
    """A replica that errors (two balls placed 1 mm apart: an overlap beyond the limit)
    raises in its own task, as on the CPU engine; the other replica finishes as there."""
    from demcal.dem.errors import SimulationError

    good = _model(bodies=IMPACT)
    bad_m = _model(bodies=[IMPACT[0], ("ball", (0.001, 0, 0.01), (1, 0, 0, 0), (0, 0, 0),
                                       (0, 0, 0))])
    ref = _sim(good)
    ref.run(0.01)
    with pytest.raises(SimulationError, match="overlap"):
        _sim(bad_m).run(0.01)
    ok, bad = _sim(good), _sim(bad_m)
    out = run_batched([lambda: ok.run(0.01), lambda: bad.run(0.01)])
    assert not isinstance(out[0], BaseException)
    assert _pair(ok, ref, "body_pos") < 1e-12
    assert isinstance(out[1], SimulationError) and "overlap" in str(out[1])


def test_replicas_that_cannot_share_a_launch_are_run_apart():
    """Replicas under different gravity (or laws, domains) cannot share one launch: the
    gateway runs one batch per kind of replica, and each still matches its CPU run.
    Different time steps can (each replica advances by its own)."""
    a = _sim(_model(bodies=IMPACT))
    b = _sim(_model(bodies=IMPACT, gravity=(0, 0, -1.62)))
    c = Simulation(_model(bodies=IMPACT), dt=0.5 * DT, threads=1)
    refs = [_sim(_model(bodies=IMPACT)), _sim(_model(bodies=IMPACT, gravity=(0, 0, -1.62))),
            Simulation(_model(bodies=IMPACT), dt=0.5 * DT, threads=1)]
    for s in refs:
        s.run(0.005)
    gw = Gateway("cpu")
    run_batched([lambda: a.run(0.005), lambda: b.run(0.005), lambda: c.run(0.005)], gateway=gw)
    assert P.batch_key(a) != P.batch_key(b) and P.batch_key(a) == P.batch_key(c)
    assert gw.max_width == 2
    for s, r in zip((a, b, c), refs, strict=True):
        assert s.step_count == r.step_count
        assert _pair(s, r, "body_pos") < 1e-12


def test_unknown_backend_is_named():
    from demcal.errors import InputError

    with pytest.raises(InputError, match="backend"):
        Gateway("opencl")


def test_a_replica_does_not_depend_on_its_companions():
    """A replica's trajectory is the same bit for bit whether it runs alone or beside
    others with their own time step, sizes and pair values (nothing of one replica
    reaches another; the time step is each replica's own)."""
    def alone():
        s = _sim(_model(bodies=IMPACT))
        run_batched([lambda: s.run(0.006)])
        return s

    a = alone()
    s = _sim(_model(bodies=IMPACT))
    other = Simulation(_model(e=0.2, mu=0.9, bodies=_bed_bodies(6, 2)), dt=0.7 * DT, threads=1)
    gw = Gateway("cpu")
    run_batched([lambda: s.run(0.006), lambda: other.run(0.004)], gateway=gw)
    assert gw.max_width == 2
    for what in ("body_pos", "body_vel", "body_angmom", "body_principal_to_world"):
        assert np.array_equal(getattr(a.state, what), getattr(s.state, what)), what
