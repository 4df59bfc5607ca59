"""The leveling test's figures against the passive wedge (docs/virtual_lab.md).

Runs ``demcal.virtual.level.run_level`` on a bed of single spheres (``--diameter``, 5 %
SD) or the study's grain (``--grain``) at the quick preset's G = 2e6 Pa, one case per
``--case`` (JSON of LevelApparatus fields over ``--base``, lengths in m, plus an
optional ``seed``), one after the other on one thread, and prints per case the draft,
the wedge band, the heap's phi, the equivalent phi, the bulk density and wall time.

    # the default-tier bed of tests/physics/test_level.py, two speeds and a second seed
    python benchmarks/level_theory.py --base '{"box_length":0.12,"box_width":0.021,
        "bed_depth":0.024,"blade_depth":0.012,"blade_height":0.04,"travel":0.03,
        "start":0.008}' --case '{}' --case '{"speed":0.05}' --case '{"seed":1}' \\
        --case '{"blade_depth":0.006,"travel":0.015}'
    # the slow test's two depths
    python benchmarks/level_theory.py --base '{"box_length":0.2,"box_width":0.021,
        "bed_depth":0.036,"blade_height":0.06,"start":0.008}' \\
        --case '{"blade_depth":0.012,"travel":0.03}' --case '{"blade_depth":0.024,"travel":0.06}'
    # the wheat bed, a blade 22.5 mm deep moving 90 mm (x / d = 4, the default case's) in a
    # 250 mm box, its band at the shear test's peak angle (docs/virtual_lab.md)
    python benchmarks/level_theory.py --grain --phi-source 51.69 --phi-se 0.54 \
        --case '{"box_length":0.25,"blade_depth":0.0225,"travel":0.09}'
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

KEYS = ("draft_mean_n", "draft_sd_n", "wedge_draft_n", "wedge_lo_n", "wedge_hi_n", "phi_deg",
        "phi_sd_deg", "heap_wedge_draft_n", "heap_wedge_lo_n", "heap_wedge_hi_n",
        "heap_phi_deg", "phi_equivalent_deg", "depth_mm", "bulk_density", "packing_fraction",
        "heap_height_mm", "heap_slope_deg", "surface_sd_mm", "stick_slip_n", "n_grains",
        "wall_s")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--diameter", type=float, default=3.5e-3)
    p.add_argument("--grain", action="store_true", help="the study's grain, not spheres")
    p.add_argument("--base", default="{}")
    p.add_argument("--case", action="append", default=[])
    p.add_argument("--out", default=None, help="write each case's pictures under here")
    p.add_argument("--phi-source", default="heap",
                   help="the band's angle: heap, shear or an angle [deg] (run_level)")
    p.add_argument("--phi-se", type=float, default=None, help="a given angle's SE [deg]")
    a = p.parse_args(argv)

    from demcal.grain import GrainModel
    from demcal.virtual._common import resolve_system
    from demcal.virtual.level import LevelApparatus, run_level

    system = resolve_system(None, 2e6)
    if not a.grain:
        system = system.with_grain(GrainModel.sphere(a.diameter, 0.05 * a.diameter))
    base = replace(LevelApparatus(), **json.loads(a.base))
    for k, spec in enumerate(a.case or ["{}"]):
        kw = json.loads(spec)
        seed = int(kw.pop("seed", 0))
        src = a.phi_source if a.phi_source in ("heap", "shear") else float(a.phi_source)
        r = run_level(system=system, apparatus=replace(base, **kw), threads=1, seed=seed,
                      out_dir=None if a.out is None else f"{a.out}/case{k}",
                      phi_source=src, phi_se=a.phi_se)
        d = r.to_dict()
        print(spec, " ".join(f"{key}={d[key]:.4g}" for key in KEYS), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
