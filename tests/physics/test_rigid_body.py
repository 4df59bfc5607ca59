"""Rigid multi-sphere bodies: union mass properties and the rotation integrator."""

import numpy as np
import pytest
from _helpers import GRAIN_CENTRES, GRAIN_RADII, WHEAT, Simulation, builder


def test_union_inertia_against_independent_monte_carlo():
    """The engine's template (mass, principal moments) of the overlapping 7-sphere grain
    equals an independent Monte Carlo integration of the union (2e6 points, seed 1):
    mass within 0.3 %, moments within 0.6 % (MC standard error ~0.1 %); the sum of the
    sphere masses is at least 15 % larger (overlaps counted once)."""
    b = builder()
    t = b.add_template(GRAIN_CENTRES, GRAIN_RADII, "wheat")
    tp = b.finalize().templates[t]
    rng = np.random.default_rng(1)
    lo = (GRAIN_CENTRES - GRAIN_RADII[:, None]).min(0)
    hi = (GRAIN_CENTRES + GRAIN_RADII[:, None]).max(0)
    n = 2_000_000
    p = rng.uniform(lo, hi, (n, 3))
    inside = np.zeros(n, bool)
    for c, r in zip(GRAIN_CENTRES, GRAIN_RADII, strict=True):
        inside |= ((p - c) ** 2).sum(1) <= r * r
    vol = np.prod(hi - lo) * inside.mean()
    q = p[inside]
    mass = WHEAT["density"] * vol
    com = q.mean(0)
    d = q - com
    cov = d.T @ d / len(d)
    inertia = mass * (np.trace(cov) * np.eye(3) - cov)
    moments = np.sort(np.linalg.eigvalsh(inertia))
    assert tp.mass == pytest.approx(mass, rel=3e-3)
    np.testing.assert_allclose(np.sort(tp.inertia), moments, rtol=6e-3)
    assert (WHEAT["density"] * 4 / 3 * np.pi * (GRAIN_RADII**3).sum()) > 1.15 * tp.mass


def _euler_reference(inertia, w0_body, t_end):
    """Independent integration: Euler's equations and dq/dt = q (x) (0, w)/2 (RK45)."""
    from scipy.integrate import solve_ivp

    i1, i2, i3 = inertia

    def rhs(_, y):
        w = y[:3]
        q = y[3:]
        dw = [(i2 - i3) * w[1] * w[2] / i1, (i3 - i1) * w[2] * w[0] / i2,
              (i1 - i2) * w[0] * w[1] / i3]
        w0, x, yy, z = q
        dq = 0.5 * np.array([-x * w[0] - yy * w[1] - z * w[2], w0 * w[0] + yy * w[2] - z * w[1],
                             w0 * w[1] - x * w[2] + z * w[0], w0 * w[2] + x * w[1] - yy * w[0]])
        return np.concatenate([dw, dq])

    sol = solve_ivp(rhs, (0, t_end), np.concatenate([w0_body, [1, 0, 0, 0]]), rtol=1e-11,
                    atol=1e-13)
    return sol.y[3:, -1] / np.linalg.norm(sol.y[3:, -1])


def test_free_asymmetric_body_rotation():
    """A torque-free tri-axial body (4 spheres, I1 < I2 < I3) spinning near its
    intermediate axis: world angular momentum conserved to 1e-12 (relative), rotational
    energy to 1e-5 (the splitting's bounded O((w dt)^2) error; w dt = 0.024 here), and
    the orientation after 0.02 s (2500 steps, ~10 turns) within
    2e-3 rad of an independent RK45 integration of Euler's equations."""
    b = builder(gravity=(0, 0, 0))
    c = np.array([[2e-3, 0, 0], [-2e-3, 0, 0], [0, 1e-3, 0], [0, -1e-3, 0]])
    t = b.add_template(c, [1e-3, 1e-3, 0.8e-3, 0.8e-3], "wheat")
    m = b.finalize()
    tp = m.templates[t]
    assert tp.inertia[0] < tp.inertia[1] < tp.inertia[2]
    w_body = np.array([20.0, 3000.0, 30.0])  # principal frame [rad/s]
    pq = tp.principal_to_template
    from demcal.dem.rotation import quat_conj, quat_mul, quat_to_matrix

    w_world = quat_to_matrix(pq) @ w_body  # body quat = identity (template frame = world)
    b.add_body(t, (0, 0, 0), omega=w_world)
    sim = Simulation(b.finalize(), dt=8e-6)
    st = sim.state
    l0 = st.body_angmom[0].copy()
    e0 = st.kinetic_energy()[1]
    sim.run(0.02)
    np.testing.assert_allclose(st.body_angmom[0], l0, rtol=1e-12, atol=1e-12 * np.abs(l0).max())
    assert st.kinetic_energy()[1] == pytest.approx(e0, rel=1e-5)
    q_ref = _euler_reference(tp.inertia, w_body, sim.t)
    q = st.body_principal_to_world[0]  # principal frame orientation, started at pq

    q_rel = quat_mul(quat_conj(pq), q)  # rotation in the principal frame since t = 0
    ang = 2 * np.arccos(min(1.0, abs(float(np.dot(q_rel, q_ref)))))
    assert ang < 2e-3
