"""Throughput of the batched backend on the quick preset's funnel pile (issue 20).

    python benchmarks/gpu/bench_batch.py --backend cpu|cuda [--replicas 1 16 64]
        [--grains 900] [--t-end 1.5] [--settle energy] [--cpu-seeds 1] [--seed0 0]
        [--equivalence] [--pile-replicas 16 --pile-cpu-seeds 8 --cpu-workers 8]
        [--budget-s 240] [--max-steps 5000] [--out figures.json]

The test is :func:`demcal.virtual.repose.run_repose` with the quick preset's settings
(``demcal.campaign.presets``: 900 grains, shear modulus 2e6 Pa, ``settle="energy"``,
``t_end`` 1.5 s, the shipped study's apparatus, steel plate), unchanged; ``--grains``,
``--t-end`` and ``--settle`` shorten the throughput runs to fit a time box. Every run
uses one time step: the smallest of the seeds' default steps (20 % of each model's
Rayleigh step; the seeds draw different grains, hence different steps, and replicas of
one launch must share theirs, ``pack.batch_key``).

In order, in one process:

1. warm-up (compile excluded from every timing below, reported as ``*_compile_s``):
   one CPU-engine run and 2 batched replicas of 20 grains for 0.06 s;
2. ``--equivalence``: the shared test vectors of ``equivalence.py`` on the same gateway
   (so the CUDA kernel is compiled once);
3. ``--cpu-seeds`` runs of the throughput settings on the CPU engine, one Numba thread,
   one at a time (seeds ``seed0 ..``): the baseline of every ratio;
4. for each ``--replicas`` R: R replicas (seeds ``seed0 .. seed0 + R - 1``) through
   :func:`demcal.dem.batch.run_batched` on ``--backend``;
5. ``--pile-replicas``: full piles (the quick preset unshortened, or ``--pile-grains``,
   ``--pile-t-end``) batched, against ``--pile-cpu-seeds`` CPU-engine piles run in
   ``--cpu-workers`` processes (one thread each) alongside steps 4 and 5: their angles
   side by side (mean and SD over the replicas); the piles' ratios are to those CPU
   piles (which ran several at once, so their rate is a loaded core's).

Sphere-steps are counted alike for both engines: every chunk of n steps a Simulation
runs adds n x its spheres at the chunk's start (the batch's :class:`Gateway` counters;
for the CPU engine a counting gateway that runs each chunk on the CPU engine itself).
``launch_s`` is the time in the batch launches (for ``cuda`` the transfers included;
pack and unpack not), ``chunk_s`` the CPU engine's time in its compiled chunks; the
rest of ``wall_s`` is the tasks' Python work (insertion, measurement) and the packing.

``--budget-s``: a throughput size is skipped when the previous (smaller) one took
longer than the time left, the piles when their predicted time (the CPU piles'
sphere-steps at the fastest batched rate measured) exceeds it; what was skipped is
printed and saved. Prints a table (replicas, spheres at the end and steps per replica,
wall s, sphere-steps/s, ratio to the 1-thread CPU engine, the same over the kernel time
only, angles; NaN angles where a run was too short to form a pile). ``--out``: the
figures as JSON, rewritten after every run (a run stopped by a time limit keeps what
was measured). Exit code 1 when a run raised or a test vector failed.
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


def kernel_report(gw):
    """The compiled CUDA kernels' resources (registers and local memory per thread, the
    largest cooperative grid at the driver's block size), or None off the GPU."""
    drv = getattr(gw, "_driver", None)
    if drv is None:
        return None
    from demcal.dem.batch._cuda import THREADS

    out = []
    for k in drv._kernels.values():
        for spec in k.specializations.values():
            out.append({"regs_per_thread": spec.get_regs_per_thread(),
                        "local_mem_per_thread": spec.get_local_mem_per_thread(),
                        "shared_mem_per_block": spec.get_shared_mem_per_block(),
                        "threads_per_block": THREADS,
                        "max_cooperative_blocks": spec.max_cooperative_grid_blocks(THREADS)})
    return out


def stats(xs):
    """(mean, SD ddof 1, n) of the finite values."""
    v = [x for x in xs if x is not None and math.isfinite(x)]
    if not v:
        return float("nan"), float("nan"), 0
    return statistics.fmean(v), (statistics.stdev(v) if len(v) > 1 else float("nan")), len(v)


def _row(label, n, spheres, steps, wall, kern_s, rate, ratio, kern, kratio, angles):
    m, sd, na = angles
    return (f"{label:<14}{n:>9}{spheres:>9.0f}{steps:>9.0f}{wall:>9.1f}{kern_s:>9.1f}"
            f"{rate:>13.3g}{ratio:>9.2f}{kern:>10.3g}{kratio:>7.2f}  {m:.2f} +- {sd:.2f} ({na})")


def _cpu_summary(runs):
    rates = [r["sphere_steps"] / r["wall_s"] for r in runs]
    m, sd, n = stats([r["angle_deg"] for r in runs])
    return {"runs": runs, "sphere_steps_per_s": statistics.median(rates),
            "kernel_sphere_steps_per_s": (sum(r["sphere_steps"] for r in runs)
                                          / sum(r["chunk_s"] for r in runs)),
            "angle_mean_deg": m, "angle_sd_deg": sd, "angle_n": n}


def _cpu_line(label, c):
    r0 = c["runs"]
    return _row(label, len(r0), statistics.fmean(r["spheres"] for r in r0),
                statistics.fmean(r["steps"] for r in r0),
                statistics.fmean(r["wall_s"] for r in r0),
                statistics.fmean(r["chunk_s"] for r in r0), c["sphere_steps_per_s"], 1.0,
                c["kernel_sphere_steps_per_s"], 1.0,
                (c["angle_mean_deg"], c["angle_sd_deg"], c["angle_n"]))


def _batched_line(label, res):
    sph = statistics.fmean(res["spheres"]) if res["spheres"] else float("nan")
    return _row(label, res["replicas"], sph, res["replica_steps"] / res["replicas"],
                res["wall_s"], res["launch_s"], res["sphere_steps_per_s"],
                res["ratio_to_cpu_1_thread"], res["kernel_sphere_steps_per_s"],
                res["kernel_ratio_to_cpu_1_thread"],
                (res["angle_mean_deg"], res["angle_sd_deg"], res["angle_n"]))


def _finish(res, cpu):
    """Rates and ratios of a batched run against the CPU engine's summary ``cpu``."""
    nan = float("nan")
    res["sphere_steps_per_s"] = res["sphere_steps"] / res["wall_s"]
    res["kernel_sphere_steps_per_s"] = (res["sphere_steps"] / res["launch_s"]
                                        if res["launch_s"] > 0 else nan)
    res["ratio_to_cpu_1_thread"] = res["sphere_steps_per_s"] / (
        cpu["sphere_steps_per_s"] if cpu else nan)
    res["kernel_ratio_to_cpu_1_thread"] = res["kernel_sphere_steps_per_s"] / (
        cpu["kernel_sphere_steps_per_s"] if cpu else nan)
    m, sd, n = stats(res["angles_deg"])
    res.update(angle_mean_deg=m, angle_sd_deg=sd, angle_n=n)
    return res


HEADER = (f"{'engine':<14}{'replicas':>9}{'spheres':>9}{'steps':>9}{'wall s':>9}"
          f"{'kernel s':>9}{'sph-steps/s':>13}{'x CPU 1t':>9}{'kernel/s':>10}{'x':>7}"
          "  angle deg (mean +- SD, n)")
LEGEND = ("spheres: per replica at the end; steps: per replica; sph-steps/s: sphere-steps "
          "over the whole wall time (the tasks' Python work, packing, transfers included); "
          "kernel s, kernel/s: the time in the CPU engine's chunks or in the batch launches "
          "(transfers included) and the rate over it; x: ratio to the 1-thread CPU engine's")


def main(argv=None) -> int:
    t_start = time.perf_counter()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", default="cpu", choices=("cpu", "cuda"))
    ap.add_argument("--replicas", type=int, nargs="*", default=[1, 16, 64],
                    help="batched sizes of the throughput runs")
    ap.add_argument("--grains", type=int, default=None, help="grains per pile (quick: 900)")
    ap.add_argument("--t-end", type=float, default=None, help="simulated time cap [s] (1.5)")
    ap.add_argument("--settle", default=None, choices=("time", "energy"),
                    help="quick: energy (stop once settled, at most t-end)")
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--cpu-seeds", type=int, default=1,
                    help="CPU-engine runs of the throughput settings, one thread, one at a "
                         "time (0: none, no ratios)")
    ap.add_argument("--pile-replicas", type=int, default=0,
                    help="then the full quick pile (its angles): this many batched replicas")
    ap.add_argument("--pile-cpu-seeds", type=int, default=0,
                    help="... and this many CPU-engine piles, run alongside in processes")
    ap.add_argument("--pile-grains", type=int, default=None, help="pile grains (quick: 900)")
    ap.add_argument("--pile-t-end", type=float, default=None, help="pile time cap (quick 1.5)")
    ap.add_argument("--cpu-workers", type=int, default=1,
                    help="processes for the CPU-engine piles (one thread each)")
    ap.add_argument("--equivalence", action="store_true",
                    help="run the shared test vectors (equivalence.py) first, on the same "
                         "gateway (one kernel compile for both)")
    ap.add_argument("--budget-s", type=float, default=None,
                    help="skip a run that cannot end within this many seconds of the start")
    ap.add_argument("--max-steps", type=int, default=5000, help="longest batch launch")
    ap.add_argument("--out", help="write the figures here (JSON)")
    a = ap.parse_args(argv)
    if any(r < 1 for r in a.replicas) or a.pile_replicas < 0:
        ap.error("--replicas, --pile-replicas: sizes must be >= 1")
    if a.cpu_seeds < 0 or a.pile_cpu_seeds < 0 or a.cpu_workers < 1:
        ap.error("--cpu-seeds, --pile-cpu-seeds must be >= 0 and --cpu-workers >= 1")

    def left():
        return (math.inf if a.budget_s is None
                else a.budget_s - (time.perf_counter() - t_start))

    quick = quick_settings()
    kw = dict(quick)
    for k, v in (("n_grains", a.grains), ("t_end", a.t_end), ("settle", a.settle)):
        if v is not None:
            kw[k] = v
    pile = dict(quick)
    for k, v in (("n_grains", a.pile_grains), ("t_end", a.pile_t_end)):
        if v is not None:
            pile[k] = v
    n_seeds = max([*a.replicas, a.cpu_seeds, a.pile_replicas, a.pile_cpu_seeds, 2])
    kw["dt"] = pile["dt"] = common_dt(kw, range(a.seed0, a.seed0 + n_seeds))
    fig = {"backend": a.backend, "settings": kw, "pile_settings": pile,
           "numba_num_threads": os.environ.get("NUMBA_NUM_THREADS"), "cpu": None,
           "batched": [], "skipped": []}

    def save():
        if a.out:
            os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
            with open(a.out, "w") as f:
                json.dump(fig, f, indent=2, default=float)

    def skip(what, why):
        fig["skipped"].append(f"{what}: {why}")
        print(f"  skipped {what}: {why}", flush=True)
        save()

    # compile (or load) both engines first: the timings below exclude it
    tiny = dict(kw, n_grains=20, t_end=0.06, settle="time")
    t0 = time.perf_counter()
    run_cpu_one(tiny, a.seed0)
    fig["cpu_compile_s"] = time.perf_counter() - t0
    gw = timed_gateway(a.backend, a.max_steps)
    t0 = time.perf_counter()
    warm = run_batched_size(gw, tiny, [a.seed0, a.seed0 + 1])
    fig["batch_compile_s"] = time.perf_counter() - t0
    print(f"warm-up: CPU engine {fig['cpu_compile_s']:.1f} s, batched {a.backend} "
          f"{fig['batch_compile_s']:.1f} s (compiles)", flush=True)
    if warm["errors"]:
        print(f"warm-up of the batched {a.backend} backend failed: {warm['errors'][0]}",
              file=sys.stderr)
        fig["warmup_errors"] = warm["errors"]
        save()
        return 1
    save()

    failed = False
    if a.equivalence:
        import equivalence as eq

        ok, rows = eq.check(a.backend, eq.VECTORS, ["standard"], 3, 1.0, 1e-12, gateway=gw)
        fig["equivalence"] = {"pass": ok, "tol": 1e-12, "rows": rows}
        failed |= not ok
        print(f"equivalence ({a.backend}): {'PASS' if ok else 'FAIL'}", flush=True)
        save()

    if a.cpu_seeds:
        runs = [run_cpu_one(kw, s) for s in range(a.seed0, a.seed0 + a.cpu_seeds)]
        fig["cpu"] = _cpu_summary(runs)
        save()
        print(f"CPU engine, 1 thread: {fig['cpu']['sphere_steps_per_s']:.3g} sphere-steps/s "
              f"(median of {len(runs)})", flush=True)

    pool = futs = None
    if a.pile_cpu_seeds:
        # the CPU piles run in processes (spawned: this one may hold a CUDA context)
        # alongside the batched runs, one thread each
        import multiprocessing

        os.environ["NUMBA_NUM_THREADS"] = "1"
        pool = multiprocessing.get_context("spawn").Pool(a.cpu_workers)
        futs = [pool.apply_async(run_cpu_one, (pile, s))
                for s in range(a.seed0, a.seed0 + a.pile_cpu_seeds)]

    prev = None
    for R in a.replicas:
        # a larger batch does not take less time than a smaller one
        if prev is not None and prev["wall_s"] > left():
            skip(f"throughput R={R}", f"the R={prev['replicas']} run took "
                 f"{prev['wall_s']:.0f} s, {max(left(), 0):.0f} s left")
            continue
        res = _finish(run_batched_size(gw, kw, list(range(a.seed0, a.seed0 + R))), fig["cpu"])
        fig["batched"].append(res)
        failed |= bool(res["errors"])
        save()
        print(f"  R={R}: {res['wall_s']:.1f} s wall ({res['launch_s']:.1f} s in "
              f"{res['launches']} launches, width {res['max_width']}), "
              f"{res['sphere_steps_per_s']:.3g} sphere-steps/s"
              + (f", errors: {res['errors'][0]}" if res["errors"] else ""), flush=True)
        prev = res

    if a.backend == "cuda":
        try:
            fig["kernels"] = kernel_report(gw)
            print(f"CUDA kernel(s): {fig['kernels']}", flush=True)
        except Exception as exc:  # noqa: BLE001 - a report only; the figures stand
            print(f"(no kernel report: {exc!r})", flush=True)
    if futs:
        t_wait = time.perf_counter()
        try:
            runs = [f.get(None if a.budget_s is None else max(left(), 1.0)) for f in futs]
            fig["pile_cpu"] = _cpu_summary(runs)
        except multiprocessing.TimeoutError:
            skip("CPU piles", f"not done within the budget "
                 f"({time.perf_counter() - t_wait:.0f} s waited)")
        finally:
            pool.terminate()
        save()
    if a.pile_replicas:
        # predicted from the CPU piles' sphere-steps and the fastest batched rate so far
        rate = max((r["sphere_steps_per_s"] for r in fig["batched"]), default=0.0)
        per = (statistics.fmean(r["sphere_steps"] for r in fig["pile_cpu"]["runs"])
               if fig.get("pile_cpu") else math.nan)
        need = per * a.pile_replicas / rate if rate > 0 else math.nan
        if a.budget_s is not None and not need < left():
            skip(f"piles R={a.pile_replicas}", f"predicted {need:.0f} s "
                 f"({per:.3g} sphere-steps each at {rate:.3g}/s), {max(left(), 0):.0f} s left")
        else:
            res = _finish(run_batched_size(gw, pile, list(range(
                a.seed0, a.seed0 + a.pile_replicas))), fig.get("pile_cpu") or fig["cpu"])
            fig["pile_batched"] = res
            failed |= bool(res["errors"])
            save()

    print(f"\nquick-preset funnel pile, backend {a.backend}, dt {kw['dt']:.4g} s for all")
    print(f"throughput: {kw['n_grains']} grains, t_end {kw['t_end']} s, settle {kw['settle']}")
    print(HEADER)
    if fig["cpu"]:
        print(_cpu_line("cpu 1 thread", fig["cpu"]))
    for res in fig["batched"]:
        print(_batched_line("batch " + a.backend, res))
    if fig.get("pile_cpu") or fig.get("pile_batched"):
        print(f"piles: {pile['n_grains']} grains, t_end {pile['t_end']} s, settle "
              f"{pile['settle']}")
        if fig.get("pile_cpu"):
            print(_cpu_line("cpu 1t piles", fig["pile_cpu"]))
        if fig.get("pile_batched"):
            print(_batched_line("batch piles", fig["pile_batched"]))
    print(LEGEND)
    for s in fig["skipped"]:
        print(f"skipped {s}")
    save()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
