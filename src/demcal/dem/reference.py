"""The engine's reference case: the funnel angle-of-repose test of the study (issue 3).

600 grains of 7 spheres (radii 0.9-1.4 mm along the long axis of a 7.02 mm grain),
1000 grains/s from a factory at the top of a conical steel funnel (outlet 20 mm
diameter 50 mm above a flat steel plate; top 80 mm diameter 150 mm above it), 2.0 s
simulated, wheat-wheat e 0.52 / mu_s 0.53 / mu_r 0.04, wheat-steel 0.472 / 0.494 /
0.113, wheat G = 1e7 Pa, nu = 0.29, 1350 kg/m3, dt = 20 % of the Rayleigh step.
The same geometry and constants as ``benchmarks/liggghts/run_liggghts.py``.
"""

from __future__ import annotations

import time

import numpy as np

#: body-frame centres [m] and radii [m] of the benchmark grain (a fixed layout; the
#: fitted grain model lives in demcal.grain)
GRAIN_CENTRES = np.array([[x, 0.0, 0.0] for x in (-2.61, -1.8, -0.9, 0.0, 0.9, 1.8, 2.61)]) * 1e-3
GRAIN_RADII = np.array([0.9, 1.15, 1.35, 1.4, 1.35, 1.15, 0.9]) * 1e-3

FUNNEL = {
    "outlet_radius": 0.010,
    "outlet_z": 0.050,
    "top_radius": 0.040,
    "top_z": 0.150,
    "plate_half_width": 0.10,
    "factory_radius": 0.030,
    "factory_z": (0.134, 0.148),
    "rate": 1000.0,
    "n_grains": 600,
    "velocity": (0.0, 0.0, -1.0),
    "t_end": 2.0,
    "dt_fraction": 0.20,
    "insert_every_s": 0.01,
}


def funnel_model(n_grains=None, rolling_model="rvd", seed=0):
    """Build the funnel case; returns (model, dt)."""
    from demcal.dem import Material, ModelBuilder, walls
    from demcal.dem.factory import CylinderRegion, Factory
    from demcal.dem.timestep import rayleigh_time_step

    f = FUNNEL
    n = int(f["n_grains"] if n_grains is None else n_grains)
    h = f["plate_half_width"]
    # grains that bounce off the plate's edge fall out of the domain and are deleted
    # (LIGGGHTS loses them the same way)
    b = ModelBuilder(gravity=(0, 0, -9.81), rolling_model=rolling_model, on_leave="remove",
                     domain=((-h - 0.01, -h - 0.01, -0.01), (h + 0.01, h + 0.01, 0.16)))
    b.add_material(Material("wheat", shear_modulus=1e7, poisson_ratio=0.29, density=1350))
    b.add_material(Material("steel", shear_modulus=7.9e10, poisson_ratio=0.3, density=7865))
    b.set_pair("wheat", "wheat", restitution=0.52, static_friction=0.53, rolling_friction=0.04)
    b.set_pair("wheat", "steel", restitution=0.472, static_friction=0.494,
               rolling_friction=0.113)
    b.set_pair("steel", "steel", restitution=0.5, static_friction=0.5, rolling_friction=0.05)
    tid = b.add_template(GRAIN_CENTRES, GRAIN_RADII, material="wheat")
    length = f["top_z"] - f["outlet_z"]
    b.add_wall(walls.Cone((0, 0, 0.5 * (f["top_z"] + f["outlet_z"])), (0, 0, 1),
                          f["outlet_radius"], f["top_radius"], length), material="steel")
    b.add_wall(walls.RectPlate((0, 0, 0), (0, 0, 1), (1, 0, 0), (h, h), side="front"),
               material="steel")
    z0, z1 = f["factory_z"]
    region = CylinderRegion((0, 0, 0.5 * (z0 + z1)), (0, 0, 1), f["factory_radius"], z1 - z0)
    b.add_factory(Factory(region, rate=f["rate"], total=n, templates=[tid],
                          velocity=f["velocity"], seed=seed, interval=f["insert_every_s"]))
    dt = f["dt_fraction"] * rayleigh_time_step(float(GRAIN_RADII.min()), 1350, 1e7, 0.29)
    return b.finalize(), dt


def run_funnel(threads=1, t_end=None, n_grains=None, rolling_model="rvd", skin=None,
               progress=None):
    """Run the funnel case; returns a dict of wall_s, sphere_steps_per_s, spheres, steps,
    threads, t, rebuilds, compile_s (time of a short warm-up run that loads the
    kernels), mean_spheres."""
    from demcal.dem.simulation import Simulation, configure_threading

    threads = configure_threading(threads)
    t_end = float(FUNNEL["t_end"] if t_end is None else t_end)
    # warm-up: load or compile every kernel outside the timed run
    t0 = time.perf_counter()
    model, dt = funnel_model(n_grains=5, rolling_model=rolling_model)
    Simulation(model, dt=dt, threads=threads, skin=skin).run(0.02)
    compile_s = time.perf_counter() - t0
    model, dt = funnel_model(n_grains=n_grains, rolling_model=rolling_model)
    sim = Simulation(model, dt=dt, threads=threads, skin=skin)
    sphere_steps = [0.0]
    last = [0]

    def count(s):
        sphere_steps[0] += (s.step_count - last[0]) * s.state.n_spheres
        last[0] = s.step_count
        if progress is not None:
            progress(s)

    t0 = time.perf_counter()
    c0 = time.process_time()
    sim.run(t_end, progress=count)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    steps = sim.step_count
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "sphere_steps_per_s": sphere_steps[0] / wall,
        "spheres": sim.state.n_spheres,
        "steps": steps,
        "threads": threads,
        "t": sim.t,
        "dt": dt,
        "rebuilds": sim.n_rebuilds,
        "mean_spheres": sphere_steps[0] / max(steps, 1),
        "compile_s": compile_s,
        "rolling_model": rolling_model,
        "removed": sim.n_removed,
    }
