"""Sliding onset on a tilted plane and the rolling stop distance (standard model)."""

import math

import numpy as np
import pytest
from _helpers import Simulation, builder, walls

R = 1e-3
G = 9.81


def _flat_body_on_slope(theta_deg, mu, model="standard"):
    """A flat 2x2 clump (cannot roll) on a plane, gravity tilted by theta about y."""
    th = math.radians(theta_deg)
    b = builder(model, e=0.3, mu=mu, mu_r=0.1, gravity=(G * math.sin(th), 0, -G * math.cos(th)))
    b.add_wall(walls.Plane((0, 0, 0), (0, 0, 1)), material="steel")
    t = b.add_template([[R, R, 0], [-R, R, 0], [R, -R, 0], [-R, -R, 0]], [R] * 4, "wheat")
    b.add_body(t, (0, 0, R))
    return Simulation(b.finalize())


@pytest.mark.parametrize("model", ["standard", "rvd", "epsd"])
def test_sliding_onset_at_atan_mu(model):
    """Static friction mu_s = 0.5: onset at theta_c = atan(0.5) = 26.57 deg. At
    theta_c - 1.5 deg the body stays (< 2 um in 0.1 s, the tangential spring's elastic
    offset); at theta_c + 1.5 deg it slides with a = g (sin theta - mu cos theta)
    (within 3 %)."""
    mu = 0.5
    tc = math.degrees(math.atan(mu))
    sim = _flat_body_on_slope(tc - 1.5, mu, model)
    sim.run(0.02)
    x0 = sim.state.body_pos[0, 0]
    sim.run(0.12)
    assert abs(sim.state.body_pos[0, 0] - x0) < 2e-6
    th = tc + 1.5
    sim = _flat_body_on_slope(th, mu, model)
    sim.run(0.02)
    v0, t0 = sim.state.body_vel[0, 0], sim.t
    sim.run(0.12)
    a = (sim.state.body_vel[0, 0] - v0) / (sim.t - t0)
    a_th = G * (math.sin(math.radians(th)) - mu * math.cos(math.radians(th)))
    assert a == pytest.approx(a_th, rel=0.03)


def test_rolling_stop_distance_standard_model():
    """A sphere released on a ramp (theta = 10 deg) rolls down S = 20 mm, then along a
    flat plate, and stops after L where mu_r = S sin(theta) / (S cos(theta) + L)
    (energy balance, the lab's rolling test), i.e. L = S (sin theta / mu_r - cos theta)
    = 15.0 mm for mu_r = 0.1; within 8 % (the corner at the ramp foot removes the
    normal velocity, about sin^2(theta) = 3 % of the kinetic energy)."""
    theta = math.radians(10.0)
    mu_r, S = 0.1, 0.02
    b = builder("standard", e=0.3, mu=0.9, mu_r=mu_r, gravity=(0, 0, -G))
    b.add_wall(walls.Plane((0, 0, 0), (0, 0, 1)), material="steel")  # the flat plate
    # ramp through the origin line x = 0, rising toward -x
    b.add_wall(walls.Plane((0, 0, 0), (math.sin(theta), 0, math.cos(theta))), material="steel")
    t = b.add_sphere_template(R, "wheat")
    # contact point S up the ramp from the foot; centre R along the ramp normal
    foot_to_contact = np.array([-S * math.cos(theta), 0, S * math.sin(theta)])
    centre = foot_to_contact + R * np.array([math.sin(theta), 0, math.cos(theta)])
    b.add_body(t, centre)
    sim = Simulation(b.finalize())
    sim.run(1.5, stop_when=lambda s: s.t > 0.05 and np.linalg.norm(s.state.body_vel[0]) < 1e-5)
    assert np.linalg.norm(sim.state.body_vel[0]) < 1e-4
    L = sim.state.body_pos[0, 0]  # contact point on the flat is below the centre
    L_th = S * (math.sin(theta) / mu_r - math.cos(theta))
    assert L == pytest.approx(L_th, rel=0.08)


@pytest.mark.parametrize("model", ["standard", "rvd", "epsd"])
def test_no_creep_on_incline_below_rolling_threshold(model):
    """A body at rest on a plane inclined at tan(theta) = 0.05 with mu_r = 0.1 and
    mu_s = 0.5 must stay at rest. Theory: gravity's rolling moment about the contact,
    m g sin(theta) R, is below the rolling resistance capacity mu_r F_n R = mu_r m g
    cos(theta) R whenever tan(theta) < mu_r, and sliding needs tan(theta) > mu_s; so
    neither rolling nor sliding starts (a Coulomb-like stick of the rolling resistance).
    Checked for a 1 mm sphere and the 7-sphere grain with its long axis across the
    slope (so that it could roll): after 0.1 s of settling, drift < 1e-8 m over 0.3 s."""
    from _helpers import GRAIN_CENTRES, GRAIN_RADII, floor

    th = math.atan(0.05)
    b = builder(model, e=0.3, mu=0.5, mu_r=0.1,
                gravity=(G * math.sin(th), 0, -G * math.cos(th)))
    floor(b)
    ts = b.add_sphere_template(R, "wheat")
    b.add_body(ts, (0, 0, R))
    tg = b.add_template(GRAIN_CENTRES, GRAIN_RADII, "wheat")
    # long axis along y (across the slope): the grain can roll along x
    b.add_body(tg, (0.02, 0, 1.4e-3), quat=(math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)))
    sim = Simulation(b.finalize())
    sim.run(0.1)
    p0 = sim.state.body_pos.copy()
    sim.run(0.4)
    drift = np.linalg.norm(sim.state.body_pos - p0, axis=1)
    assert drift[0] < 1e-8, f"sphere drifted {drift[0]:.3g} m"
    assert drift[1] < 1e-8, f"grain drifted {drift[1]:.3g} m"


@pytest.mark.parametrize("model", ["standard", "epsd"])
def test_a_tumbling_grain_does_not_depend_on_the_neighbour_list_skin(model):
    """The lists are exact whatever the skin, so the trajectory is too (to rounding: the
    slots' order changes the sums' order). A 7-sphere grain thrown flat along a steel
    plate with back-spin slides and tumbles: its sphere-wall contacts open and close,
    with steps where a contact starts within the step before the overlap. epsd once kept
    the rolling spring it accumulated in such a step in a slot marked not touching;
    nothing cleared it, so a contact that closed again inherited it until the next list
    build, and the result moved with the skin (1e-3 relative in the angular momentum
    here)."""
    from demcal.dem.reference import GRAIN_CENTRES, GRAIN_RADII

    def run(skin):
        b = builder(model, e=0.5, mu=0.5, mu_r=0.1, gravity=(0, 0, -9.81))
        g = b.add_template(GRAIN_CENTRES, GRAIN_RADII, "wheat")
        b.add_wall(walls.RectPlate((0, 0, 0), (0, 0, 1), (1, 0, 0), (0.05, 0.05)),
                   material="steel")
        c, s = math.cos(math.radians(15)), math.sin(math.radians(15))
        b.add_body(g, (0, 0, 1.42e-3), quat=(c, 0, 0, s), velocity=(0.25, 0.02, -0.05),
                   omega=(5, -60, 3))
        sim = Simulation(b.finalize(), skin=skin, threads=1)
        sim.run(6000 * sim.dt)
        return sim.state

    ref = run(None)
    for skin in (0.3e-3, 1.0e-3):
        st = run(skin)
        for what in ("body_pos", "body_vel", "body_angmom"):
            a, b = getattr(st, what), getattr(ref, what)
            assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), (what, skin)
