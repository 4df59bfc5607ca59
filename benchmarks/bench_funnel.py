"""The engine benchmark of issue 3: the funnel angle-of-repose reference case.

Runs demcal on 1 and 2 threads and, when ``liggghts`` is installed, LIGGGHTS 3.8 on the
same case (``benchmarks/liggghts/run_liggghts.py``, hertz + history + cdt, 1 process),
then prints wall times, sphere-steps/s and the ratio LIGGGHTS / demcal.

    python benchmarks/bench_funnel.py [--t-end 2.0] [--threads 1 2] [--no-liggghts] [--json]

On a shared machine repeat and compare ratios; LIGGGHTS' cpu_s is printed too.

Measured 2026-12-13 on the project's 2-core AMD EPYC machine, full case (281232 steps,
~4150 spheres at the end), rolling model rvd (= cdt), three runs of this script at
cb97eee: demcal 1 thread 58.0-62.6 s (1.7e7 sphere-steps/s), 2 threads 40.4-51.2 s;
LIGGGHTS 3.8 (1 process, same script) 190.7 s -> ratio 3.29 (1 thread), 4.11 (2 threads).
The 2-thread figure moves by +-20 % from one process to the next on these virtual
machines (35-51 s for the same code); repeat it. Under heavy load two threads degrade
badly (every parallel region waits for a descheduled thread): campaigns use threads=1
per process. History of the figures and the profile: docs/engine.md.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path


def _liggghts():
    p = Path(__file__).parent / "liggghts" / "run_liggghts.py"
    if not p.exists():
        return None
    spec = importlib.util.spec_from_file_location("run_liggghts", p)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod if mod.available() else None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=None, help="simulated time [s] (2.0)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--rolling", default="rvd", help="demcal rolling model (rvd = cdt)")
    ap.add_argument("--no-liggghts", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    from demcal.dem.reference import run_funnel

    out = {"demcal": {}}
    for th in a.threads:
        r = run_funnel(threads=th, t_end=a.t_end, rolling_model=a.rolling)
        out["demcal"][th] = r
        print(f"demcal   threads={r['threads']}  wall_s={r['wall_s']:8.2f}  "
              f"sphere_steps/s={r['sphere_steps_per_s']:.3g}  spheres={r['spheres']}  "
              f"steps={r['steps']}  rebuilds={r['rebuilds']}  (kernel load {r['compile_s']:.1f} s)",
              file=sys.stderr)
    lg = None if a.no_liggghts else _liggghts()
    if lg is not None:
        r = lg.funnel(threads=1, t_end=a.t_end)
        out["liggghts"] = r
        cpu = r.get("cpu_s", float("nan"))
        print(f"LIGGGHTS threads=1  wall_s={r['wall_s']:8.2f}  cpu_s={cpu:.2f}"
              f"  sphere_steps/s={r['sphere_steps_per_s']:.3g}  spheres={r['spheres']}",
              file=sys.stderr)
        for th, d in out["demcal"].items():
            ratio = r["wall_s"] / d["wall_s"]
            out.setdefault("ratio_liggghts_over_demcal", {})[th] = ratio
            print(f"ratio LIGGGHTS(1 core) / demcal({th} threads) = {ratio:.2f}", file=sys.stderr)
    elif not a.no_liggghts:
        print("liggghts not installed: no comparison", file=sys.stderr)
    if a.json:
        print(json.dumps(out, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
