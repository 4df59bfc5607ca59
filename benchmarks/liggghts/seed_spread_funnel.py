"""Seed-to-seed spread of the pile angle on the reference funnel case, in LIGGGHTS 3.8
and in demcal: is the scatter of a 600-grain heap a property of the heap or of an engine?

Both engines run the identical case (``demcal.dem.reference``: 600 7-sphere grains
through the steel funnel onto a steel plate, 2.0 s, ``rolling_friction cdt`` = demcal
``rvd``, dt = 20 % of the Rayleigh step), once per seed (LIGGGHTS: its deck's random
seeds, ``run_liggghts.seeds_for``; demcal: the factory's seed). Every final pile is
measured by the same function, demcal's default response
(``demcal.imaging.pile.pile_angle``, the side-view flank angle), on the spheres below
the funnel outlet and over the plate. Each run is appended to ``OUT/runs.jsonl`` as it
ends and its final state kept in ``OUT/states/`` (a rerun skips what is there); prints
per engine the angles, mean, SD (ddof 1), and the tests that the two engines' spreads
and means are the same (Levene, Welch).

    python benchmarks/liggghts/seed_spread_funnel.py --out runs/ref-seeds --seeds 0 1 2 3 4 5 \\
        [--engines liggghts demcal] [--workers 2] [--report]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

import numpy as np


def _driver():
    p = Path(__file__).with_name("run_liggghts.py")
    spec = importlib.util.spec_from_file_location("run_liggghts", p)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def measure(pos: np.ndarray, rad: np.ndarray) -> dict:
    """The default response on the spheres below the outlet and over the plate."""
    from demcal.dem.reference import FUNNEL
    from demcal.imaging.pile import pile_angle

    h = FUNNEL["plate_half_width"]
    m = ((pos[:, 2] < FUNNEL["outlet_z"]) & (pos[:, 2] > -0.005)
         & (np.abs(pos[:, 0]) < h) & (np.abs(pos[:, 1]) < h))
    a = pile_angle(pos[m], rad[m])
    return {"angle_of_repose_deg": a.angle_deg, "angle_sd_deg": a.sd_deg,
            "area_angle_deg": a.area_angle_deg, "pile_height_mm": 1e3 * a.height,
            "n_spheres": a.n_spheres}


def run_one(engine: str, seed: int, states: str) -> dict:
    t0 = time.perf_counter()
    if engine == "liggghts":
        res = _driver().funnel(threads=1, seed=seed)
        final = res.pop("final")
        pos, rad = final["sphere_pos"], final["sphere_radius"]
    else:
        from demcal.dem import Simulation
        from demcal.dem.reference import FUNNEL, funnel_model

        model, dt = funnel_model(rolling_model="rvd", seed=seed)
        sim = Simulation(model, dt=dt, threads=1)
        sim.run(FUNNEL["t_end"])
        pos = np.asarray(sim.state.sphere_pos, float)
        rad = np.asarray(sim.state.sphere_radius, float)
        res = {"steps": int(sim.step_count), "removed": int(sim.n_removed)}
    os.makedirs(states, exist_ok=True)
    path = os.path.join(states, f"{engine}_s{seed}.npz")
    np.savez_compressed(path, sphere_pos=pos, sphere_radius=rad)
    res.update(measure(pos, rad), state_file=path, wall_s=time.perf_counter() - t0)
    return res


def summary(runs: dict) -> str:
    from scipy import stats

    lines, groups = [], {}
    for eng in ("liggghts", "demcal"):
        a = np.array([r["result"]["angle_of_repose_deg"] for r in runs.values()
                      if r["engine"] == eng], float)
        a = a[np.isfinite(a)]
        if len(a) < 2:
            lines.append(f"{eng}: {len(a)} runs")
            continue
        groups[eng] = a
        lines.append(f"{eng}: n {len(a)}, mean {a.mean():.2f} deg, SD {a.std(ddof=1):.2f} deg; "
                     "angles " + ", ".join(f"{x:.2f}" for x in a))
    if len(groups) == 2:
        lv = stats.levene(*groups.values())
        w = stats.ttest_ind(*groups.values(), equal_var=False)
        lines.append(f"same spread (Levene) p = {lv.pvalue:.3f}; same mean (Welch) "
                     f"p = {w.pvalue:.3f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(6)))
    ap.add_argument("--engines", nargs="+", default=["liggghts", "demcal"],
                    choices=("liggghts", "demcal"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--report", action="store_true", help="only summarise OUT/runs.jsonl")
    a = ap.parse_args(argv)
    if "liggghts" in a.engines and not a.report and not _driver().available():
        ap.error("liggghts is not on PATH (apt-get install liggghts), or pass --engines demcal")
    from demcal.study.runlog import load_runs, run_and_keep

    path = os.path.join(a.out, "runs.jsonl")
    runs = load_runs(path)
    if not a.report:
        states = os.path.join(a.out, "states")
        jobs = [(f"{e}/{s}", (e, s, states), {"engine": e, "seed": s})
                for e in a.engines for s in a.seeds]
        runs = run_and_keep(jobs, run_one, path, a.workers, describe=lambda r: (
            f"{r['engine']} seed {r['seed']}: {r['result']['angle_of_repose_deg']:.2f} deg "
            f"({r['result']['wall_s']:.0f} s)"))
    print(summary(runs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
