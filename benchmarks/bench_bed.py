"""Micro-benchmark: a dense bed of 600 seven-sphere grains settling on a plate.

Prints microseconds per step and sphere-steps/s for the given threads; used to measure
one engine change at a time (the funnel case is the reference, this is the quick probe).
    python benchmarks/bench_bed.py [threads] [steps]
"""

import sys
import time

import numpy as np


def build(nx=5, ny=12, nz=10, rolling_model="rvd"):
    from demcal.dem import Material, ModelBuilder, walls
    from demcal.dem.reference import GRAIN_CENTRES, GRAIN_RADII

    b = ModelBuilder(gravity=(0, 0, -9.81), rolling_model=rolling_model,
                     domain=((-0.3, -0.3, -0.05), (0.3, 0.3, 0.3)))
    b.add_material(Material("wheat", 1e7, 0.29, 1350))
    b.add_material(Material("steel", 7.9e10, 0.3, 7865))
    b.set_pair("wheat", "wheat", restitution=0.52, static_friction=0.53, rolling_friction=0.04)
    b.set_pair("wheat", "steel", restitution=0.472, static_friction=0.494,
               rolling_friction=0.113)
    t = b.add_template(GRAIN_CENTRES, GRAIN_RADII, "wheat")
    b.add_wall(walls.Plane((0, 0, 0), (0, 0, 1)), material="steel")
    for s in (-1, 1):
        b.add_wall(walls.Plane((s * 0.02, 0, 0), (-s, 0, 0)), material="steel")
        b.add_wall(walls.Plane((0, s * 0.02, 0), (0, -s, 0)), material="steel")
    rng = np.random.default_rng(0)
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                p = (-0.0144 + 7.2e-3 * i, -0.016 + 2.9e-3 * j, 1.5e-3 + 2.9e-3 * k)
                b.add_body(t, p, velocity=rng.normal(0, 0.05, 3))
    return b.finalize()


def main():
    from demcal.dem import Simulation

    threads = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 3000
    sim = Simulation(build(), threads=threads)
    sim.run(0.03)  # settle into a dense bed (and compile)
    n0, r0 = sim.step_count, sim.n_rebuilds
    t0 = time.perf_counter()
    sim.run(sim.t + steps * sim.dt)
    wall = time.perf_counter() - t0
    n = sim.step_count - n0
    d = sim.diagnostics()
    print(f"threads={threads} spheres={sim.state.n_spheres} us/step={1e6 * wall / n:.1f} "
          f"sphere_steps/s={sim.state.n_spheres * n / wall:.3g} rebuilds={sim.n_rebuilds - r0} "
          f"coord={d['coordination']:.2f} slots={sim._pairs.row[-1]}")


if __name__ == "__main__":
    main()
