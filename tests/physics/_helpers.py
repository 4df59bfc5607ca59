"""Small builders shared by the physics tests (SI units)."""

import math

import numpy as np

from demcal.dem import Material, ModelBuilder, Simulation, walls

WHEAT = dict(shear_modulus=1e7, poisson_ratio=0.29, density=1350.0)
STEEL = dict(shear_modulus=7.9e10, poisson_ratio=0.3, density=7865.0)
ROLLING_MODELS = ["standard", "rvd", "epsd"]

#: 7-sphere grain along x (length 7.02 mm): centres [m], radii [m]
GRAIN_RADII = np.array([0.9, 1.15, 1.35, 1.4, 1.35, 1.15, 0.9]) * 1e-3
GRAIN_CENTRES = np.column_stack(
    [np.linspace(-(3.51e-3 - 0.9e-3), 3.51e-3 - 0.9e-3, 7), np.zeros(7), np.zeros(7)]
)


def builder(rolling_model="standard", e=0.5, mu=0.5, mu_r=0.05, gravity=(0, 0, 0),
            e_wall=None, mu_wall=None, mu_r_wall=None, **kw):
    b = ModelBuilder(gravity=gravity, rolling_model=rolling_model, **kw)
    b.add_material(Material("wheat", **WHEAT))
    b.add_material(Material("steel", **STEEL))
    b.set_pair("wheat", "wheat", restitution=e, static_friction=mu, rolling_friction=mu_r)
    b.set_pair("wheat", "steel", restitution=e if e_wall is None else e_wall,
               static_friction=mu if mu_wall is None else mu_wall,
               rolling_friction=mu_r if mu_r_wall is None else mu_r_wall)
    return b


def floor(b, z=0.0, normal=(0, 0, 1)):
    return b.add_wall(walls.Plane((0, 0, z), normal), material="steel")


def sphere_mass(r, rho=WHEAT["density"]):
    return rho * 4.0 / 3.0 * math.pi * r**3


def effective(r1, r2, m1, m2, wall=False):
    """(R*, m*, E*) of a wheat-wheat (or wheat-steel if wall) contact."""
    e_w = 2 * WHEAT["shear_modulus"] * (1 + WHEAT["poisson_ratio"])
    inv = (1 - WHEAT["poisson_ratio"] ** 2) / e_w
    if wall:
        e_s = 2 * STEEL["shear_modulus"] * (1 + STEEL["poisson_ratio"])
        return r1, m1, 1.0 / (inv + (1 - STEEL["poisson_ratio"] ** 2) / e_s)
    return r1 * r2 / (r1 + r2), m1 * m2 / (m1 + m2), 1.0 / (2 * inv)


def run_steps(sim, n):
    """Run exactly n steps."""
    sim.run(sim.t + (n - 0.25) * sim.dt)


__all__ = ["Simulation", "builder", "floor", "walls"]
