"""Write the real simulated piles the imaging tests read (``steel_seed<N>.npz``).

Each file holds the sphere centres [m] and radii [m] (float32, spheres above the plate
and below the outlet) of the default funnel test on steel at the study's middle levels
(600 grains, wheat G 1e7 Pa, 2.0 s), engine of commit 71596ae:

    python tests/data/piles/make_piles.py 0 1 2 3 4 5 6 7
"""

import sys
from pathlib import Path

import numpy as np

from demcal.dem import Simulation
from demcal.virtual.repose import FunnelGeometry, build_repose_model


def main(seeds):
    geo = FunnelGeometry()
    for seed in seeds:
        model, _, _ = build_repose_model("steel", 600, int(seed), geometry=geo)
        sim = Simulation(model, threads=1)
        while sim.t < 2.0 - 0.5 * sim.dt:
            sim.run(min(2.0, sim.t + 0.05))
        p = np.asarray(sim.state.sphere_pos)
        r = np.asarray(sim.state.sphere_radius)
        m = (p[:, 2] > 0) & (p[:, 2] < geo.outlet_height) & (np.abs(p[:, :2]) < 0.1).all(1)
        out = Path(__file__).with_name(f"steel_seed{seed}.npz")
        np.savez_compressed(out, sphere_pos=p[m].astype(np.float32),
                            sphere_radius=r[m].astype(np.float32))
        print(out, int(m.sum()), "spheres")


if __name__ == "__main__":
    main(sys.argv[1:])
