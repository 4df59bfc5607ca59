"""Throughput of the batched backend on the quick preset's funnel pile (issue 20).

    python benchmarks/gpu/bench_batch.py --backend cpu|cuda --replicas 1 16 64
        [--grains 900] [--t-end 1.5] [--settle energy] [--cpu-seeds 1] [--cpu-workers 1]
        [--seed0 0] [--max-steps 5000] [--out figures.json]

The test is :func:`demcal.virtual.repose.run_repose` with the quick preset's settings
(``demcal.campaign.presets``: 900 grains, shear modulus 2e6 Pa, ``settle="energy"``,
``t_end`` 1.5 s, the shipped study's apparatus, steel plate), unchanged; ``--grains``,
``--t-end`` and ``--settle`` shorten it to fit a time box. Each batched size R runs R
replicas (seeds ``seed0 .. seed0 + R - 1``) through
:func:`demcal.dem.batch.run_batched` on ``--backend``, all with one time step: the
smallest of the seeds' default steps (20 % of each model's Rayleigh step; replicas of
one launch must share it, ``pack.batch_key``). The CPU engine runs ``--cpu-seeds``
replicas (seeds ``seed0 ..``) on one Numba thread each, with the same time step, in the
same process (or ``--cpu-workers`` processes at once, each on one thread).

Sphere-steps are counted alike for both: every chunk of n steps that a Simulation runs
adds n x its spheres at the chunk's start (the batch's :class:`Gateway` counters; for
the CPU engine a counting gateway that runs each chunk on the CPU engine itself).
Compilation is excluded: a warm-up (2 replicas of 20 grains, 0.06 s) runs first on
each engine and is reported as ``compile_s``. ``launch_s`` is the time spent in the
batch launches (pack and unpack excluded; for ``cuda`` the transfers included), the
rest of ``wall_s`` is the tasks' Python work and the packing; ``chunk_s`` the CPU
engine's time in its compiled chunks.

Prints a table (replicas, spheres at the end per replica, steps per replica, wall s,
sphere-steps/s, ratio to the 1-thread CPU engine) and the pile angles of both engines
(mean and SD over replicas; NaN where the run was too short to form a pile).
``--out``: the figures as JSON, rewritten after every run (a run stopped by a time
limit keeps what was measured).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time

#: the quick preset's plate (the steel group of the shipped study)
PLATE = "steel"


def quick_settings():
    """The quick preset's funnel-test arguments: ``dict`` for run_repose (n_grains,
    shear_modulus, geometry, its options: settle, t_end)."""
    from demcal.campaign.presets import apply_preset
    from demcal.campaign.schema import load_study

    study, _ = apply_preset(load_study(), "quick")
    vt = study.virtual_test
    kw = {"plate": PLATE, "n_grains": vt.n_grains, "shear_modulus": vt.shear_modulus,
          "geometry": dict(vt.apparatus or {})}
    kw.update(vt.options)
    return kw


def common_dt(kw, seeds):
    """The smallest default time step over ``seeds`` [s]: 20 % (the engine's
    ``DEFAULT_FRACTION``) of each seed's model's Rayleigh step (its grains' sizes are
    drawn from the seed)."""
    from demcal.dem.timestep import DEFAULT_FRACTION
    from demcal.virtual.repose import apparatus_from_dict, build_repose_model

    geo = apparatus_from_dict(kw["geometry"]) if kw.get("geometry") else None
    return min(DEFAULT_FRACTION * build_repose_model(
        kw["plate"], min(kw["n_grains"], 20), s, shear_modulus=kw["shear_modulus"],
        geometry=geo)[0].rayleigh_time_step() for s in seeds)


class CountingGateway:
    """Runs each chunk of its thread's Simulations on the CPU engine and counts the
    steps and sphere-steps as :class:`demcal.dem.batch.Gateway` counts them."""

    def __init__(self):
        self.replica_steps = 0
        self.sphere_steps = 0
        self.chunk_s = 0.0

    def run_chunk(self, sim, n_steps, t_stop):
        ns = sim.state.n_spheres
        t0 = time.perf_counter()
        done, status, info = sim._run_chunk(n_steps, t_stop, batched=False)
        self.chunk_s += time.perf_counter() - t0
        self.replica_steps += done
        self.sphere_steps += done * ns
        return done, status, info


def run_cpu_one(kw, seed):
    """One CPU-engine run (one thread): a dict of wall_s, sphere_steps, steps, spheres,
    angle_deg."""
    from demcal.dem.batch.context import set_gateway
    from demcal.virtual.repose import run_repose

    gw = CountingGateway()
    set_gateway(gw)
    try:
        t0 = time.perf_counter()
        r = run_repose(seed=seed, threads=1, **kw)
        wall = time.perf_counter() - t0
    finally:
        set_gateway(None)
    return {"seed": seed, "wall_s": wall, "chunk_s": gw.chunk_s, "sphere_steps": gw.sphere_steps,
            "steps": gw.replica_steps, "spheres": _spheres(r),
            "angle_deg": r.angle_of_repose_deg, "simulated_s": r.simulated_s}


def _spheres(result):
    """Spheres at the end of a run: grains (bodies) x the grain's spheres."""
    return int(result.n_grains * result.particle["n_spheres"])


def run_batched_size(gw, kw, seeds):
    """R = len(seeds) replicas through ``gw``: a dict of the figures of this run."""
    from demcal.dem.batch import run_batched
    from demcal.virtual.repose import run_repose

    c0 = (gw.launches, gw.replica_steps, gw.sphere_steps)
    l0 = gw.launch_s
    gw.max_width = 0
    tasks = [lambda s=s: run_repose(seed=s, threads=1, **kw) for s in seeds]
    t0 = time.perf_counter()
    out = run_batched(tasks, gateway=gw)
    wall = time.perf_counter() - t0
    errors = [repr(o) for o in out if isinstance(o, BaseException)]
    ok = [o for o in out if not isinstance(o, BaseException)]
    return {"replicas": len(seeds), "wall_s": wall, "launch_s": gw.launch_s - l0,
            "launches": gw.launches - c0[0], "replica_steps": gw.replica_steps - c0[1],
            "sphere_steps": gw.sphere_steps - c0[2], "max_width": gw.max_width,
            "errors": errors, "angles_deg": [o.angle_of_repose_deg for o in ok],
            "spheres": [_spheres(o) for o in ok], "simulated_s": [o.simulated_s for o in ok]}


def timed_gateway(backend, max_steps):
    """A Gateway whose launches are timed (``launch_s``)."""
    from demcal.dem.batch import Gateway

    gw = Gateway(backend, max_steps)
    gw.launch_s = 0.0
    launch = gw._launch

    def _timed(batch):
        t0 = time.perf_counter()
        try:
            return launch(batch)
        finally:
            gw.launch_s += time.perf_counter() - t0

    gw._launch = _timed
    return gw


def stats(xs):
    """(mean, SD ddof 1, n) of the finite values."""
    v = [x for x in xs if x is not None and math.isfinite(x)]
    if not v:
        return float("nan"), float("nan"), 0
    return statistics.fmean(v), (statistics.stdev(v) if len(v) > 1 else float("nan")), len(v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", default="cpu", choices=("cpu", "cuda"))
    ap.add_argument("--replicas", type=int, nargs="+", default=[1, 16, 64])
    ap.add_argument("--grains", type=int, default=None, help="grains per pile (quick: 900)")
    ap.add_argument("--t-end", type=float, default=None, help="simulated time cap [s] (1.5)")
    ap.add_argument("--settle", default=None, choices=("time", "energy"),
                    help="quick: energy (stop once settled, at most t-end)")
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--cpu-seeds", type=int, default=1,
                    help="CPU-engine replicas (0: none; the ratio is then not printed)")
    ap.add_argument("--cpu-workers", type=int, default=1,
                    help="processes for the CPU-engine replicas (one thread each)")
    ap.add_argument("--max-steps", type=int, default=5000, help="longest batch launch")
    ap.add_argument("--out", help="write the figures here (JSON)")
    a = ap.parse_args(argv)
    if any(r < 1 for r in a.replicas):
        ap.error("--replicas: each size must be >= 1")
    if a.cpu_seeds < 0 or a.cpu_workers < 1:
        ap.error("--cpu-seeds must be >= 0 and --cpu-workers >= 1")

    kw = quick_settings()
    if a.grains is not None:
        kw["n_grains"] = a.grains
    if a.t_end is not None:
        kw["t_end"] = a.t_end
    if a.settle is not None:
        kw["settle"] = a.settle
    seeds_all = range(a.seed0, a.seed0 + max(max(a.replicas), a.cpu_seeds))
    kw["dt"] = common_dt(kw, seeds_all)
    fig = {"backend": a.backend, "settings": {k: v for k, v in kw.items()},
           "numba_num_threads": os.environ.get("NUMBA_NUM_THREADS"), "cpu": None,
           "batched": []}

    def save():
        if a.out:
            os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
            with open(a.out, "w") as f:
                json.dump(fig, f, indent=2, default=float)

    tiny = dict(kw, n_grains=20, t_end=0.06, settle="time")
    cpu_rate = float("nan")
    if a.cpu_seeds:
        t0 = time.perf_counter()
        run_cpu_one(tiny, a.seed0)
        fig["cpu_compile_s"] = time.perf_counter() - t0
        seeds = list(range(a.seed0, a.seed0 + a.cpu_seeds))
        if a.cpu_workers > 1:
            from concurrent.futures import ProcessPoolExecutor

            os.environ["NUMBA_NUM_THREADS"] = "1"
            with ProcessPoolExecutor(a.cpu_workers) as ex:
                runs = list(ex.map(run_cpu_one, [kw] * len(seeds), seeds))
        else:
            runs = [run_cpu_one(kw, s) for s in seeds]
        rates = [r["sphere_steps"] / r["wall_s"] for r in runs]
        cpu_rate = statistics.median(rates)
        m, sd, n = stats([r["angle_deg"] for r in runs])
        fig["cpu"] = {"runs": runs, "sphere_steps_per_s": cpu_rate, "angle_mean_deg": m,
                      "angle_sd_deg": sd, "angle_n": n, "workers": a.cpu_workers}
        save()
        steps = statistics.fmean(r["steps"] for r in runs)
        print(f"CPU engine, 1 thread: {len(runs)} run(s), {steps:.0f} steps, {cpu_rate:.3g} "
              f"sphere-steps/s (median), compile {fig['cpu_compile_s']:.1f} s", flush=True)

    gw = timed_gateway(a.backend, a.max_steps)
    t0 = time.perf_counter()
    warm = run_batched_size(gw, tiny, [a.seed0, a.seed0 + 1])
    fig["batch_compile_s"] = time.perf_counter() - t0
    if warm["errors"]:
        print(f"warm-up failed: {warm['errors'][0]}", file=sys.stderr)
        fig["warmup_errors"] = warm["errors"]
        save()
        return 1
    print(f"batched {a.backend}: warm-up (compile) {fig['batch_compile_s']:.1f} s", flush=True)
    for R in a.replicas:
        res = run_batched_size(gw, kw, list(range(a.seed0, a.seed0 + R)))
        res["sphere_steps_per_s"] = res["sphere_steps"] / res["wall_s"]
        res["ratio_to_cpu_1_thread"] = res["sphere_steps_per_s"] / cpu_rate
        fig["batched"].append(res)
        save()
        print(f"  R={R}: {res['wall_s']:.1f} s wall ({res['launch_s']:.1f} s in "
              f"{res['launches']} launches), {res['sphere_steps_per_s']:.3g} sphere-steps/s"
              + (f", errors: {res['errors'][0]}" if res["errors"] else ""), flush=True)

    print(f"\nquick-preset funnel pile: {kw['n_grains']} grains, t_end {kw['t_end']} s, "
          f"settle {kw['settle']}, dt {kw['dt']:.4g} s, backend {a.backend}")
    print(f"{'engine':<14}{'replicas':>9}{'spheres':>9}{'steps':>9}{'wall s':>9}"
          f"{'kernel s':>9}{'sph-steps/s':>13}{'x CPU 1t':>9}{'kernel/s':>10}{'x':>7}"
          f"  angle deg (mean +- SD, n)")
    cpu_kernel = float("nan")
    if fig["cpu"]:
        c = fig["cpu"]
        r0 = c["runs"]
        cpu_kernel = sum(r["sphere_steps"] for r in r0) / sum(r["chunk_s"] for r in r0)
        c["kernel_sphere_steps_per_s"] = cpu_kernel
        print(f"{'cpu 1 thread':<14}{len(r0):>9}"
              f"{statistics.fmean(r['spheres'] for r in r0):>9.0f}"
              f"{statistics.fmean(r['steps'] for r in r0):>9.0f}"
              f"{statistics.fmean(r['wall_s'] for r in r0):>9.1f}"
              f"{statistics.fmean(r['chunk_s'] for r in r0):>9.1f}{cpu_rate:>13.3g}"
              f"{1.0:>9.2f}{cpu_kernel:>10.3g}{1.0:>7.2f}  {c['angle_mean_deg']:.2f} +- "
              f"{c['angle_sd_deg']:.2f} ({c['angle_n']})")
    for res in fig["batched"]:
        m, sd, n = stats(res["angles_deg"])
        kern = res["sphere_steps"] / res["launch_s"] if res["launch_s"] > 0 else float("nan")
        res.update(angle_mean_deg=m, angle_sd_deg=sd, angle_n=n,
                   kernel_sphere_steps_per_s=kern, kernel_ratio_to_cpu_1_thread=kern / cpu_kernel)
        sph = statistics.fmean(res["spheres"]) if res["spheres"] else float("nan")
        print(f"{'batch ' + a.backend:<14}{res['replicas']:>9}{sph:>9.0f}"
              f"{res['replica_steps'] / res['replicas']:>9.0f}{res['wall_s']:>9.1f}"
              f"{res['launch_s']:>9.1f}{res['sphere_steps_per_s']:>13.3g}"
              f"{res['ratio_to_cpu_1_thread']:>9.2f}{kern:>10.3g}{kern / cpu_kernel:>7.2f}"
              f"  {m:.2f} +- {sd:.2f} ({n})")
    print("sph-steps/s: sphere-steps over the whole wall time (the tasks' Python work, "
          "packing, transfers included); kernel/s: over the time in the engine's chunks "
          "(CPU) or the batch launches (batched; transfers included); x: ratio to the "
          "1-thread CPU engine's")
    save()
    return 1 if any(r["errors"] for r in fig["batched"]) else 0


if __name__ == "__main__":
    sys.exit(main())
