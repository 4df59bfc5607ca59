"""Wall time of the full-size virtual funnel test (600 grains, study parameters).

    python benchmarks/bench_repose.py [--plate steel] [--seeds 0 1 2] [--settle time]
                                      [--grains 600] [--threads N] [--json out.json]

Prints one line per run (angle, SD, silhouette, simulated and wall time) and the mean
and SD of the angle over the seeds; progress on stderr. The first run includes the
kernels' compilation (or their load from Numba's cache); ``compile_s`` is measured
separately on a 1-grain warm-up.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--plate", default="steel", choices=("steel", "rubber"))
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--grains", type=int, default=600)
    p.add_argument("--settle", default="time", choices=("time", "energy"))
    p.add_argument("--t-end", type=float, default=2.0)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--json", help="write the results here")
    a = p.parse_args(argv)
    from demcal.virtual.repose import run_repose

    t0 = time.perf_counter()
    run_repose(a.plate, n_grains=1, t_end=0.01, threads=a.threads)
    compile_s = time.perf_counter() - t0
    rows = []
    for s in a.seeds:
        r = run_repose(a.plate, n_grains=a.grains, seed=s, settle=a.settle, t_end=a.t_end,
                       threads=a.threads, progress=True)
        rows.append(r.to_dict())
        print(f"{a.plate} seed {s}: angle {r.angle_of_repose_deg:.2f} +/- {r.angle_sd_deg:.2f}"
              f" deg, silhouette {r.silhouette_angle_deg:.2f} deg, {r.n_grains} grains, "
              f"{r.simulated_s:.2f} s simulated in {r.wall_s:.1f} s wall", flush=True)
    ang = [r["angle_of_repose_deg"] for r in rows]
    sil = [r["silhouette_angle_deg"] for r in rows]
    summary = {
        "plate": a.plate, "grains": a.grains, "settle": a.settle, "seeds": a.seeds,
        "compile_s": compile_s,
        "wall_s": [r["wall_s"] for r in rows],
        "angle_mean_deg": statistics.fmean(ang),
        "angle_sd_over_seeds_deg": statistics.stdev(ang) if len(ang) > 1 else 0.0,
        "silhouette_mean_deg": statistics.fmean(sil),
        "silhouette_sd_over_seeds_deg": statistics.stdev(sil) if len(sil) > 1 else 0.0,
        "runs": rows,
    }
    print(f"mean over {len(ang)} seed(s): {summary['angle_mean_deg']:.2f} +/- "
          f"{summary['angle_sd_over_seeds_deg']:.2f} deg (silhouette "
          f"{summary['silhouette_mean_deg']:.2f} +/- "
          f"{summary['silhouette_sd_over_seeds_deg']:.2f}); wall "
          f"{statistics.fmean(summary['wall_s']):.1f} s per run, compile {compile_s:.1f} s")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(summary, f, indent=2, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
