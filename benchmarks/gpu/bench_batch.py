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

Sphere-steps are counted alike for both engines (:class:`StepCounter`): every chunk a
Simulation runs adds the steps its step counter moved x its spheres at the chunk's start.
Three rates: over the wall time (each replica's model building, the tasks' Python work
between chunks, the packing, the transfers and the pile's measurement included: what a
campaign sees), over the stepping time (first chunk to last: building and measurement
excluded) and over the kernel time (the CPU engine's compiled chunks; the batch
launches, for ``cuda`` with their transfers; the gateway's own count of the batched
sphere-steps), each with its ratio to the 1-thread CPU engine's same rate.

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
import functools
import json
import math
import os
import statistics
import sys
import threading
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


def seed_dt(kw, seed, n_templates=16):
    """The default time step of ``seed``'s funnel model [s]: 20 % (the engine's
    ``DEFAULT_FRACTION``) of the Rayleigh step of the smallest sphere of the grains the
    seed draws (as ``repose.build_repose_model`` draws them: ``n_templates`` grains from
    the grain's size distribution with ``default_rng(seed)``), without building the
    model (whose templates' mass properties take seconds)."""
    import numpy as np

    from demcal.dem.timestep import DEFAULT_FRACTION, rayleigh_time_step
    from demcal.virtual._common import resolve_system

    sys_ = resolve_system(None, kw.get("shear_modulus"), kw.get("pairs"))
    base = sys_.grain
    rng = np.random.default_rng(seed)
    grains = base.sample(rng, n_templates) if base.size_sd is not None else [base]
    m = sys_.particle_material
    r_min = min(float(np.min(g.radii)) for g in grains)
    return DEFAULT_FRACTION * rayleigh_time_step(r_min, m.density, m.shear_modulus,
                                                 m.poisson_ratio)


def common_dt(kw, seeds):
    """The smallest :func:`seed_dt` over ``seeds`` [s]: replicas of one launch must share
    their time step."""
    return min(seed_dt(kw, s) for s in seeds)


class StepCounter:
    """Counts what every Simulation of this process steps: each call of
    ``Simulation._run_chunk`` (the one place both engines pass through: the CPU engine
    runs the chunk, a batched task hands it to its gateway) adds the steps the
    Simulation's own step counter moved and those steps x its spheres at the call; the
    first call's start and the last one's end give the stepping time. Steps that a
    gateway ran on the CPU engine instead (a replica too fast for the batch's cells)
    are counted again in ``fallback_steps``."""

    def __init__(self):
        self.lock = threading.Lock()
        self.installed = False
        self.reset()

    def reset(self):
        self.steps = 0
        self.sphere_steps = 0
        self.fallback_steps = 0
        self.chunk_s = 0.0
        self.first = math.inf
        self.last = -math.inf

    def install(self):
        if self.installed:
            return
        from demcal.dem.batch.context import current_gateway
        from demcal.dem.simulation import Simulation

        real = Simulation._run_chunk
        counter = self

        def counted(sim, n_steps, t_stop, batched=True):
            outer = batched or current_gateway() is None
            ns = sim.state.n_spheres
            s0 = sim.step_count
            t0 = time.perf_counter()
            try:
                return real(sim, n_steps, t_stop, batched)
            finally:
                t1 = time.perf_counter()
                ds = sim.step_count - s0
                with counter.lock:
                    if outer:
                        counter.steps += ds
                        counter.sphere_steps += ds * ns
                        counter.chunk_s += t1 - t0
                        counter.first = min(counter.first, t0)
                        counter.last = max(counter.last, t1)
                    else:
                        counter.fallback_steps += ds

        Simulation._run_chunk = counted
        self.installed = True

    @property
    def stepping_s(self):
        return max(self.last - self.first, 0.0)


COUNTER = StepCounter()


def run_cpu_one(kw, seed):
    """One CPU-engine run (one thread): a dict of its figures (``wall_s``, ``chunk_s``
    the time in its chunks, ``stepping_s`` first chunk to last, ``sphere_steps``,
    ``steps``, ``spheres`` at the end, ``angle_deg``)."""
    from demcal.virtual.repose import run_repose

    COUNTER.install()
    COUNTER.reset()
    t0 = time.perf_counter()
    r = run_repose(seed=seed, threads=1, **kw)
    wall = time.perf_counter() - t0
    c = COUNTER
    return {"seed": seed, "wall_s": wall, "chunk_s": c.chunk_s, "stepping_s": c.stepping_s,
            "sphere_steps": c.sphere_steps, "steps": c.steps, "spheres": _spheres(r),
            "angle_deg": r.angle_of_repose_deg, "simulated_s": r.simulated_s}


def _spheres(result):
    """Spheres at the end of a run: grains (bodies) x the grain's spheres."""
    return int(result.n_grains * result.particle["n_spheres"])


def run_batched_size(gw, kw, seeds):
    """R = len(seeds) replicas through ``gw``: a dict of the figures of this run (as
    :func:`run_cpu_one`'s, summed over the replicas, and the gateway's: ``launch_s`` in
    its launches, ``launches``, ``max_width``, ``gateway_sphere_steps``)."""
    from demcal.dem.batch import run_batched
    from demcal.virtual.repose import run_repose

    COUNTER.install()
    COUNTER.reset()
    c0 = (gw.launches, gw.sphere_steps)
    l0 = gw.launch_s
    gw.max_width = 0
    tasks = [functools.partial(run_repose, seed=s, threads=1, **kw) for s in seeds]
    t0 = time.perf_counter()
    out = run_batched(tasks, gateway=gw)
    wall = time.perf_counter() - t0
    c = COUNTER
    errors = [repr(o) for o in out if isinstance(o, BaseException)]
    ok = [o for o in out if not isinstance(o, BaseException)]
    return {"replicas": len(seeds), "wall_s": wall, "stepping_s": c.stepping_s,
            "launch_s": gw.launch_s - l0, "launches": gw.launches - c0[0],
            "steps": c.steps, "sphere_steps": c.sphere_steps,
            "fallback_steps": c.fallback_steps,
            "gateway_sphere_steps": gw.sphere_steps - c0[1], "max_width": gw.max_width,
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
                        # a _Kernel's method (the specialised dispatcher has none)
                        "max_cooperative_blocks": next(iter(spec.overloads.values()))
                        .max_cooperative_grid_blocks(THREADS)})
    return out


def stats(xs):
    """(mean, SD ddof 1, n) of the finite values."""
    v = [x for x in xs if x is not None and math.isfinite(x)]
    if not v:
        return float("nan"), float("nan"), 0
    return statistics.fmean(v), (statistics.stdev(v) if len(v) > 1 else float("nan")), len(v)


RATES = (("wall", "wall_s"), ("stepping", "stepping_s"), ("kernel", "kernel_s"))


def _rates(res, steps_for_kernel):
    """sphere-steps/s over the wall, stepping and kernel times of ``res``."""
    for name, key in RATES:
        n = steps_for_kernel if name == "kernel" else res["sphere_steps"]
        res[f"{name}_sphere_steps_per_s"] = n / res[key] if res[key] > 0 else math.nan
    return res


def _cpu_summary(runs):
    """The CPU runs' figures summed (rates over the sums) and their angles."""
    tot = {k: sum(r[k] for r in runs) for k in ("wall_s", "stepping_s", "chunk_s",
                                                 "sphere_steps", "steps")}
    tot["kernel_s"] = tot["chunk_s"]
    m, sd, n = stats([r["angle_deg"] for r in runs])
    out = _rates(dict(tot, replicas=len(runs), runs=runs,
                      spheres=[r["spheres"] for r in runs]), tot["sphere_steps"])
    out.update(angle_mean_deg=m, angle_sd_deg=sd, angle_n=n)
    for name, _ in RATES:
        out[f"{name}_ratio_to_cpu_1_thread"] = 1.0
    return out


def _finish(res, cpu):
    """Rates of a batched run, their ratios to the CPU summary ``cpu``, its angles."""
    res["kernel_s"] = res["launch_s"]
    _rates(res, res["gateway_sphere_steps"])
    for name, _ in RATES:
        k = f"{name}_sphere_steps_per_s"
        res[f"{name}_ratio_to_cpu_1_thread"] = res[k] / cpu[k] if cpu else math.nan
    m, sd, n = stats(res["angles_deg"])
    res.update(angle_mean_deg=m, angle_sd_deg=sd, angle_n=n)
    return res


HEADER = (f"{'engine':<13}{'R':>4}{'spheres':>8}{'steps':>7}{'wall s':>8}{'step s':>8}"
          f"{'kern s':>8}{'wall/s':>10}{'x':>6}{'stepping/s':>11}{'x':>6}{'kernel/s':>10}"
          f"{'x':>6}  angle deg (mean +- SD, n)")
LEGEND = ("R: replicas; spheres: per replica at the end; steps: per replica; sphere-steps/s "
          "over the wall time (wall: model building, the tasks' Python work, packing, "
          "transfers and the pile's measurement included), the stepping time (first chunk "
          "to last: the work between chunks included, building and measurement not) and the "
          "kernel time (the CPU engine's chunks, or the batch launches with their "
          "transfers); wall s, step s, kern s: per run for the CPU engine (its runs one after "
          "another), for the whole batch for the batched rows; x: the ratio to the "
          "1-thread CPU engine's same rate")


def _line(label, res):
    sph = statistics.fmean(res["spheres"]) if res["spheres"] else math.nan
    R = res["replicas"]
    cells = "".join(f"{res[f'{n}_sphere_steps_per_s']:>{w}.3g}"
                    f"{res[f'{n}_ratio_to_cpu_1_thread']:>6.2f}"
                    for (n, _), w in zip(RATES, (10, 11, 10), strict=True))
    return (f"{label:<13}{R:>4}{sph:>8.0f}{res['steps'] / R:>7.0f}{res['wall_s'] / R:>8.1f}"
            f"{res['stepping_s'] / R:>8.1f}{res['kernel_s'] / R:>8.1f}"
            if label.startswith("cpu") else
            f"{label:<13}{R:>4}{sph:>8.0f}{res['steps'] / R:>7.0f}{res['wall_s']:>8.1f}"
            f"{res['stepping_s']:>8.1f}{res['kernel_s']:>8.1f}") + (
        f"{cells}  {res['angle_mean_deg']:.2f} +- {res['angle_sd_deg']:.2f} "
        f"({res['angle_n']})")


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
        ap.error("--replicas: each size must be >= 1; --pile-replicas: >= 0")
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
        c = fig["cpu"]
        print(f"CPU engine, 1 thread: {c['wall_sphere_steps_per_s']:.3g} sphere-steps/s over "
              f"the wall time, {c['stepping_sphere_steps_per_s']:.3g} stepping, "
              f"{c['kernel_sphere_steps_per_s']:.3g} in its chunks ({len(runs)} run(s))",
              flush=True)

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
              f"{res['wall_sphere_steps_per_s']:.3g} sphere-steps/s over the wall time, "
              f"{res['stepping_sphere_steps_per_s']:.3g} stepping"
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
        rate = max((r["wall_sphere_steps_per_s"] for r in fig["batched"]), default=0.0)
        per = (statistics.fmean(r["sphere_steps"] for r in fig["pile_cpu"]["runs"])
               if fig.get("pile_cpu") else math.nan)
        need = per * a.pile_replicas / rate if rate > 0 else math.nan
        if rate == 0:
            print("  piles: no batched rate measured to predict their time from; they run "
                  "under the caller's time limit", flush=True)
        if a.budget_s is not None and rate > 0 and not need < left():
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
        print(_line("cpu 1 thread", fig["cpu"]))
    for res in fig["batched"]:
        print(_line("batch " + a.backend, res))
    if fig.get("pile_cpu") or fig.get("pile_batched"):
        print(f"piles: {pile['n_grains']} grains, t_end {pile['t_end']} s, settle "
              f"{pile['settle']}")
        if fig.get("pile_cpu"):
            print(_line("cpu 1t piles", fig["pile_cpu"]))
        if fig.get("pile_batched"):
            print(_line("batch piles", fig["pile_batched"]))
    print(LEGEND)
    for s in fig["skipped"]:
        print(f"skipped {s}")
    save()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
