"""The shared check suite, run over every rolling model (and "none").

Each test states its theoretical value and tolerance in its docstring.
"""

import math

import numpy as np
import pytest
from _helpers import Simulation, builder, effective, floor, run_steps, sphere_mass

MODELS = ["none", "standard", "rvd", "epsd"]
R = 1e-3


def _pair(model, gap, v_rel=1.0, e=0.5, mu=0.5, mu_r=0.1, omega=(0, 0, 0), tangential=0.0,
          dt=None, clip=False):
    b = builder(model, e=e, mu=mu, mu_r=mu_r, clip_normal_force=clip)
    t = b.add_sphere_template(R, "wheat")
    x = R + 0.5 * gap
    b.add_body(t, (-x, 0, 0), velocity=(0.5 * v_rel, 0.5 * tangential, 0), omega=omega)
    b.add_body(t, (x, 0, 0), velocity=(-0.5 * v_rel, -0.5 * tangential, 0))
    return Simulation(b.finalize(), dt=dt)


@pytest.mark.parametrize("model", MODELS)
def test_zero_force_at_zero_overlap(model):
    """Spheres 1 nm apart (overlap < 0) feel exactly 0 N, whatever their velocities."""
    sim = _pair(model, gap=1e-9, v_rel=1e-6, omega=(0, 30, 20), tangential=0.3)
    run_steps(sim, 1)
    assert np.all(sim.state.body_force == 0.0)
    assert np.all(sim.state.body_torque == 0.0)


@pytest.mark.parametrize("model", MODELS)
def test_newtons_third_law(model):
    """Overlapping spheres with spin and sliding: F_1 = -F_2 (rel. 1e-12); for the
    models whose torque is a pair torque (none, rvd, epsd) the total angular momentum
    change about the origin vanishes too: sum(x_i x F_i + T_i) = 0 (rel. 1e-9)."""
    sim = _pair(model, gap=-2e-5, v_rel=0.2, omega=(10, 40, -25), tangential=0.4)
    run_steps(sim, 3)
    st = sim.state
    f = st.body_force
    scale = np.abs(f).max()
    assert scale > 0
    np.testing.assert_allclose(f[0], -f[1], rtol=0, atol=1e-12 * scale)
    if model != "standard":
        # torques are about each centre of mass, at the positions of force time
        tot = st.body_torque.sum(0) + np.cross(st.body_pos - sim.dt * st.body_vel, f).sum(0)
        assert np.abs(tot).max() < 1e-9 * scale * R + 1e-18


@pytest.mark.parametrize("model", MODELS)
def test_friction_capped_at_mu_fn(model):
    """A sphere sliding fast on a plate: |F_t| <= mu_s F_n at every step (rel. 1e-9),
    and it is mobilised: |F_t| = mu_s F_n while sliding (rel. 1e-6)."""
    mu = 0.3
    b = builder(model, mu=mu, gravity=(0, 0, -9.81))
    floor(b)
    t = b.add_sphere_template(R, "wheat")
    b.add_body(t, (0, 0, R - 2e-6), velocity=(1.0, 0, 0))
    sim = Simulation(b.finalize())
    ratios = []
    for _ in range(30):
        run_steps(sim, 1)
        f = sim.state.body_force[0]
        fn = f[2]
        ft = math.hypot(f[0], f[1])
        if fn > 0:
            ratios.append(ft / fn)
    assert ratios
    assert max(ratios) <= mu * (1 + 1e-9)
    assert ratios[-1] == pytest.approx(mu, rel=1e-6)


DT_FINE = 1e-6  # ~95 steps per contact at 1 m/s


def _restitution_pair(e, model="none", clip=False, dt=DT_FINE):
    sim = _pair(model, gap=1e-6, v_rel=1.0, e=e, clip=clip, dt=dt)
    sim.run(4e-4)
    v = sim.state.body_vel
    assert sim.diagnostics()["coordination"] == 0  # separated
    return (v[1, 0] - v[0, 0]) / 1.0


def _restitution_wall(e, model="none", clip=False, dt=DT_FINE):
    b = builder(model, e=e, clip_normal_force=clip)
    floor(b)
    t = b.add_sphere_template(R, "wheat")
    b.add_body(t, (0, 0, R + 1e-6), velocity=(0, 0, -1.0))
    sim = Simulation(b.finalize(), dt=dt)
    sim.run(4e-4)
    return sim.state.body_vel[0, 2] / 1.0


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("e", [0.2, 0.5, 0.9])
def test_restitution_recovered(model, e):
    """Head-on impacts at 1 m/s return the input restitution e, sphere-sphere and
    sphere-plate: within 1 % at ~95 steps per contact (the unclipped law converges to
    e exactly as dt -> 0), and within 1 % at the default dt (20 % of T_R, ~12 steps;
    the step-mean law, see ``hertz_mindlin_law``)."""
    assert _restitution_pair(e, model) == pytest.approx(e, rel=0.01)
    assert _restitution_wall(e, model) == pytest.approx(e, rel=0.01)
    assert _restitution_pair(e, model, dt=None) == pytest.approx(e, rel=0.01)
    assert _restitution_wall(e, model, dt=None) == pytest.approx(e, rel=0.01)


@pytest.mark.parametrize("e", [0.1, 0.33, 0.7])
def test_restitution_at_the_default_step_does_not_depend_on_where_the_contact_starts(e):
    """At the default dt the rebound must not depend on where within a step the surfaces
    meet: seven starting gaps (0-20 um, i.e. 0-2.5 steps of approach at 1 m/s) give e
    within +-0.002 of the input. Evaluated at t_n alone (the point law) the same gaps
    spread e = 0.33 over 0.300-0.327 on steel, since a contact's first and last steps
    are counted whole or not at all."""
    got = [
        _pair("none", gap=g, v_rel=1.0, e=e, dt=None) for g in np.linspace(1e-6, 2e-5, 7)
    ]
    for sim in got:
        sim.run(4e-4)
    ratios = [s.state.body_vel[1, 0] - s.state.body_vel[0, 0] for s in got]
    assert max(abs(r - e) for r in ratios) < 0.002, ratios


def test_clipped_normal_force_raises_low_restitution():
    """Clipping the total normal force at zero (no pull at the end of contact) changes
    the returned e: input 0.2 gives 0.32 +- 0.03 (the issue's numerical check), while
    input 0.9 stays within 2 %."""
    assert _restitution_pair(0.2, clip=True) == pytest.approx(0.32, abs=0.03)
    assert _restitution_wall(0.2, clip=True) == pytest.approx(0.32, abs=0.03)
    assert _restitution_pair(0.9, clip=True) == pytest.approx(0.9, rel=0.02)


@pytest.mark.parametrize("model", MODELS)
def test_hertz_contact_duration_undamped(model):
    """e = 1: contact lasts t_c = 2.868 (m*^2/(R* E*^2 v))^(1/5) (Johnson 1985), within
    1 % (dt = t_c / 400)."""
    v = 1.0
    r_eff, m_eff, e_star = effective(R, R, sphere_mass(R), sphere_mass(R))
    tc = 2.868 * (m_eff**2 / (r_eff * e_star**2 * v)) ** 0.2
    sim = _pair(model, gap=0.0, v_rel=v, e=1.0, dt=tc / 400)
    n = [0]
    sim.attach(lambda s: n.__setitem__(0, n[0] + (s.diagnostics()["coordination"] > 0)),
               steps=1)
    sim.run(1.5 * tc)
    assert n[0] * sim.dt == pytest.approx(tc, rel=0.01)
    # and it came back elastically
    assert sim.state.body_vel[1, 0] - sim.state.body_vel[0, 0] == pytest.approx(v, rel=1e-3)


@pytest.mark.parametrize("model", MODELS)
def test_energy_conserved_without_damping(model):
    """e = 1, frictionless oblique impact with spin: the kinetic energy after the impact
    equals the energy before within 0.05 %. With friction (mu_s = 0.5) Coulomb sliding
    may only dissipate: E_after <= E_before (1 + 1e-4)."""
    for mu in (0.0, 0.5):
        sim = _pair(model, gap=1e-6, v_rel=0.5, e=1.0, mu=mu, mu_r=0.0, tangential=0.3,
                    omega=(0, 0, 50.0), dt=2e-7)
        e0 = sum(sim.state.kinetic_energy())
        sim.run(3e-4)
        assert sim.diagnostics()["coordination"] == 0
        e1 = sum(sim.state.kinetic_energy())
        if mu == 0.0:
            assert e1 == pytest.approx(e0, rel=5e-4)
        else:
            assert e1 <= e0 * (1 + 1e-4)


@pytest.mark.parametrize("model", MODELS)
def test_body_at_rest_stays_at_rest(model):
    """A 7-sphere grain, a flat 4-sphere body and a sphere rest on a plate: after
    settling they do not creep (< 1 um in 0.2 s) nor oscillate (kinetic energy
    < 1e-12 of m g R per body; 1e-9 without rolling resistance)."""
    from _helpers import GRAIN_CENTRES, GRAIN_RADII

    b = builder(model, e=0.3, mu=0.5, mu_r=0.1, gravity=(0, 0, -9.81))
    floor(b)
    tg = b.add_template(GRAIN_CENTRES, GRAIN_RADII, "wheat")
    tf = b.add_template([[1e-3, 1e-3, 0], [-1e-3, 1e-3, 0], [1e-3, -1e-3, 0], [-1e-3, -1e-3, 0]],
                        [1e-3] * 4, "wheat")
    ts = b.add_sphere_template(1e-3, "wheat")
    b.add_body(tg, (0, 0, 1.4e-3))
    b.add_body(tf, (0.01, 0, 1e-3))
    b.add_body(ts, (-0.01, 0, 1e-3))
    sim = Simulation(b.finalize())
    sim.run(0.1)
    p0 = sim.state.body_pos.copy()
    sim.run(0.3)
    drift = np.linalg.norm(sim.state.body_pos - p0, axis=1)
    assert drift.max() < 1e-6
    mg_r = sim.state.body_mass * 9.81 * 1e-3
    st = sim.state
    ke = 0.5 * st.body_mass * (st.body_vel**2).sum(1)
    ke += 0.5 * (st.body_angmom * st.body_omega).sum(1)
    # without rolling resistance a grain on its largest sphere rolls in neutral
    # equilibrium, so a residue of the settling motion remains undamped
    assert np.all(ke < (1e-9 if model == "none" else 1e-12) * mg_r)
