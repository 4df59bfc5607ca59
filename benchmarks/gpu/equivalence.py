"""The shared test vectors of the batched backend: the batch against the CPU engine.

    python benchmarks/gpu/equivalence.py --backend cpu|cuda [--replicas 3]
        [--rolling standard rvd epsd none] [--steps-scale 1.0] [--tol 1e-12] [--out v.json]
    python benchmarks/gpu/equivalence.py --ptx [--cc 9.0] [--ptx-out kernel.ptx]

Three vectors (wheat at G = 1e7 Pa, nu 0.29, 1350 kg/m3, and steel, as in the
engine's reference funnel case ``demcal.dem.reference``), each run for a fixed number of
steps of 20 % of the Rayleigh step:

- ``contact``: two single wheat spheres (r = 1.4 mm) in an oblique impact with spin, no
  gravity: the normal law, the tangential spring and its slip, the rolling law.
- ``grains``: two 7-sphere grains (``reference.GRAIN_CENTRES`` / ``GRAIN_RADII``), one
  falling and spinning onto the other across its axis, gravity on: several sphere pairs
  of two clumps at once, history carried through list rebuilds.
- ``plate``: one grain thrown along a steel plate (``walls.RectPlate``) with back-spin,
  gravity on: wall contacts sliding and tumbling (the grain bounces on its end spheres).

Each vector runs ``--replicas`` times with different pair values (restitution, static
and rolling friction of every pair, ``PAIR_SETS``): once per replica on the CPU engine
(one thread) and once all together through :func:`demcal.dem.batch.run_batched` on
``--backend``. For each replica and each of body position, velocity and angular
momentum the difference is ``max |batch - cpu| / max |cpu|`` over the bodies' components
(relative to the quantity's own scale, so that a component that stays near zero does
not divide by zero); the vector passes when the largest is below ``--tol`` (float64:
1e-12), every replica ran in one launch with the others and every step in the batch
(none handed back to the CPU engine), and the CPU run was changed by its contacts (its
final velocity differs from the contact-free one by more than 1 %: a vector that misses
its contact tests nothing).
Exit code 1 when any vector fails.

``--ptx``: compile the CUDA kernel for compute capability ``--cc`` (default 9.0,
H100/H200) to PTX without a GPU (``demcal.dem.batch._cuda.ptx``, NVVM needed), and print
the compile time and the PTX size; skipped, exit 0, with a message when numba-cuda or
NVVM is missing.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import time

import numpy as np

#: pair values per replica: (restitution, static friction, rolling friction), given to
#: every material pair (wheat-wheat, wheat-steel, steel-steel)
PAIR_SETS = ((0.52, 0.53, 0.04), (0.30, 0.25, 0.12), (0.75, 0.80, 0.01), (0.45, 0.40, 0.08))
#: steps of each vector (at 20 % of the Rayleigh step of the smallest sphere: 7.1e-6 s
#: for the grains' r = 0.9 mm, 1.1e-5 s for the single spheres' 1.4 mm)
STEPS = {"contact": 400, "grains": 1500, "plate": 6000}
VECTORS = tuple(STEPS)
QUANTITIES = ("body_pos", "body_vel", "body_angmom")


def _builder(pair, rolling, gravity):
    from demcal.dem import Material, ModelBuilder

    b = ModelBuilder(gravity=gravity, rolling_model=rolling,
                     domain=((-0.1, -0.1, -0.05), (0.1, 0.1, 0.1)))
    b.add_material(Material("wheat", shear_modulus=1e7, poisson_ratio=0.29, density=1350))
    b.add_material(Material("steel", shear_modulus=7.9e10, poisson_ratio=0.3, density=7865))
    e, mu, mur = pair
    for a, c in (("wheat", "wheat"), ("wheat", "steel"), ("steel", "steel")):
        b.set_pair(a, c, restitution=e, static_friction=mu, rolling_friction=mur)
    return b


def _quat(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return (math.cos(angle / 2), *(math.sin(angle / 2) * a))


def build(vector, pair, rolling):
    """The model of ``vector`` with pair values ``pair``; the contact-free final body
    velocity after ``STEPS[vector]`` steps is checked against the run."""
    from demcal.dem import walls
    from demcal.dem.reference import GRAIN_CENTRES, GRAIN_RADII

    if vector == "contact":
        b = _builder(pair, rolling, (0.0, 0.0, 0.0))
        t = b.add_sphere_template(1.4e-3, "wheat")
        # B's centre 2.9 mm below A and 1.2 mm aside: a 0.04 mm gap closed at 0.4 m/s
        # in ~0.1 ms (about 4 steps), an impact 24 deg off the line of centres
        b.add_body(t, (0.0, 0.0, 0.0), velocity=(0.15, 0.05, -0.4), omega=(0.0, 300.0, 80.0))
        b.add_body(t, (1.2e-3, 0.0, -math.sqrt(2.84e-3 ** 2 - 1.2e-3 ** 2)),
                   velocity=(0.0, 0.0, 0.0))
    elif vector == "grains":
        b = _builder(pair, rolling, (0.0, 0.0, -9.81))
        t = b.add_template(GRAIN_CENTRES, GRAIN_RADII, "wheat")
        # A lies along x, B above it along y (crossed), rotated a little about x, falling
        # at 0.3 m/s with a spin about its long axis and a drift along x
        b.add_body(t, (0.0, 0.0, 0.0), quat=_quat((0, 0, 1), 0.1), velocity=(0.0, 0.0, 0.05))
        b.add_body(t, (0.4e-3, 0.3e-3, 2.95e-3), quat=_quat((0.2, 0.1, 1.0), math.pi / 2 + 0.2),
                   velocity=(0.05, 0.0, -0.3), omega=(20.0, 40.0, -10.0))
    elif vector == "plate":
        b = _builder(pair, rolling, (0.0, 0.0, -9.81))
        t = b.add_template(GRAIN_CENTRES, GRAIN_RADII, "wheat")
        b.add_wall(walls.RectPlate((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0),
                                   (0.05, 0.05)), material="steel")
        # lying flat, its spheres 0.02 mm above the plate, thrown at 0.25 m/s along x
        # (30 deg off its long axis) with back-spin: it slides and tumbles
        b.add_body(t, (0.0, 0.0, 1.42e-3), quat=_quat((0, 0, 1), math.radians(30)),
                   velocity=(0.25, 0.02, -0.05), omega=(5.0, -60.0, 3.0))
    else:
        raise ValueError(vector)
    return b.finalize()


def run_vector(vector, pair, rolling, scale, threads=1):
    """Run ``vector`` (in this thread's batch, if any): final ``QUANTITIES`` and the
    contact-free final velocity."""
    from demcal.dem import Simulation

    model = build(vector, pair, rolling)
    sim = Simulation(model, threads=threads)
    n = max(1, int(round(STEPS[vector] * scale)))
    v0 = np.array(sim.state.body_vel, copy=True)
    sim.run(n * sim.dt)
    free = v0 + np.asarray(model.gravity) * sim.t
    out = {q: np.array(getattr(sim.state, q), copy=True) for q in QUANTITIES}
    out["free_vel"] = free
    out["steps"] = sim.step_count
    return out


def rel_diff(a, b):
    """max |a - b| / max |b| (0 when both are 0)."""
    scale = float(np.max(np.abs(b))) if b.size else 0.0
    d = float(np.max(np.abs(a - b))) if b.size else 0.0
    return d / scale if scale > 0 else d


def check(backend, vectors, rollings, n_rep, scale, tol, gateway=None):
    """Run the vectors; (all passed, one row of figures per vector and rolling model).
    ``gateway``: the batch's Gateway (default a new one on ``backend``; give one to
    share its compiled kernel with other runs)."""
    from demcal.dem.batch import Gateway, run_batched

    pairs = [PAIR_SETS[k % len(PAIR_SETS)] for k in range(n_rep)]
    gw = gateway if gateway is not None else Gateway(backend)
    rows, ok_all = [], True
    for rolling in rollings:
        for vec in vectors:
            t0 = time.perf_counter()
            cpu = [run_vector(vec, p, rolling, scale) for p in pairs]
            t1 = time.perf_counter()
            width0 = gw.max_width
            gw.max_width = 0
            rs0 = gw.replica_steps
            bat = run_batched([functools.partial(run_vector, vec, p, rolling, scale)
                               for p in pairs], gateway=gw)
            t2 = time.perf_counter()
            errs = [o for o in bat if isinstance(o, BaseException)]
            if errs:
                raise errs[0]
            worst = {q: max(rel_diff(b[q], c[q]) for b, c in zip(bat, cpu, strict=True))
                     for q in QUANTITIES}
            moved = min(rel_diff(c["body_vel"], c["free_vel"]) for c in cpu)
            steps_same = all(b["steps"] == c["steps"] for b, c in zip(bat, cpu, strict=True))
            # every step in the batch (none handed back to the CPU engine as too fast)
            in_batch = gw.replica_steps - rs0 == sum(b["steps"] for b in bat)
            ok = (max(worst.values()) <= tol and moved > 0.01 and steps_same and in_batch
                  and gw.max_width == n_rep)
            ok_all &= ok
            rows.append({"vector": vec, "rolling": rolling, "replicas": n_rep,
                         "steps": cpu[0]["steps"], "width": gw.max_width,
                         "contact_change": moved, "all_steps_batched": in_batch,
                         "cpu_s": t1 - t0, "batch_s": t2 - t1,
                         **{f"rel_{q}": v for q, v in worst.items()}, "pass": ok})
            gw.max_width = max(width0, gw.max_width)
            r = rows[-1]
            print(f"{vec:<8} {rolling:<9} R={n_rep} steps={r['steps']:<5} width={r['width']} "
                  f"pos {r['rel_body_pos']:.1e}  vel {r['rel_body_vel']:.1e}  "
                  f"angmom {r['rel_body_angmom']:.1e}  contact dv {moved:.2f}  "
                  f"({r['cpu_s']:.1f} s cpu, {r['batch_s']:.1f} s batch)  "
                  f"{'PASS' if ok else 'FAIL'}", flush=True)
    return ok_all, rows


def ptx_mode(cc, out_path):
    """Compile the kernel to PTX for ``cc`` without a GPU; 0, or 0 with a SKIP line."""
    try:
        from numba import cuda  # noqa: F401 - numba-cuda present?

        from demcal.dem.batch import _cuda
        from demcal.dem.batch import pack as P
    except ImportError as exc:
        print(f"SKIP --ptx: numba-cuda is not installed ({exc}); pip install -e .[gpu]")
        return 0
    from numba.cuda.cudadrv import nvvm

    if not nvvm.is_available():
        print("SKIP --ptx: NVVM (libnvvm) was not found; pip install -e .[gpu] "
              "(numba-cuda[cu13] brings it) or point CUDA_HOME at a CUDA toolkit")
        return 0
    from demcal.dem import Simulation

    sim = Simulation(build("grains", PAIR_SETS[0], "standard"), threads=1)
    batch = P.pack([sim, Simulation(build("grains", PAIR_SETS[1], "standard"), threads=1)],
                   [(10, 1.0), (10, 1.0)])
    t0 = time.perf_counter()
    try:
        text, _ = _cuda.ptx(batch, cc)
    except Exception as exc:  # noqa: BLE001 - NVVM's absence shows up in several ways
        msg = str(exc)
        if "NVVM" in msg or "nvvm" in msg or "libNVVM" in msg:
            print(f"SKIP --ptx: NVVM is not available ({msg.splitlines()[0]})")
            return 0
        raise
    wall = time.perf_counter() - t0
    entries = text.count(".entry")
    print(f"PTX for sm_{cc[0]}{cc[1]}: {wall:.1f} s to compile, {len(text) / 1e6:.2f} MB, "
          f"{text.count(chr(10))} lines, {entries} entry point(s)")
    if out_path:
        with open(out_path, "w") as f:
            f.write(text)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", default="cpu", choices=("cpu", "cuda"))
    ap.add_argument("--vectors", nargs="+", default=list(VECTORS), choices=VECTORS)
    ap.add_argument("--rolling", nargs="+", default=["standard"],
                    choices=("standard", "rvd", "epsd", "none"))
    ap.add_argument("--replicas", type=int, default=3)
    ap.add_argument("--steps-scale", type=float, default=1.0,
                    help="multiply each vector's steps (shorter runs for a slow machine)")
    ap.add_argument("--tol", type=float, default=1e-12)
    ap.add_argument("--out", help="write the rows here (JSON)")
    ap.add_argument("--ptx", action="store_true", help="compile the CUDA kernel to PTX only")
    ap.add_argument("--cc", default="9.0", help="compute capability for --ptx (9.0: H100)")
    ap.add_argument("--ptx-out", help="write the PTX here")
    a = ap.parse_args(argv)
    if a.ptx:
        try:
            cc = tuple(int(x) for x in a.cc.split("."))
        except ValueError:
            ap.error(f"--cc: expected MAJOR.MINOR such as 9.0, got {a.cc!r}")
        return ptx_mode(cc, a.ptx_out)
    if a.replicas < 2:
        ap.error("--replicas: at least 2 (replicas with different pair values)")
    if not a.steps_scale > 0:
        ap.error("--steps-scale must be > 0")
    ok, rows = check(a.backend, a.vectors, a.rolling, a.replicas, a.steps_scale, a.tol)
    if a.out:
        with open(a.out, "w") as f:
            json.dump({"backend": a.backend, "tol": a.tol, "rows": rows}, f, indent=2)
    print(f"equivalence ({a.backend}): {'PASS' if ok else 'FAIL'} (tol {a.tol:g} relative)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
