"""How far the leveling test's results move with the bed's size and the grain count.

Runs ``demcal.virtual.level.run_level`` on a set of named cases, each a change of the
base case's apparatus (``--case NAME=FIELD:VALUE,...``, lengths in m) or of the grain
size (``grain_scale``: every grain scaled, so the grain count goes as its cube), one
thread each, one after the other, and prints per case the draft (mean, SD over the
steady part), the wedge band, the equivalent friction angle, the bulk density,
packing, heap, surface SD, grains and wall time. Every run is appended to
``OUT/runs.jsonl`` as it finishes (a rerun skips the cases already there).

    python benchmarks/level_sizes.py --out runs/level-sizes                 # wheat
    python benchmarks/level_sizes.py --out runs/level-sizes-sph --sphere 3.5e-3 \\
        --base box_length=0.12,box_width=0.021,bed_depth=0.024,blade_depth=0.012,\\
blade_height=0.04,travel=0.03,start=0.008

Default cases: ``base``; ``wide`` (the box 1.5x wider); ``long`` (1.5x longer, same
travel); ``deep`` (the bed 1.5x deeper, same blade depth); ``fine`` (grains 0.8x:
about 2x the count); the full-size case, ``--full``: a 300 x 90 x 60 mm bed, a blade
30 mm deep moving 100 mm (22 801 grains, 64 min on one thread; docs/virtual_lab.md).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace

CASES = {
    "base": {},
    "wide": {"box_width": 1.5},
    "long": {"box_length": 1.5},
    "deep": {"bed_depth": 1.5},
    "fine": {"grain_scale": 0.8},
}
FULL = {"box_length": 0.30, "box_width": 0.09, "bed_depth": 0.06, "blade_depth": 0.03,
        "blade_height": 0.10, "travel": 0.10, "start": 0.02}


def _kv(text: str) -> dict:
    return {k: float(v) for k, v in (p.split("=") for p in text.split(",") if p)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True)
    p.add_argument("--sphere", type=float, default=None,
                   help="single spheres of this diameter [m] (5 %% SD) instead of the grain")
    p.add_argument("--base", default="", help="the base apparatus: FIELD=VALUE,... [m]")
    p.add_argument("--cases", nargs="*", default=list(CASES))
    p.add_argument("--full", action="store_true", help="add the full-size case")
    p.add_argument("--shear-modulus", type=float, default=2e6)
    a = p.parse_args(argv)

    from demcal.grain import GrainModel
    from demcal.virtual._common import resolve_system
    from demcal.virtual.level import LevelApparatus, run_level

    os.makedirs(a.out, exist_ok=True)
    log = os.path.join(a.out, "runs.jsonl")
    done = set()
    if os.path.exists(log):
        with open(log) as fh:
            done = {json.loads(line)["case"] for line in fh if line.strip()}
    base_sys = resolve_system(None, a.shear_modulus)
    if a.sphere:
        base_sys = base_sys.with_grain(GrainModel.sphere(a.sphere, 0.05 * a.sphere))
    base = replace(LevelApparatus(), **_kv(a.base))
    cases = {c: CASES[c] for c in a.cases}
    if a.full:
        cases["full"] = {"absolute": FULL}
    for name, change in cases.items():
        if name in done:
            continue
        app, system = base, base_sys
        for k, f in change.items():
            if k == "absolute":
                app = replace(app, **f)
            elif k == "grain_scale":
                g = system.grain
                if a.sphere:
                    system = system.with_grain(GrainModel.sphere(f * a.sphere,
                                                                 0.05 * f * a.sphere))
                else:  # the same layout, every size times f (and the sizes' SDs)
                    sd = None if g.size_sd is None else tuple(f * s for s in g.size_sd)
                    system = system.with_grain(replace(
                        g.scaled(f * g.length, f * g.width, f * g.thickness), size_sd=sd))
            else:
                app = replace(app, **{k: f * getattr(app, k)})
        r = run_level(system=system, apparatus=app, threads=1,
                      out_dir=os.path.join(a.out, name))
        d = r.to_dict()
        d.pop("trace")
        d["case"] = name
        with open(log, "a") as fh:
            fh.write(json.dumps(d) + "\n")
        print(f"{name}: done in {r.wall_s:.0f} s", file=sys.stderr, flush=True)
    with open(log) as fh:
        rows = [json.loads(line) for line in fh if line.strip()]
    print("case   grains  draft N (SD)     wedge N [lo, hi]        phi   phi_eq  rho    "
          "packing heap mm  surf SD mm  wall s")
    for d in rows:
        print(f"{d['case']:6s} {d['n_grains']:6d}  {d['draft_mean_n']:.3f} "
              f"({d['draft_sd_n']:.3f})  {d['wedge_draft_n']:.3f} [{d['wedge_lo_n']:.3f}, "
              f"{d['wedge_hi_n']:.3f}]  {d['phi_deg']:5.1f} {d['phi_equivalent_deg']:6.1f}  "
              f"{d['bulk_density']:5.0f}  {d['packing_fraction']:.3f}  "
              f"{d['heap_height_mm']:6.1f}  {d['surface_sd_mm']:6.2f}  {d['wall_s']:6.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
