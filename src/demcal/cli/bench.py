"""``demcal bench funnel [--threads N] [--json]``: the engine's reference case."""

from __future__ import annotations

import argparse
import json
import sys


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="demcal bench", description="engine benchmarks")
    p.add_argument("case", choices=["funnel"], help="the funnel angle-of-repose case (issue 3)")
    p.add_argument("--threads", type=int, default=None, help="Numba threads (default: all)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--t-end", type=float, default=None, help="simulated time [s] (2.0)")
    p.add_argument("--grains", type=int, default=None, help="number of grains (600)")
    p.add_argument("--rolling", default="rvd", choices=["standard", "rvd", "epsd"],
                   help="rolling model (default rvd, as LIGGGHTS' cdt)")
    a = p.parse_args(argv)
    from demcal.dem.reference import run_funnel
    from demcal.errors import InputError

    if a.threads is not None and a.threads < 1:
        raise InputError("--threads", f"must be >= 1, got {a.threads}")

    def progress(sim):
        print(f"\rt = {sim.t:.3f} s  bodies = {sim.state.n_bodies}", end="", file=sys.stderr)

    r = run_funnel(threads=a.threads, t_end=a.t_end, n_grains=a.grains, rolling_model=a.rolling,
                   progress=None if a.json else progress)
    if a.json:
        print(json.dumps(r))
    else:
        print(file=sys.stderr)
        for k in ("wall_s", "sphere_steps_per_s", "spheres", "steps", "threads"):
            v = r[k]
            print(f"{k:20s} {v:.4g}" if isinstance(v, float) else f"{k:20s} {v}")
    return 0
